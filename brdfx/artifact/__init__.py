"""Artifacts: the exchange format's constants, the JSON + ONNX document, the ABC graph builder, validation and
the onnxruntime runtime.
"""

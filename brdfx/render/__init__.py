"""Quick previews: a sphere shaded through onnxruntime."""

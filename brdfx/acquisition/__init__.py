"""Measurement runs on USB instruments: the run and its journal, the instrument model, device specs, and the
GSP/1, Ocean Optics and virtual USB devices.
"""

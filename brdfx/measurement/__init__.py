"""The Measurement (in-plane samples in 1/sr with provenance), its readers and writers (.meas, instrument CSV,
plain CSV, MERL .binary, plan files) and its preview plot.
"""

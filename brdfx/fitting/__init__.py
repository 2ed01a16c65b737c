"""Models fitted or trained on a Measurement: the ABC fit (Objective A, Eq. 4), the spectral MLP (Objective B,
Eq. 6) and their spectral evaluation.
"""

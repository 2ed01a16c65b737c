"""Pure maths, no IO: in-plane and Rusinkiewicz geometry, the ABC model (Eq. 3), Eq. 2 colour, the sampling
plans (Tables 1, 3, 4) and the Eq. 4/5 metrics.
"""

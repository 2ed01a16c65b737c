"""The paper's studies: the DS1-DS4 ablation (Figs. 6-9, 14-15), the comparison with published fits, and the
Objective B figures (Figs. 10-11).
"""

"""Measurements on the physics.

Measurements on the physics: steady motion, the stick-slip laws, the calibrated inverse map, the
velocity-error maps with constraint (3)-(4), and the surrogate error drawn from them.
"""

"""The physics of one robot and its scene.

The physics: parameters and presets, the MJCF model through MjSpec, the sawtooth drive, C-speed
rollouts and their trajectories, the navigation scene, and the exact Coulomb reference.
"""

"""The closed loop.

The closed loop: pose -> controller -> inverse map -> waveforms -> physics, with the camera, the
pose estimator, and whole navigation episodes.
"""

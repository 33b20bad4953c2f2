"""Pictures.

Pictures: EGL offscreen rendering, video, and matplotlib figures from result objects.
"""

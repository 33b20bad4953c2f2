"""EGL offscreen rendering of the physics: the renderer, snapshot sheets, video."""

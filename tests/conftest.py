"""Shared fixtures: compiled models of the presets (built once per session), the EGL check."""

from __future__ import annotations

import pytest

from stickslip_mj.physics.model import build_model


@pytest.fixture(scope="session")
def nominal():
    return build_model("nominal")


@pytest.fixture(scope="session")
def as_built():
    return build_model("as-built")


@pytest.fixture(scope="session")
def egl():
    """Skip the rendering tests where EGL cannot create an OpenGL context."""
    from stickslip_mj.viz import render

    try:
        ctx = render._egl_context(8, 8)
    except render.EGLUnavailableError as exc:
        pytest.skip(f"EGL cannot create an OpenGL context here: {exc}")
    ctx.free()

"""Shared fixtures: compiled models of the presets (built once per session)."""

from __future__ import annotations

import pytest

from stickslip_mj.physics.model import build_model


@pytest.fixture(scope="session")
def nominal():
    return build_model("nominal")


@pytest.fixture(scope="session")
def as_built():
    return build_model("as-built")

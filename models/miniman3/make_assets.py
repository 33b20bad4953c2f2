"""Generate the visual meshes of the MINIMAN III-class robot with trimesh.

Run from anywhere: ``python models/miniman3/make_assets.py``. The meshes are visual only (the
collision model is the three sphere feet and the plate) and are written in metres to
``models/miniman3/assets/``. Dimensions match ``miniman3.xml`` and the table in ``README.md``.
"""

from __future__ import annotations

import os
import pathlib
import tempfile

import numpy as np
import trimesh

ASSETS = pathlib.Path(__file__).resolve().parent / "assets"

# Geometry, metres (see README.md for sources and estimates).
PLATFORM_RADIUS = 13.0e-3
PLATFORM_THICKNESS = 6.0e-3
TUBE_LENGTH = 12.0e-3
TUBE_OUTER_DIAMETER = 1.5e-3
TUBE_WALL = 0.2e-3
LED_RADIUS = 0.6e-3
LED_HEIGHT = 0.5e-3


def platform_mesh() -> trimesh.Trimesh:
    """A rounded-triangle platform (three lobes over the legs) centred at the origin."""
    lobes = [
        trimesh.creation.cylinder(radius=0.45 * PLATFORM_RADIUS, height=PLATFORM_THICKNESS,
                                  sections=48)
        for _ in range(3)
    ]
    for k, lobe in enumerate(lobes):
        angle = np.pi / 2 + k * 2 * np.pi / 3
        r = PLATFORM_RADIUS - 0.45 * PLATFORM_RADIUS
        lobe.apply_translation([r * np.cos(angle), r * np.sin(angle), 0.0])
    hub = trimesh.creation.cylinder(radius=0.75 * PLATFORM_RADIUS, height=PLATFORM_THICKNESS,
                                    sections=64)
    mesh = trimesh.util.concatenate([hub, *lobes])
    return trimesh.convex.convex_hull(mesh)


def tube_mesh() -> trimesh.Trimesh:
    """A hollow piezo tube along z, from z = 0 (foot end) to z = TUBE_LENGTH."""
    mesh = trimesh.creation.annulus(r_min=TUBE_OUTER_DIAMETER / 2 - TUBE_WALL,
                                    r_max=TUBE_OUTER_DIAMETER / 2, height=TUBE_LENGTH,
                                    sections=32)
    mesh.apply_translation([0.0, 0.0, TUBE_LENGTH / 2])
    return mesh


def led_mesh() -> trimesh.Trimesh:
    """A small cylindrical SMD LED body, base at z = 0."""
    mesh = trimesh.creation.cylinder(radius=LED_RADIUS, height=LED_HEIGHT, sections=24)
    mesh.apply_translation([0.0, 0.0, LED_HEIGHT / 2])
    return mesh


def _write(mesh: trimesh.Trimesh, name: str) -> None:
    ASSETS.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=ASSETS, suffix=".stl")
    os.close(fd)
    mesh.export(tmp, file_type="stl")
    os.chmod(tmp, 0o644)
    os.replace(tmp, ASSETS / name)


def main() -> None:
    """Write all visual meshes."""
    _write(platform_mesh(), "platform.stl")
    _write(tube_mesh(), "tube.stl")
    _write(led_mesh(), "led.stl")
    print(f"wrote meshes to {ASSETS}")


if __name__ == "__main__":
    main()

"""How finely the renderer's curves are drawn: which samples of a path a trail joins, ring chords.

The renderer draws a trail, the workspace boundary and each goal's ring as chains of capsules,
and every capsule is a few hundred triangles drawn three times a frame (the shadow map, the
plate's reflection, the image): on a software rasteriser they cost more than the robot. Two
samplings of a trail are here. :func:`arc_indices` (the default) keeps a sample every ``step``
of arc length, at most ``MAX_SEGMENTS``; a path that jitters in place keeps many samples there.
:func:`chord_indices` keeps as few samples as it can while the chords stay within a tolerance
of every recorded point, in pixels. Either is computed once for the whole path; a frame draws
the kept samples before its own sample, then that sample, so the trail grows as the video runs
and only its last chord moves.
"""

from __future__ import annotations

import math

import numpy as np

MAX_SEGMENTS = 1500  # most capsules in one trail (the scene's geoms are sized for it)


def arc_indices(xy: np.ndarray, *, step: float) -> np.ndarray:
    """Sample indices about ``step`` apart along the path (at most MAX_SEGMENTS).

    Args:
        xy: the path, (n, 2), in any length unit.
        step: arc length between kept samples, in that unit.

    Returns:
        Increasing indices into ``xy``, (k,), the first 0.
    """
    arc = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(xy, axis=0).T))])
    step = max(step, arc[-1] / MAX_SEGMENTS, 1e-12)
    _, first = np.unique(np.floor(arc / step), return_index=True)
    return np.asarray(first, int)


def chord_indices(px: np.ndarray, *, tolerance: float) -> np.ndarray:
    """Sample indices whose chords pass within ``tolerance`` of every sample between them.

    Two greedy passes: a sample is a candidate when it lies at least ``tolerance`` from the
    last candidate (samples that jitter in place within a pixel collapse into one), and a
    candidate is kept when the chord from the last kept one to the next candidate would pass
    farther than ``tolerance`` from a candidate between them. The path drawn up to any sample
    (kept ones, then the sample itself) is thus within about twice ``tolerance`` of the
    recorded one. When more than MAX_SEGMENTS remain, every k-th is kept.

    Args:
        px: the path in image pixels, (n, 2).
        tolerance: largest distance of a chord from the samples it replaces, px (> 0).

    Returns:
        Increasing indices into ``px``, (k,), the first 0.
    """
    n = len(px)
    if n == 0:
        return np.zeros(0, int)
    tol2 = tolerance * tolerance
    near = [0]
    lx, ly = px[0]
    for i, (x, y) in enumerate(px.tolist()):
        if (x - lx) ** 2 + (y - ly) ** 2 >= tol2:
            near.append(i)
            lx, ly = x, y
    cand = np.asarray(near)
    q = px[cand]
    kept = [0]
    anchor = 0
    for j in range(2, len(q)):
        ab = q[j] - q[anchor]
        between = q[anchor + 1:j] - q[anchor]
        s = np.clip(between @ ab / max(float(ab @ ab), 1e-300), 0.0, 1.0)
        if np.max(np.sum((between - s[:, None] * ab) ** 2, axis=1)) > tol2:
            anchor = j - 1
            kept.append(anchor)
    out = cand[np.asarray(kept)]
    if len(out) > MAX_SEGMENTS:
        out = out[::math.ceil(len(out) / MAX_SEGMENTS)]
    return out


def ring_chords(radius_px: float, *, tolerance: float, most: int) -> int:
    """Chords of a circle of ``radius_px`` whose sagitta stays within ``tolerance`` px.

    Args:
        radius_px: the circle's radius in the image, px.
        tolerance: largest gap between a chord and the arc, px (> 0).
        most: the count drawn at tolerance 0 (an upper bound).

    Returns:
        The number of chords, from 8 to ``most``.
    """
    if radius_px <= tolerance:
        return 8
    return int(min(most, max(8, math.ceil(math.pi / math.acos(1.0 - tolerance / radius_px)))))

"""A fast surrogate of the physics: the measured error map e(u) interpolated, for model (2).

:class:`SurrogateError` takes one or more measured
:class:`~stickslip_mj.maps.errormap_result.ErrorMapResult`
(planes xy, x-theta, y-theta of one robot) and is a deterministic callable ``e(u)``, ``(n, 3) ->
(n, 3)`` (or ``(3,) -> (3,)``), body frame, SI, which ``controllers.kinematic.simulate`` accepts in
place of the paper's random error model.

A general u is composed from main effects and pairwise interactions (a second-order ANOVA
decomposition):

    e(u) = sum_a A_a(u_a) + sum_planes [P(u_a, u_b) - P(u_a, 0) - P(0, u_b) + P(0, 0)]

where A_a is the error along favoured axis a (linear interpolation of the favoured-direction
sweep, through e(0) = 0) and P is the plane's error, bilinear on its grid
(``scipy.interpolate.RegularGridInterpolator``). Along a favoured direction every interaction
term vanishes, so model (2) sees exactly the measured sweep; on a measured plane the sum returns
that plane; three-way interactions (all three components non-zero) are neglected. A plane not
given contributes no interaction. Requests beyond the measured range are held at its edge (no
extrapolation).

:class:`SurrogateTable` is the same e(u) for one request at a time in plain floats (the
environment's surrogate tier steps one request per call, where numpy's per-call cost would
dominate): every term above is piecewise linear in each component between the nodes of the
axis sweeps and the plane grids, so e(u) is exactly trilinear on the product of those nodes, and
the table holds e(u) at every node.
"""

from __future__ import annotations

from bisect import bisect_right
from collections.abc import Sequence

import numpy as np
from scipy.interpolate import RegularGridInterpolator

from stickslip_mj.core.errors import UserError
from stickslip_mj.maps.errormap_result import ErrorMapResult, shipped_errormaps
from stickslip_mj.physics.drive import AXIS_ORDER
from stickslip_mj.physics.model import BuiltModel


class SurrogateError:
    """e(u) from measured error maps.

    Args:
        maps: one or more error maps of the same robot (distinct planes).

    Raises:
        UserError: no map, maps of different robots, or a plane given twice.
    """

    def __init__(self, maps: ErrorMapResult | Sequence[ErrorMapResult]):
        maps = [maps] if isinstance(maps, ErrorMapResult) else list(maps)
        if not maps:
            raise UserError("the surrogate needs at least one error map")
        keys = {(m.provenance.get("preset"), m.provenance.get("model_hash")) for m in maps}
        if len(keys) > 1:
            raise UserError(f"error maps of different robots cannot be combined: {sorted(keys)}")
        planes = [m.plane for m in maps]
        if len(set(planes)) != len(planes):
            raise UserError(f"plane given twice among {planes}")
        self.maps = tuple(maps)
        self._axis = [self._axis_line(j) for j in range(3)]
        self._planes = []
        for m in maps:
            ia, ib = (AXIS_ORDER.index(a) for a in m.axes)
            interp = RegularGridInterpolator((m.grid_a, m.grid_b), m.error, method="linear")
            lo = np.array([m.grid_a[0], m.grid_b[0]])
            hi = np.array([m.grid_a[-1], m.grid_b[-1]])
            self._planes.append((ia, ib, interp, lo, hi))

    @classmethod
    def for_model(cls, built: BuiltModel) -> SurrogateError:
        """The surrogate from the shipped maps (stickslip_mj/data/errormap_<preset>_<plane>.npz).

        Raises:
            UserError: no shipped map for the preset, or a shipped map that is corrupt or was
                measured on another model (regenerate it with ``stickslip errormap``).
        """
        maps = shipped_errormaps(built)
        if not maps:
            name = built.preset.name
            raise UserError(f"no shipped error map for preset {name!r}; make one with "
                            f"`stickslip errormap --preset {name} --plane xy --grid 11`")
        return cls(maps)

    def _axis_line(self, j: int) -> tuple[np.ndarray, np.ndarray]:
        req = np.concatenate([m.axis_requested for m in self.maps])
        err = np.concatenate([m.axis_error for m in self.maps])
        on = (req[:, j] != 0) & (np.count_nonzero(req, axis=1) == 1)
        u = np.concatenate([[0.0], req[on, j]])
        e = np.concatenate([np.zeros((1, 3)), err[on]])
        u, idx = np.unique(u, return_index=True)  # duplicates across maps: keep the first
        return u, e[idx]

    def __call__(self, u: np.ndarray) -> np.ndarray:
        """Body-frame error for requested body velocities, (n, 3) or (3,), SI."""
        u = np.asarray(u, dtype=float)
        flat = np.atleast_2d(u)
        if flat.shape[-1] != 3 or flat.ndim != 2:
            raise ValueError(f"u must have shape (n, 3) or (3,), got {u.shape}")
        out = np.zeros_like(flat)
        for j, (uj, ej) in enumerate(self._axis):
            for i in range(3):
                out[:, i] += np.interp(flat[:, j], uj, ej[:, i])
        for ia, ib, interp, lo, hi in self._planes:
            pa = np.clip(flat[:, [ia, ib]], lo, hi)
            za = pa.copy()
            za[:, 1] = np.clip(0.0, lo[1], hi[1])
            zb = pa.copy()
            zb[:, 0] = np.clip(0.0, lo[0], hi[0])
            z0 = np.clip(np.zeros((1, 2)), lo, hi)
            out += interp(pa) - interp(za) - interp(zb) + interp(z0)
        return out.reshape(u.shape)


# Nodes of one axis closer than this share of its span are one node (the grids' zeros are
# stored as -3.5e-18 or -4.4e-16 beside the axis sweep's exact 0): e(u) moves by at most its
# slope times the gap there, 1e-12 of the span's change.
_NODE_GAP = 1e-12


class SurrogateTable:
    """:class:`SurrogateError`'s e(u) tabulated where it is exactly trilinear, for one request.

    Args:
        surrogate: the e(u).
        limits: the largest |u| per axis that will be asked, (3,) (e.g. the inverse map's
            ``u_limits``): the nodes reach them, and beyond the outer nodes e(u) is constant
            (held at the maps' edges), so a request outside is clipped to them.
    """

    def __init__(self, surrogate: SurrogateError, limits: np.ndarray):
        nodes = [[-float(v), float(v)] for v in np.asarray(limits, float)]
        for j, (uj, _) in enumerate(surrogate._axis):
            nodes[j] += uj.tolist()
        for m in surrogate.maps:
            ia, ib = (AXIS_ORDER.index(a) for a in m.axes)
            nodes[ia] += m.grid_a.tolist()
            nodes[ib] += m.grid_b.tolist()
        self.grids = tuple(_merged(n) for n in nodes)
        mesh = np.stack(np.meshgrid(*self.grids, indexing="ij"), axis=-1)
        values = surrogate(mesh.reshape(-1, 3))
        self.values = values.reshape(*mesh.shape)
        self._grids = [g.tolist() for g in self.grids]
        self._flat = values.reshape(-1).tolist()
        ny, nz = len(self.grids[1]), len(self.grids[2])
        self._strides = (ny * nz * 3, nz * 3, 3)

    def at(self, u0: float, u1: float, u2: float) -> tuple[float, float, float]:
        """e(u) for one request u = (u0, u1, u2), body frame, SI."""
        (i, ti), (j, tj), (k, tk) = (_cell(g, v) for g, v in
                                     zip(self._grids, (u0, u1, u2), strict=True))
        sx, sy, _ = self._strides
        c = self._flat
        e0 = e1 = e2 = 0.0
        for di, wi in ((0, 1.0 - ti), (sx, ti)):
            if wi == 0.0:
                continue
            for dj, wj in ((0, 1.0 - tj), (sy, tj)):
                wij = wi * wj
                if wij == 0.0:
                    continue
                for dk, wk in ((0, 1.0 - tk), (3, tk)):
                    w = wij * wk
                    if w == 0.0:
                        continue
                    b = i * sx + j * sy + k * 3 + di + dj + dk
                    e0 += w * c[b]
                    e1 += w * c[b + 1]
                    e2 += w * c[b + 2]
        return e0, e1, e2


def _merged(values: list[float]) -> np.ndarray:
    """Sorted distinct nodes, those within _NODE_GAP of the span of the previous merged."""
    v = np.unique(np.asarray(values, float))
    keep = [v[0]]
    for x in v[1:]:
        if x - keep[-1] > _NODE_GAP * (v[-1] - v[0]):
            keep.append(x)
    return np.array(keep)


def _cell(grid: list[float], v: float) -> tuple[int, float]:
    """The cell of ``grid`` holding v (clipped to the grid) and v's share across it."""
    n = len(grid)
    if v <= grid[0]:
        return 0, 0.0
    if v >= grid[-1]:
        return n - 2, 1.0
    i = min(bisect_right(grid, v) - 1, n - 2)
    return i, (v - grid[i]) / (grid[i + 1] - grid[i])

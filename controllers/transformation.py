"""A navigation function that needs no k: a navigation transformation and a harmonic potential.

After Loizou and Rimon, "Correct-by-construction navigation functions with application to sensor
based robot navigation" (2021): a diffeomorphism takes the free space to a world whose obstacles
are points, and a harmonic potential there has no local minimum but the goal. The construction
here is this package's own instance of that idea, for a disc workspace with disc obstacles; in
normalised coordinates ``p~ = (p - c_0) / rho`` (free disc of radius 1, obstacles of radius
``r~_i``, disjoint):

1. ``T_obs`` (to the point world): in an annulus ``r~_i < d < r~_i + eps_i`` about each obstacle
   (``d = |p~ - c~_i|``) the radius is mapped ``d -> d - r~_i (1 - t)^3``, ``t = (d - r~_i) /
   eps_i``: strictly increasing (slope ``1 + 3 (r~_i / eps_i) (1 - t)^2``), 0 on the obstacle,
   the identity with two matching derivatives at the annulus' rim. Each ``eps_i`` is half the
   smallest gap of obstacle i to another obstacle, to the boundary and to the goal, so the
   annuli are disjoint and the goal is outside them. Obstacle i becomes the point ``c~_i``.
2. ``T_out`` (to the plane): the radius ``d = |y|`` is mapped ``d -> d + (1 - d_0) s^3 / (1 - s)``,
   ``s = (d - d_0) / (1 - d_0)``, beyond ``d_0 = (1 + |g~|) / 2`` (the identity inside, C^2 at
   ``d_0``, strictly increasing, onto ``[0, inf)``): the open disc onto the plane.
3. In the plane, ``psi(z) = log|z - g| - sum_i w_i log|z - z_i|`` with ``w_i = 1 / (m + 1)``
   (``z_i = T_out(c~_i)``, ``g = T_out(g~) = g~``): harmonic off the points, ``-inf`` at the
   goal, ``+inf`` at every ``z_i`` and at infinity (``sum w_i < 1``).
4. ``a = e^(2 psi) / (1 + e^(2 psi))`` in [0, 1): 0 at the goal, 1 on the whole boundary of the
   free space, smooth at the goal (``e^(2 psi) = |z - g|^2 prod |z - z_i|^(-2 w_i)``). With the
   heading, ``phi = 1 - (1 - a)(1 - lam sin^2(dtheta / 2))``, ``lam = 4 K h^2 / (1 + 4 K h^2)``
   in (0, 1), ``K = prod |g - z_i|^(-2 w_i)``, ``h = L_theta / rho``.

What holds by construction (tests/controllers/test_transformation.py checks each):

* ``grad psi = 0`` is ``1/(z - g) - sum w_i / (z - z_i) = 0`` (complex form), a polynomial of
  degree m with leading coefficient ``1 - sum w_i > 0``: exactly m critical points (with
  multiplicity), each a saddle (a harmonic function has no local extremum off its poles).
  ``T = T_out o T_obs`` is a diffeomorphism, so phi's position critical points are their
  preimages: no local minimum but the goal, in the plane ``theta = theta_goal``; at
  ``theta_goal + pi`` phi is a maximum in theta.
* phi = 1 on the boundary of the free space (admissible), < 1 inside, 0 only at the goal pose,
  whose Hessian is ``diag(2K, 2K, lam / 2)`` in ``(p~, theta)`` (nondegenerate).

Not guaranteed: saddles exist (m of them: a smooth function on a disc with m holes that is
maximal on the boundary must have them), and Morse-ness at a saddle of multiplicity > 1
(a measure-zero choice of world and goal).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from controllers.errors import ScenarioError
from controllers.navigation import LogPhiEvaluations
from controllers.world import SphereWorld


def _radial(v: np.ndarray, d: np.ndarray, s: np.ndarray, ds: np.ndarray
            ) -> tuple[np.ndarray, np.ndarray]:
    """The map ``v -> v s(d) / d`` (``d = |v|``) and its Jacobians ``(n, 2, 2)``.

    ``J = (s / d) I + (s' - s / d) e e^T`` with ``e = v / d``; where the map is the identity
    (``s = d``, ``s' = 1``) that is I.
    """
    with np.errstate(invalid="ignore", divide="ignore"):
        ratio = np.where(d > 0, s / d, 1.0)
        e = np.where(d[:, None] > 0, v / np.where(d > 0, d, 1.0)[:, None], 0.0)
    jac = ratio[:, None, None] * np.eye(2) + (ds - ratio)[:, None, None] * (
        e[:, :, None] * e[:, None, :])
    return v * ratio[:, None], jac


@dataclass(frozen=True)
class TransformationNavigation(LogPhiEvaluations):
    """phi = 1 - (1 - a(T(p)))(1 - lam sin^2(dtheta/2)) (module docstring), no k to choose.

    The interface is :class:`~controllers.NavigationFunction`'s (value, log_value, gradient,
    value_and_gradient, goal_hessian), so law (5), the whole-space law and Proposition 1 run on
    it unchanged. ``k`` is None.

    Attributes:
        world: The sphere world (obstacles' inflated discs disjoint and inside the free disc).
        goal: Goal pose ``[x, y, theta]`` (m, m, rad), shape ``(3,)``.
        heading_length: ``L_theta`` in m; ``None`` means the robot radius (or rho/4 if 0).
    """

    world: SphereWorld
    goal: np.ndarray
    heading_length: float | None = None
    k: None = field(default=None, init=False)

    def __post_init__(self) -> None:
        goal = self.world.check_pose(self.goal, "robot.goal")
        object.__setattr__(self, "goal", goal)
        if self.heading_length is None:
            r = self.world.robot_radius
            object.__setattr__(self, "heading_length", r if r > 0 else self.world.free_radius / 4)
        if not (math.isfinite(self.heading_length) and self.heading_length > 0):
            raise ScenarioError(
                f"navigation.heading_length must be > 0 m, got {self.heading_length}")
        rho = self.world.free_radius
        c0 = np.asarray(self.world.workspace.center, dtype=float)
        cs = (self.world.centers - c0) / rho
        rs = self.world.inflated_radii / rho
        g = (goal[:2] - c0) / rho
        m = len(cs)
        gaps = [1 - np.linalg.norm(cs, axis=1) - rs, np.linalg.norm(cs - g, axis=1) - rs]
        if m > 1:
            dc = np.linalg.norm(cs[:, None] - cs[None], axis=2) - rs[:, None] - rs[None]
            np.fill_diagonal(dc, np.inf)
            gaps.append(dc.min(axis=1))
        gap = np.min(gaps, axis=0) if m else np.empty(0)
        if np.any(gap <= 0):
            raise ScenarioError("navigation.kind = \"transformation\" needs obstacles (inflated "
                                "by the robot) that are disjoint and inside the free workspace")
        d0 = (1 + float(np.linalg.norm(g))) / 2
        w = np.full(m, 1.0 / (m + 1))
        z_obs, _ = self._outer(cs, d0)
        lk = -2 * float(np.sum(w * np.log(np.linalg.norm(z_obs - g, axis=1)))) if m else 0.0
        h2 = (self.heading_length / rho) ** 2
        big_k = math.exp(lk)
        object.__setattr__(self, "_c", {
            "rho": rho, "c0": c0, "cs": cs, "rs": rs, "eps": gap / 2, "g": g, "d0": d0, "w": w,
            "z_obs": z_obs, "K": big_k, "lam": 4 * big_k * h2 / (1 + 4 * big_k * h2)})

    # -- the transformation ------------------------------------------------------------------

    @staticmethod
    def _outer(y: np.ndarray, d0: float) -> tuple[np.ndarray, np.ndarray]:
        """``T_out`` (disc onto plane) at ``y`` ``(n, 2)`` with its Jacobians."""
        d = np.linalg.norm(y, axis=1)
        s = np.clip((d - d0) / (1 - d0), 0.0, None)
        with np.errstate(divide="ignore", invalid="ignore"):
            grow = np.where(s > 0, (1 - d0) * s**3 / (1 - s), 0.0)
            dgrow = np.where(s > 0, (3 * s**2 * (1 - s) + s**3) / (1 - s) ** 2, 0.0)
        return _radial(y, d, d + grow, 1 + dgrow)

    def _transform(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``T(p~)`` for free normalised positions ``(n, 2)`` and its Jacobians ``(n, 2, 2)``."""
        c = self._c
        y = x.copy()
        jac = np.broadcast_to(np.eye(2), (len(x), 2, 2)).copy()
        for ci, ri, ei in zip(c["cs"], c["rs"], c["eps"], strict=True):
            v = x - ci
            d = np.linalg.norm(v, axis=1)
            inside = d < ri + ei
            if not inside.any():
                continue
            t = np.clip((d[inside] - ri) / ei, 0.0, 1.0)
            mapped, j = _radial(v[inside], d[inside], d[inside] - ri * (1 - t) ** 3,
                                1 + 3 * (ri / ei) * (1 - t) ** 2)
            y[inside] = ci + mapped
            jac[inside] = j  # annuli are disjoint: one obstacle map per point at most
        z, jo = self._outer(y, c["d0"])
        return z, jo @ jac

    # -- evaluation --------------------------------------------------------------------------

    def _evaluate(self, q: np.ndarray, want_grad: bool
                  ) -> tuple[np.ndarray, np.ndarray | None]:
        c = self._c
        n = len(q)
        free = np.asarray(self.world.is_free(q[:, :2]), dtype=bool).reshape(n)
        x = (q[:, :2] - c["c0"]) / c["rho"]
        log_phi = np.zeros(n)
        grad = np.zeros((n, 3))
        idx = np.flatnonzero(free)
        if idx.size:
            z, jac = self._transform(x[idx])
            dz = z - c["g"]
            r2 = np.sum(dz**2, axis=1)
            with np.errstate(divide="ignore"):
                two_psi = np.log(r2)  # -inf at the goal
            grad_psi = dz / np.where(r2 > 0, r2, 1.0)[:, None]
            for wi, zi in zip(c["w"], c["z_obs"], strict=True):
                dzi = z - zi
                ri2 = np.sum(dzi**2, axis=1)
                two_psi = two_psi - wi * np.log(ri2)
                grad_psi = grad_psi - wi * dzi / ri2[:, None]
            dth = q[idx, 2] - self.goal[2]
            lam_b = c["lam"] * np.sin(dth / 2) ** 2
            # a = expit(2 psi), 1 - a = expit(-2 psi); phi = 1 - (1 - a)(1 - lam b)
            with np.errstate(over="ignore"):
                log_a = -np.logaddexp(0.0, -two_psi)
                log_1ma = -np.logaddexp(0.0, two_psi)
            one_minus = np.exp(log_1ma) * (1 - lam_b)  # 1 - phi
            a = np.exp(log_a)
            direct = a + lam_b * np.exp(log_1ma)  # phi, precise where small
            with np.errstate(divide="ignore"):
                lp = np.where(one_minus < 0.5, np.log1p(-one_minus), np.log(direct))
            log_phi[idx] = lp
            if want_grad:
                # d a / d p~ = 2 a (1 - a) J^T grad psi; d phi / d p~ = (1 - lam b) that.
                da = 2 * (a * np.exp(log_1ma))[:, None] * np.einsum("nji,nj->ni", jac, grad_psi)
                grad[idx, :2] = (1 - lam_b)[:, None] * da / c["rho"]
                grad[idx, 2] = np.exp(log_1ma) * c["lam"] * np.sin(dth) / 2
        return log_phi, (grad if want_grad else None)

    def goal_hessian(self) -> np.ndarray:
        """Diagonal of the Hessian of phi at the goal ``(3,)`` (1/m^2, 1/m^2, 1/rad^2).

        T is the identity near the goal, so ``phi = K |p~ - g~|^2 + lam dtheta^2 / 4 + O(|dq|^3)``:
        the Hessian is ``diag(2K / rho^2, 2K / rho^2, lam / 2)`` exactly.
        """
        c = self._c
        return np.array([2 * c["K"] / c["rho"] ** 2, 2 * c["K"] / c["rho"] ** 2, c["lam"] / 2])

    def saddles(self) -> np.ndarray:
        """The m position critical points of phi other than the goal ``(m, 2)`` (m).

        Roots of ``prod_i (z - z_i) - (z - g) sum_i w_i prod_{j != i} (z - z_j)`` (complex z),
        mapped back through T (by Newton on ``T(p~) = z``). Each is a saddle (harmonic psi).
        """
        c = self._c
        zc = c["z_obs"][:, 0] + 1j * c["z_obs"][:, 1]
        g = c["g"][0] + 1j * c["g"][1]
        m = len(zc)
        if m == 0:
            return np.empty((0, 2))
        poly = np.poly(zc)
        for i in range(m):
            term = np.polymul([1.0, -g], np.poly(np.delete(zc, i)))
            poly = np.polysub(poly, float(c["w"][i]) * term)
        roots = np.roots(poly)
        return np.array([self.inverse(np.array([r.real, r.imag])) for r in roots])

    def inverse(self, z: np.ndarray) -> np.ndarray:
        """``T^-1(z)`` (m) of a point-world point ``z`` ``(2,)`` (normalised), by bisection.

        Both maps are radial with increasing radius maps, so each is inverted along its ray.
        """
        c = self._c
        dz = float(np.linalg.norm(z))

        def out_radius(d: float) -> float:
            return float(np.linalg.norm(self._outer(np.array([[d, 0.0]]), c["d0"])[0][0]))

        lo, hi = 0.0, 1.0
        for _ in range(200):
            mid = (lo + hi) / 2
            lo, hi = (mid, hi) if out_radius(mid) < dz else (lo, mid)
        y = z * (lo / dz) if dz > 0 else np.zeros(2)
        for ci, ri, ei in zip(c["cs"], c["rs"], c["eps"], strict=True):
            v = y - ci
            d = float(np.linalg.norm(v))
            if d < ri + ei:  # inside obstacle i's annulus: invert d -> d - r (1 - t)^3
                lo, hi = ri, ri + ei
                for _ in range(200):
                    mid = (lo + hi) / 2
                    t = (mid - ri) / ei
                    lo, hi = (mid, hi) if mid - ri * (1 - t) ** 3 < d else (lo, mid)
                y = ci + v * (lo / d)
                break
        return c["c0"] + c["rho"] * y

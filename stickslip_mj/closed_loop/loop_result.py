"""One robot's closed-loop episode as recorded (:class:`LoopResult`) and the numbers read from it.

:class:`~stickslip_mj.closed_loop.loop.ClosedLoop` records it; its metrics (final distance,
clearance, time to 100 um, the fluctuation about the goal, the path's jerkiness, the share of the
motion that went where the controller did not ask, the feedback errors) are computed here from
the record alone.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from controllers import REACH_DISTANCE
from stickslip_mj.physics.trajectory import Trajectory, to_body


@dataclass(frozen=True)
class LoopResult:
    """One robot's closed-loop episode.

    Attributes:
        label: e.g. the controller name.
        trajectory: the physics record (every ``record_every`` steps).
        t: control instants, (m,), s.
        pose: true pose at the control instants, (m, 3).
        used: pose the controller was given (true pose, latest frame or estimate; NaN while
            the robot waited for its camera), (m, 3).
        measured: camera measurement taken in each period, NaN when none, (m, 3).
        u: requested body velocity, (m, 3), m/s, m/s, rad/s.
        direction: favoured axis index, -1 for the whole-space law, -2 while not moving
            (stopped, or waiting for the camera), (m,).
        distance: true distance of the reference point to the goal, (m,), m.
        clearance: gap between the robot disc and the obstacles/boundary, (m,), m.
        collided: the bumper touched an obstacle or the wall (MuJoCo contact).
        stopped_at: time the stop rule ended the run, s, or None.
        goal: the goal pose.
    """

    label: str
    trajectory: Trajectory
    t: np.ndarray
    pose: np.ndarray
    used: np.ndarray
    measured: np.ndarray
    u: np.ndarray
    direction: np.ndarray
    distance: np.ndarray
    clearance: np.ndarray
    collided: bool
    stopped_at: float | None
    goal: np.ndarray
    extra: dict = field(default_factory=dict)

    @property
    def final_distance_m(self) -> float:
        """True distance to the goal at the end, m."""
        return float(self.distance[-1])

    @property
    def min_clearance_m(self) -> float:
        """Closest approach of the robot disc to any obstacle or the boundary, m."""
        return float(self.clearance.min())

    @property
    def time_to_100um_s(self) -> float | None:
        """First control instant within 100 um of the goal, s, or None."""
        hit = np.flatnonzero(self.distance <= REACH_DISTANCE)
        return float(self.t[hit[0]]) if hit.size else None

    def fluctuation_m(self, share: float = 0.25) -> float:
        """RMS distance to the goal over the last ``share`` of the run, m.

        The size of the fluctuation about the goal once the robot has arrived.
        """
        k = max(1, int(round(share * len(self.t))))
        return float(np.sqrt(np.mean(self.distance[-k:] ** 2)))

    def jerkiness(self) -> float:
        """How the path turns: total turning of the direction of travel per metre, rad/m.

        Over the control instants; moves shorter than 0.5 um are skipped as standstill.

        A straight path scores 0; a corner of the favoured law's axis switching adds its angle
        once; a path that wobbles at every period accumulates turning everywhere.
        """
        return path_jerkiness(self.pose[:, :2])

    def _period_errors(self, heading_length: float) -> tuple[np.ndarray, np.ndarray]:
        """|performed - requested| and |requested| per control period, weighted, (m-1,) each."""
        if len(self.t) < 2:
            return np.zeros(0), np.zeros(0)
        period = float(self.t[1] - self.t[0])
        body = to_body(np.diff(self.pose, axis=0), self.pose[:-1, 2])
        req = self.u[:-1] * period
        w = np.array([1.0, 1.0, heading_length])
        return (np.linalg.norm((body - req) * w, axis=1),
                np.linalg.norm(req * w, axis=1))

    def velocity_error_share(self, heading_length: float = 0.01) -> float:
        """Share of the motion that went where the controller did not ask, 1.

        For each control period, the displacement performed (in the body frame at the period's
        start) is compared with the one requested, u * period; theta is weighted by
        ``heading_length`` (m, default the 10 mm leg radius) so the norms mix metres and
        radians as foot arcs. Returns RMS|performed - requested| / RMS|requested| over the
        periods with a non-zero request: the roughness the velocity errors give the path.
        """
        err, size = self._period_errors(heading_length)
        keep = size > 0
        if not keep.any():
            return 0.0
        return float(np.sqrt(np.mean(err[keep] ** 2)) / np.sqrt(np.mean(size[keep] ** 2)))

    def velocity_error_split(self, heading_length: float = 0.01, after: int = 2
                             ) -> tuple[float | None, float | None]:
        """:meth:`velocity_error_share` after each change of direction, and over the rest.

        The first share is over the ``after`` periods that follow each change of the favoured
        direction, the second over all other periods (None where a part has no periods). After
        an axis change the body needs about 19 ms (mu g) to reach speed, two 10 ms periods:
        those periods carry the start-up transient the steady-state (3)-(4) does not cover. A
        law without discrete directions (whole-space, code -1) has none.
        """
        err, size = self._period_errors(heading_length)
        d = self.direction[:-1]
        change = np.zeros(len(d), bool)
        switched = np.flatnonzero((d[1:] != d[:-1]) & (d[1:] >= 0) & (d[:-1] >= -1)) + 1
        for k in range(after):
            change[np.clip(switched + k, 0, len(d) - 1)] = True
        out = []
        for part in (change, ~change):
            keep = part & (size > 0)
            out.append(float(np.sqrt(np.mean(err[keep] ** 2)) / np.sqrt(np.mean(size[keep] ** 2)))
                       if keep.any() else None)
        return out[0], out[1]

    def feedback_errors(self) -> dict:
        """Feedback accuracy against the true pose (empty without a camera).

        RMS position errors of the camera measurements and of the pose the controller used
        (the estimate), m, and the estimated final distance, m.
        """
        meas = ~np.isnan(self.measured[:, 0])
        if not meas.any():
            return {}
        em = np.hypot(*(self.measured[meas, :2] - self.pose[meas, :2]).T)
        eu = np.hypot(*(self.used[:, :2] - self.pose[:, :2]).T)
        have = ~np.isnan(eu)  # not while waiting for the first frame
        return dict(
            measurement_error_rms_m=float(np.sqrt(np.mean(em**2))),
            estimate_error_rms_m=float(np.sqrt(np.mean(eu[have] ** 2))),
            estimate_error_rms_at_frames_m=float(np.sqrt(np.mean(eu[meas & have] ** 2))),
            estimated_final_distance_m=float(np.hypot(*(self.used[-1, :2] - self.goal[:2]))),
            frames=int(meas.sum()))

    def summary(self) -> dict:
        """The numbers the CLI prints (SI units)."""
        return dict(
            label=self.label, final_distance_m=self.final_distance_m,
            min_clearance_m=self.min_clearance_m, time_to_100um_s=self.time_to_100um_s,
            collided=self.collided, fluctuation_m=self.fluctuation_m(),
            jerkiness_rad_per_m=self.jerkiness(),
            velocity_error_share=self.velocity_error_share(),
            velocity_error_share_after_switch=self.velocity_error_split()[0],
            velocity_error_share_steady=self.velocity_error_split()[1],
            stopped_at_s=self.stopped_at,
            duration_s=float(self.t[-1]), **self.feedback_errors(), **self.extra)


def path_jerkiness(xy: np.ndarray, min_move: float = 0.5e-6) -> float:
    """Total absolute turning of a polyline's direction per unit length, rad/m (see above)."""
    d = np.diff(xy, axis=0)
    n = np.hypot(d[:, 0], d[:, 1])
    d, n = d[n > min_move], n[n > min_move]
    if len(n) < 2:
        return 0.0
    ang = np.arctan2(d[:, 1], d[:, 0])
    turn = np.abs(np.angle(np.exp(1j * np.diff(ang))))
    return float(turn.sum() / n.sum())

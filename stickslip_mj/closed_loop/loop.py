"""Closed loop on the physics: pose -> controller -> inverse map -> waveforms -> physics, repeated.

Every ``control_period`` (default 10 ms, ten drive cycles at 1 kHz) each simulated robot's pose
(the true one, or a Kalman estimate fed by a camera) goes to its controller, which requests a
body velocity u. The inverse drive map turns u into one command per axis (stepping or scanning,
scanning re-centring at the stroke end so a slow request never stalls); the robot's Drive turns
them into six channel voltages with the waveform phase carried over from the last period; the
Runner advances every robot by the period in C. Several robots (e.g. both controllers from the
same start) run as one batch on all cores.

Collisions are read from MuJoCo's contacts: the platform's bumper disc carries a contact sensor
that fires when it touches an obstacle body or the boundary wall (stickslip_mj.physics.world_scene).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from controllers import REACH_DISTANCE, Controller, SphereWorld
from stickslip_mj.closed_loop.estimation import stop_reached
from stickslip_mj.maps.calibration import InverseMap
from stickslip_mj.physics.drive import Axis, AxisCommand, Drive, Mode
from stickslip_mj.physics.model import BuiltModel
from stickslip_mj.physics.sim import Recorder, Runner
from stickslip_mj.physics.trajectory import Trajectory, to_body


@dataclass(frozen=True)
class LoopSettings:
    """Timing of a closed-loop episode.

    Attributes:
        control_period: s between controller updates (a multiple of the timestep).
        t_end: simulated time, s.
        record_every: keep every k-th physics state in the trajectory.
    """

    control_period: float = 0.01
    t_end: float = 20.0
    record_every: int = 50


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

    def velocity_error_share(self, heading_length: float = 0.01) -> float:
        """Share of the motion that went where the controller did not ask, 1.

        For each control period, the displacement performed (in the body frame at the period's
        start) is compared with the one requested, u * period; theta is weighted by
        ``heading_length`` (m, default the 10 mm leg radius) so the norms mix metres and
        radians as foot arcs. Returns RMS|performed - requested| / RMS|requested| over the
        periods with a non-zero request: the roughness the velocity errors give the path.
        """
        if len(self.t) < 2:
            return 0.0
        period = float(self.t[1] - self.t[0])
        body = to_body(np.diff(self.pose, axis=0), self.pose[:-1, 2])
        req = self.u[:-1] * period
        w = np.array([1.0, 1.0, heading_length])
        err = np.linalg.norm((body - req) * w, axis=1)
        size = np.linalg.norm(req * w, axis=1)
        keep = size > 0
        if not keep.any():
            return 0.0
        return float(np.sqrt(np.mean(err[keep] ** 2)) / np.sqrt(np.mean(size[keep] ** 2)))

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
            velocity_error_share=self.velocity_error_share(), stopped_at_s=self.stopped_at,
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


class Estimator(Protocol):
    """What a closed loop needs from a state estimator (stickslip_mj.closed_loop.estimation)."""

    def predict(self, u_body: np.ndarray, dt: float) -> None:
        """Advance by holding the commanded body velocity for dt seconds."""

    def update(self, z: np.ndarray | None) -> None:
        """Fuse a measured pose (None: no frame)."""

    @property
    def ready(self) -> bool:
        """Whether it has an estimate yet (a filter started from the first camera frame)."""

    @property
    def mean(self) -> np.ndarray:
        """The estimated pose [x, y, theta]."""


@dataclass
class Sensing:
    """Pose feedback of one robot: a camera and a filter (both optional).

    Attributes:
        camera: has ``period`` (s) and ``measure(qpos) -> (3,) | None``; None: true pose.
        estimator: has predict/update/ready/mean; None: the controller uses the latest
            measurement (or the true pose without a camera).
        stop_distance: stop when the pose the controller uses is this close to the goal, m
            (0: never; the rule is ``estimation.stop_reached``).

    With a camera the loop never gives the true pose to the controller: until the first frame
    (or, with an estimator, until the estimator is ready) the robot is held still.
    """

    camera: object | None = None
    estimator: Estimator | None = None
    stop_distance: float = 0.0


def commands_for(imap: InverseMap, u: np.ndarray) -> dict[Axis, AxisCommand]:
    """The inverse map's axis commands for u, with scanning set to re-centre at the stroke end.

    Requests beyond the calibrated range are saturated per axis (the controllers respect u_max,
    which lies inside it, so this only guards against rounding).
    """
    cmds = imap.commands(np.asarray(u, float), saturate=True)
    return {a: (AxisCommand.scanning(c.rate, recenter=True) if c.mode is Mode.SCANNING else c)
            for a, c in cmds.items()}


def run_closed_loop(models: Sequence[BuiltModel], controllers: Sequence[Controller],
                    imaps: Sequence[InverseMap], *, world: SphereWorld, start: Sequence[float],
                    goal: Sequence[float],
                    settings: LoopSettings = LoopSettings(), labels: Sequence[str] | None = None,
                    sensing: Sequence[Sensing] | None = None, nthread: int = 0,
                    progress: Callable[[float], None] | None = None,
                    controls_out: list | None = None) -> list[LoopResult]:
    """Run one closed-loop episode per controller, all robots in one batch.

    Args:
        models: navigation-scene models (stickslip_mj.physics.world_scene), one per robot.
        controllers: the laws (``controllers.Controller``), one per robot.
        imaps: inverse drive maps, one per robot.
        world: the controllers.SphereWorld (for clearance).
        start: common start pose [x, y, theta].
        goal: goal pose.
        settings: timing.
        labels: names of the runs.
        sensing: pose feedback per robot (default: the true pose).
        nthread: worker threads (0: all cores).
        progress: called with the share done after each control period.
        controls_out: if a list, every period's channel voltages (nsim, nstep, 6) are appended
            to it (for benchmarks that replay them).

    Returns:
        One LoopResult per robot.
    """
    n = len(controllers)
    labels = list(labels or [f"run{i}" for i in range(n)])
    sensing = list(sensing or [Sensing() for _ in range(n)])
    runner = Runner(list(models), nthread=nthread, record_every=settings.record_every,
                    contacts=True)
    runner.check_record_size(settings.t_end / runner.dt)
    runner.reset(start)
    dt = runner.dt
    k = settings.record_every
    steps = int(round(settings.control_period / dt))
    if steps % k or abs(steps * dt - settings.control_period) > 1e-12:
        raise ValueError("control_period must be a multiple of record_every timesteps")
    periods = int(math.ceil(settings.t_end / settings.control_period - 1e-9))
    drives = [Drive(m.preset.robot, m.preset.amplifier) for m in models]
    rec = Recorder(runner, meta=dict(kind="closed-loop", control_period=settings.control_period))
    initial = runner.batch.bind("qpos").copy()
    initial_sens = runner.batch.bind("sensordata").copy()
    bump = [int(m.model.sensor("bumper_contact").adr[0]) for m in models]
    goal = np.asarray(goal, float)
    log = {key: np.full((n, periods + 1, 3), np.nan) for key in ("pose", "used", "measured", "u")}
    direction = np.zeros((n, periods + 1), dtype=int)
    collided = np.zeros(n, bool)
    stopped: list[float | None] = [None] * n
    next_frame = np.zeros(n)
    latest = np.full((n, 3), np.nan)  # each robot's latest camera frame
    active = np.ones(n, bool)
    last = periods
    for p in range(periods + 1):
        t = p * settings.control_period
        qpos = runner.batch.bind("qpos").copy()
        truth = runner.poses(qpos)
        ctrl = np.empty((n, steps, 6))
        for i in range(n):
            log["pose"][i, p] = truth[i]
            s = sensing[i]
            used = truth[i]
            if s.camera is not None:
                if t + 1e-12 >= next_frame[i]:
                    z = s.camera.measure(qpos[i])
                    next_frame[i] += s.camera.period
                    if z is not None:
                        log["measured"][i, p] = latest[i] = z
                    if s.estimator is not None:
                        s.estimator.update(z)
                used = latest[i].copy()  # NaN before the first frame
            if s.estimator is not None:
                used = np.asarray(s.estimator.mean, float)  # NaN until ready
            log["used"][i, p] = used
            have_pose = not np.isnan(used[0])  # else the robot waits for its camera
            if active[i] and have_pose and \
                    stop_reached(float(np.hypot(*(used[:2] - goal[:2]))), s.stop_distance):
                active[i] = False
                stopped[i] = t
            if active[i] and have_pose:
                prev = np.array([direction[i, p - 1] if p else -1])
                u, j = controllers[i].commands(used[None], prev)
                u, j = u[0], int(j[0])
            else:
                u, j = np.zeros(3), -2
            log["u"][i, p] = u
            direction[i, p] = j
            if p < periods:
                ctrl[i] = drives[i].generate(commands_for(imaps[i], u), steps, dt)
                if s.estimator is not None:
                    s.estimator.predict(u, settings.control_period)
        if p == periods or not active.any():
            last = p
            break
        chunk = runner.step(ctrl)
        if controls_out is not None:
            controls_out.append(ctrl)
        for i in range(n):
            if np.any(chunk.sensordata[i, :, bump[i]] > 0):
                collided[i] = True
        rec.add(chunk, ctrl)
        if progress is not None:
            progress((p + 1) / periods)
    trajs = rec.trajectories(initial, initial_sens)
    t = np.arange(last + 1) * settings.control_period
    out = []
    for i in range(n):
        pose = log["pose"][i, :last + 1]
        dist = np.hypot(*(pose[:, :2] - goal[:2]).T)
        clear = np.asarray(world.clearance(pose[:, :2]))
        out.append(LoopResult(
            label=labels[i], trajectory=trajs[i], t=t, pose=pose, used=log["used"][i, :last + 1],
            measured=log["measured"][i, :last + 1], u=log["u"][i, :last + 1],
            direction=direction[i, :last + 1], distance=dist, clearance=clear,
            collided=bool(collided[i]), stopped_at=stopped[i], goal=goal))
    return out

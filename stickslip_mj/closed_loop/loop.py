"""Closed loop on the physics: pose -> controller -> inverse map -> waveforms -> physics, repeated.

Every ``control_period`` (default 10 ms, ten drive cycles at 1 kHz) each simulated robot's pose
(the true one, or a Kalman estimate fed by a camera) goes to its controller, which requests a
body velocity u. The inverse drive map turns u into one command per axis (stepping or scanning,
scanning re-centring at the stroke end so a slow request never stalls); the robot's Drive turns
them into six channel voltages with the waveform phase carried over from the last period; the
Runner advances every robot by the period in C. Several simulations (e.g. both controllers from
the same start) run as one batch on all cores, and one simulation may hold several robots in one
scene (physics.world_scene.build_team_model): the loop's robots are then every robot of every
simulation, simulation by simulation.

One period is stepped in one place, :class:`ClosedLoop` (sense, decide, advance);
:func:`run_closed_loop` drives it with controllers, the Gymnasium environment
(stickslip_mj.apps.env) with a policy. Each robot's record is a
:class:`~stickslip_mj.closed_loop.loop_result.LoopResult`.

Collisions are read from MuJoCo's contacts: the platform's bumper disc carries a contact sensor
that fires when it touches an obstacle body or the boundary wall (stickslip_mj.physics.world_scene).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from controllers import Controller, SphereWorld
from stickslip_mj.closed_loop.estimation import stop_reached
from stickslip_mj.closed_loop.loop_result import LoopResult
from stickslip_mj.maps.drive_map import DriveMap
from stickslip_mj.physics.drive import Axis, AxisCommand, Drive, Mode
from stickslip_mj.physics.model import BuiltModel
from stickslip_mj.physics.sim import Recorder, Runner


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

    @property
    def periods(self) -> int:
        """Control periods of an episode: t_end rounded up to whole periods."""
        return int(math.ceil(self.t_end / self.control_period - 1e-9))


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


def commands_for(imap: DriveMap, u: np.ndarray) -> dict[Axis, AxisCommand]:
    """The inverse map's axis commands for u, with scanning set to re-centre at the stroke end.

    Requests beyond the calibrated range are saturated per axis (the controllers respect u_max,
    which lies inside it, so this only guards against rounding).
    """
    cmds = imap.commands(np.asarray(u, float), saturate=True)
    return {a: (AxisCommand.scanning(c.rate, recenter=True) if c.mode is Mode.SCANNING else c)
            for a, c in cmds.items()}


@dataclass(frozen=True)
class ControlInstant:
    """What the loop knows at one control instant, for every robot of the batch.

    Attributes:
        period: index of the instant (0 at reset); the time is ``period * control_period``.
        t: the instant, s.
        qpos: physics state of each simulation, (nsim, nq).
        pose: true poses, (n, 3), m, m, rad (theta in (-pi, pi]).
        used: the pose a controller is given (true pose, latest frame or estimate; NaN while the
            robot waits for its camera), (n, 3).
        measured: camera measurement taken at this instant, NaN where none, (n, 3).
        active: robots the stop rule has not ended, (n,).
        collided: the bumper touched an obstacle or the wall during the period that led here
            (False at reset), (n,).
    """

    period: int
    t: float
    qpos: np.ndarray
    pose: np.ndarray
    used: np.ndarray
    measured: np.ndarray
    active: np.ndarray
    collided: np.ndarray

    @property
    def ready(self) -> np.ndarray:
        """Robots whose request is carried out: active and with a pose to use, (n,)."""
        return self.active & ~np.isnan(self.used[:, 0])


class ClosedLoop:
    """The closed loop one control period at a time: the one place a period is stepped.

    :meth:`reset` puts every robot at its start and senses the first instant; :meth:`decide`
    takes the requests for the current instant (a body velocity u per robot, or the axis
    commands themselves) and :meth:`advance` holds them for one control period: the inverse map
    (for u), the waveforms, the estimator's prediction and the physics in C, then the sensing
    of the next instant. :func:`run_closed_loop` drives it with controllers; the Gymnasium
    environment (stickslip_mj.apps.env) with a policy.

    A robot that is not :attr:`ControlInstant.ready` (stopped by the stop rule, or waiting for
    its first camera frame) is held: its request is replaced by u = 0 and direction -2.

    Args:
        models: navigation-scene models (stickslip_mj.physics.world_scene), one per simulation,
            each with the same number of robots (robot k of simulation s is robot
            ``s * nrobot + k`` of the loop).
        imaps: drive maps (:class:`~stickslip_mj.maps.drive_map.DriveMap`), one per robot.
        world: the controllers.SphereWorld (for clearance), or one per robot (each robot's own
            inflated world).
        goal: goal pose [x, y, theta], (3,) for all or one per robot, (n, 3).
        settings: timing.
        sensing: pose feedback per robot (default: the true pose); :meth:`reset` may replace it.
        nthread: worker threads (0: all cores).
        record: keep the physics record for :meth:`results` (memory grows with the run).

    Raises:
        ValueError: a control period that is not a whole number of records, or models with
            different numbers of robots.
        UserError: with ``record``, records of ``settings.t_end`` that would not fit in memory.
    """

    def __init__(self, models: Sequence[BuiltModel], imaps: Sequence[DriveMap], *,
                 world: SphereWorld | Sequence[SphereWorld], goal: Sequence[float] | np.ndarray,
                 settings: LoopSettings = LoopSettings(),
                 sensing: Sequence[Sensing] | None = None, nthread: int = 0, record: bool = True):
        self.models = list(models)
        self.nrobot = len(self.models[0].robots)
        if any(len(m.robots) != self.nrobot for m in self.models):
            raise ValueError("every simulation of a closed loop needs the same number of robots")
        self.n = len(self.models) * self.nrobot
        self.imaps = list(imaps)
        self.worlds = ([world] * self.n if isinstance(world, SphereWorld) else list(world))
        self.goal = np.broadcast_to(np.asarray(goal, float), (self.n, 3)).copy()
        self.settings = settings
        self.sensing = list(sensing or [Sensing() for _ in range(self.n)])
        self.record = bool(record)
        self.runner = Runner(self.models, nthread=nthread, record_every=settings.record_every,
                             contacts=True)
        if self.record:
            self.runner.check_record_size(settings.t_end / self.runner.dt)
        self.dt = self.runner.dt
        self.steps = int(round(settings.control_period / self.dt))
        if self.steps % settings.record_every or \
                abs(self.steps * self.dt - settings.control_period) > 1e-12:
            raise ValueError("control_period must be a multiple of record_every timesteps")
        self.periods = settings.periods
        slots = [(s, k, m.robots[k].preset) for s, m in enumerate(self.models)
                 for k in range(self.nrobot)]
        self._sim = np.array([s for s, _, _ in slots])
        addresses = [self.models[s].address(k) for s, k, _ in slots]
        self._channels = [a.channels for a in addresses]
        self._bump = [a.bumper for a in addresses]
        self.drives = [Drive(p.robot, p.amplifier) for _, _, p in slots]
        self.now: ControlInstant | None = None
        self.last_controls: np.ndarray | None = None

    @property
    def done(self) -> bool:
        """Whether the current instant is the last one (t_end reached)."""
        return self.now is not None and self.now.period >= self.periods

    def reset(self, start: Sequence[float] | np.ndarray,
              sensing: Sequence[Sensing] | None = None) -> ControlInstant:
        """Every robot at rest at its start, the drives at zero; the first instant sensed.

        Args:
            start: start pose [x, y, theta], (3,) for all (one robot per simulation) or (n, 3).
            sensing: new pose feedback per robot (default: keep the current one).

        Returns:
            The instant at t = 0.
        """
        if sensing is not None:
            self.sensing = list(sensing)
        start = np.asarray(start, float)
        self.runner.reset(start if start.ndim == 1 else
                          start.reshape(len(self.models), self.nrobot, 3))
        for d in self.drives:
            d.reset()
        batch = self.runner.batch
        self._recorder = (Recorder(self.runner, meta=dict(
            kind="closed-loop", control_period=self.settings.control_period))
            if self.record else None)
        self._initial = (batch.bind("qpos").copy(), batch.bind("sensordata").copy())
        self._log: dict[str, list] = {k: [] for k in ("pose", "used", "measured", "u",
                                                        "direction")}
        self._collided = np.zeros(self.n, bool)
        self._stopped: list[float | None] = [None] * self.n
        self._next_frame = np.zeros(self.n)
        self._latest = np.full((self.n, 3), np.nan)  # each robot's latest camera frame
        self._active = np.ones(self.n, bool)
        self._request: tuple | None = None
        self.last_controls = None
        self.now = None
        self.now = self._sense(0, np.zeros(self.n, bool))
        return self.now

    def _sense(self, period: int, collided: np.ndarray) -> ControlInstant:
        """Read the poses, take the camera frames that are due, apply the stop rule."""
        t = period * self.settings.control_period
        qpos = self.runner.batch.bind("qpos").copy()
        truth = self.runner.all_poses(qpos).reshape(self.n, 3)
        used_all = np.empty((self.n, 3))
        measured = np.full((self.n, 3), np.nan)
        for i, s in enumerate(self.sensing):
            used = truth[i]
            if s.camera is not None:
                if t + 1e-12 >= self._next_frame[i]:
                    z = s.camera.measure(qpos[self._sim[i]])
                    self._next_frame[i] += s.camera.period
                    if z is not None:
                        measured[i] = self._latest[i] = z
                    if s.estimator is not None:
                        s.estimator.update(z)
                used = self._latest[i].copy()  # NaN before the first frame
            if s.estimator is not None:
                used = np.asarray(s.estimator.mean, float)  # NaN until ready
            used_all[i] = used
            have_pose = not np.isnan(used[0])  # else the robot waits for its camera
            if self._active[i] and have_pose and \
                    stop_reached(float(np.hypot(*(used[:2] - self.goal[i, :2]))),
                                 s.stop_distance):
                self._active[i] = False
                self._stopped[i] = t
        for key, value in (("pose", truth), ("used", used_all), ("measured", measured)):
            self._log[key].append(value)
        return ControlInstant(period=period, t=t, qpos=qpos, pose=truth, used=used_all,
                              measured=measured, active=self._active.copy(),
                              collided=collided)

    def decide(self, u: np.ndarray | None = None, *,
               commands: Sequence[dict[Axis, AxisCommand]] | None = None,
               direction: np.ndarray | None = None) -> None:
        """Take the requests for the current instant (a robot not ready is held).

        Args:
            u: requested body velocities, (n, 3), m/s, m/s, rad/s; sent through the inverse map
                (:func:`commands_for`). Needed with an estimator (its prediction input).
            commands: instead of u, one dict of axis commands per robot, held as given.
            direction: favoured axis per robot, (n,), for the record (default -1).

        Raises:
            ValueError: neither or both of u and commands, or commands with an estimator.
        """
        if self.now is None:
            raise ValueError("reset the closed loop before deciding")
        if (u is None) == (commands is None):
            raise ValueError("give either u or commands")
        if commands is not None and any(s.estimator is not None for s in self.sensing):
            raise ValueError("an estimator needs the requested velocity u, not axis commands")
        ready = self.now.ready
        held = np.zeros(3)
        if u is not None:
            u = np.where(ready[:, None], np.asarray(u, float).reshape(self.n, 3), held)
        else:
            commands = [commands[i] if ready[i] else None for i in range(self.n)]
        j = np.full(self.n, -1) if direction is None else np.asarray(direction, int).copy()
        j[~ready] = -2
        self._log["u"].append(np.full((self.n, 3), np.nan) if u is None else u)
        self._log["direction"].append(j)
        self._request = (u, commands)

    def advance(self) -> ControlInstant:
        """Hold the current requests for one control period; the next instant.

        Raises:
            ValueError: no request taken for this instant, or the run is at t_end.
            SimulationError: see Runner.step.
        """
        if self._request is None:
            raise ValueError("decide the current instant's requests before advancing")
        if self.done:
            raise ValueError(f"the run is at its end, t_end = {self.settings.t_end:g} s")
        u, commands = self._request
        self._request = None
        ctrl = np.empty((len(self.models), self.steps, self.runner.model.nu))
        for i in range(self.n):
            if commands is None or commands[i] is None:
                cmds = commands_for(self.imaps[i], u[i] if u is not None else np.zeros(3))
            else:
                cmds = commands[i]
            ctrl[self._sim[i], :, self._channels[i]] = self.drives[i].generate(
                cmds, self.steps, self.dt)
            est = self.sensing[i].estimator
            if est is not None:
                est.predict(u[i], self.settings.control_period)
        chunk = self.runner.step(ctrl)
        self.last_controls = ctrl
        collided = np.array([bool(np.any(chunk.sensordata[self._sim[i], :, self._bump[i]] > 0))
                             for i in range(self.n)])
        self._collided |= collided
        if self._recorder is not None:
            self._recorder.add(chunk, ctrl)
        self.now = self._sense(self.now.period + 1, collided)
        return self.now

    def step_period(self, u: np.ndarray | None = None, *,
                    commands: Sequence[dict[Axis, AxisCommand]] | None = None,
                    direction: np.ndarray | None = None) -> ControlInstant:
        """:meth:`decide` then :meth:`advance`: one control period; the next instant."""
        self.decide(u, commands=commands, direction=direction)
        return self.advance()

    def results(self, labels: Sequence[str] | None = None) -> list[LoopResult]:
        """One LoopResult per robot, over the instants so far.

        An instant without a decision (the last, if :meth:`decide` was not called) is recorded
        as u = NaN, direction -2.

        Raises:
            ValueError: the loop was made with ``record=False``, or not reset.
        """
        if self._recorder is None or self.now is None:
            raise ValueError("results need a reset ClosedLoop made with record=True")
        labels = list(labels or [f"run{i}" for i in range(self.n)])
        m = len(self._log["pose"])
        u = self._log["u"] + [np.full((self.n, 3), np.nan)] * (m - len(self._log["u"]))
        d = self._log["direction"] + [np.full(self.n, -2)] * (m - len(self._log["direction"]))
        log = {k: np.stack(self._log[k], axis=1) for k in ("pose", "used", "measured")}
        log["u"], log["direction"] = np.stack(u, axis=1), np.stack(d, axis=1)
        trajs = self._recorder.trajectories(*self._initial)
        t = np.arange(m) * self.settings.control_period
        out = []
        for i in range(self.n):
            pose = log["pose"][i]
            dist = np.hypot(*(pose[:, :2] - self.goal[i, :2]).T)
            clear = np.asarray(self.worlds[i].clearance(pose[:, :2]))
            out.append(LoopResult(
                label=labels[i], trajectory=trajs[i], t=t, pose=pose, used=log["used"][i],
                measured=log["measured"][i], u=log["u"][i], direction=log["direction"][i],
                distance=dist, clearance=clear, collided=bool(self._collided[i]),
                stopped_at=self._stopped[i], goal=self.goal[i]))
        return out


def run_closed_loop(models: Sequence[BuiltModel], controllers: Sequence[Controller],
                    imaps: Sequence[DriveMap], *, world: SphereWorld, start: Sequence[float],
                    goal: Sequence[float],
                    settings: LoopSettings = LoopSettings(), labels: Sequence[str] | None = None,
                    sensing: Sequence[Sensing] | None = None, nthread: int = 0,
                    progress: Callable[[float], None] | None = None,
                    controls_out: list | None = None) -> list[LoopResult]:
    """Run one closed-loop episode per controller, all robots in one batch (a ClosedLoop).

    The run ends at t_end, or when the stop rule has ended every robot.

    Args:
        models: navigation-scene models (stickslip_mj.physics.world_scene), one per robot.
        controllers: the laws (``controllers.Controller``), one per robot.
        imaps: drive maps (:class:`~stickslip_mj.maps.drive_map.DriveMap`), one per robot.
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
    loop = ClosedLoop(models, imaps, world=world, goal=goal, settings=settings,
                      sensing=sensing, nthread=nthread)
    n = loop.n
    previous = np.full(n, -1)  # the direction recorded at the previous instant

    def policy(now: ControlInstant) -> tuple[np.ndarray, np.ndarray]:
        nonlocal previous
        u, j = np.zeros((n, 3)), np.full(n, -2)
        for i in np.flatnonzero(now.ready):
            ui, ji = controllers[i].commands(now.used[i][None], previous[i:i + 1])
            u[i], j[i] = ui[0], int(ji[0])
        previous = j
        return u, j

    run_to_end(loop, loop.reset(start), policy, progress=progress, controls_out=controls_out)
    return loop.results(labels)


def run_to_end(loop: ClosedLoop, now: ControlInstant,
               policy: Callable[[ControlInstant], tuple[np.ndarray, np.ndarray]], *,
               progress: Callable[[float], None] | None = None,
               controls_out: list | None = None) -> None:
    """Step a reset closed loop until t_end or until the stop rule has ended every robot.

    Args:
        loop: the closed loop, reset.
        now: its current instant (the one :meth:`ClosedLoop.reset` returned).
        policy: the requests at an instant, ``(u (n, 3), direction (n,))``.
        progress: called with the share done after each control period.
        controls_out: if a list, every period's channel voltages (nsim, nstep, nu) are appended.
    """
    while True:
        u, j = policy(now)
        loop.decide(u, direction=j)
        if loop.done or not now.active.any():
            return
        now = loop.advance()
        if controls_out is not None:
            controls_out.append(loop.last_controls)
        if progress is not None:
            progress(now.period / loop.periods)

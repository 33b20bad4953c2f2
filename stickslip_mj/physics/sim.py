"""C-speed episode runner: chunked ``mujoco.batch`` rollouts with the warm start carried.

A :class:`Runner` holds one persistent ``mujoco.batch.Batch`` of ``nsim`` simulations (one model
for all, or one model per simulation with the same sizes, e.g. several as-built robots). Each call
of :meth:`Runner.step` advances every simulation by a chunk of timesteps with the given channel
voltages, entirely in C, and returns the states sampled every ``record_every`` steps. Because the
batch is persistent, each simulation's MjData (and so its solver warm start) carries over from one
chunk to the next: a chunked run is bit-identical to one long rollout.

After each chunk the runner checks every simulation: MuJoCo stops a simulation whose warning
counters rise, so a clock that did not advance, a non-finite state or a platform that left the
plate are raised as :class:`~stickslip_mj.core.errors.SimulationError`, never returned as results.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import mujoco
import mujoco.batch
import numpy as np

from stickslip_mj.core.errors import SimulationError, UserError
from stickslip_mj.physics.drive import Axis, AxisCommand, Drive
from stickslip_mj.physics.model import CHANNELS, BuiltModel
from stickslip_mj.physics.rest import place, settled_state
from stickslip_mj.physics.trajectory import Trajectory, yaw_from_quat

CHUNK_TIME = 2e-3  # s of simulated time per C call (a trade of memory against call overhead)
# A platform more than this above its resting height, or tilted more than MAX_TILT, has left the
# regime the model describes (feet on the plate); the run is reported as diverged.
MAX_LIFT = 1e-3
MAX_TILT = math.radians(10.0)
# A run's records (sampled states, voltages, contact sensors, and the Trajectory arrays built from
# them) may take this share of the machine's physical memory (memory_limit); a longer run is
# refused before it starts, with the size it would need.
MEMORY_SHARE = 0.5
_CTRL = int(mujoco.mjtState.mjSTATE_CTRL)
_FULL = mujoco.mjtState.mjSTATE_FULLPHYSICS


@dataclass(frozen=True)
class Chunk:
    """States of every simulation sampled during one chunk.

    Attributes:
        t: sample times, (nrec,), s.
        qpos: (nsim, nrec, nq).
        sensordata: (nsim, nrec, nsensordata), or None when contacts are not recorded.
    """

    t: np.ndarray
    qpos: np.ndarray
    sensordata: np.ndarray | None


def memory_limit() -> int:
    """Bytes a run's records may take: MEMORY_SHARE of the physical memory (``os.sysconf``).

    Where the OS does not tell (no ``SC_PHYS_PAGES``), 8 GiB is assumed.
    """
    try:
        total = os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):
        total = 8 * 2**30
    return int(total * MEMORY_SHARE)


def record_values(model: mujoco.MjModel, *, contacts: bool) -> int:
    """Numbers kept per recorded sample and simulation, over a run's whole life.

    The Recorder keeps the time, qpos, the voltages (and the contact sensors); they are
    concatenated once (a second copy) and turned into a Trajectory (time, pose, height, leg
    deflections, voltages, quaternion and the foot forces).
    """
    raw = 1 + model.nq + model.nu + (model.nsensordata if contacts else 0)
    robots = model.nu // len(CHANNELS)
    traj = robots * (1 + 3 + 1 + 2 * len(CHANNELS) + 4 + (9 if contacts else 0))
    return 2 * raw + traj


def check_record_size(model: mujoco.MjModel, *, nsim: int, nstep: float, record_every: int,
                      contacts: bool) -> None:
    """Refuse a run whose records would not fit in memory, before anything is allocated.

    The records take 8 bytes x (``nstep / record_every`` + 1) samples x
    :func:`record_values` x ``nsim``; the limit is :func:`memory_limit`.

    Args:
        model: The model (its sizes).
        nsim: Simulations in the batch.
        nstep: Timesteps the run will take (a float: ``duration / dt``, possibly inf).
        record_every: Timesteps per recorded sample.
        contacts: Whether the contact sensors are recorded.

    Raises:
        UserError: The records would take more than the limit; the message gives the size
            needed and the limit.
    """
    values = record_values(model, contacts=contacts)
    samples = nstep / record_every + 1
    need = 8.0 * samples * values * nsim
    limit = memory_limit()
    if not need <= limit:  # NaN (a NaN duration) is refused too
        size = f"{need / 1e9:.3g} GB" if math.isfinite(need) else "more than can be counted"
        raise UserError(
            f"the run is too long to record: {samples:.3g} samples x {values} values x {nsim} "
            f"simulation(s) need {size}; the limit is {limit / 1e9:.3g} GB "
            f"({MEMORY_SHARE:.0%} of this machine's memory); shorten the run or record fewer "
            f"samples")


class Runner:
    """A persistent batch of simulations stepped chunk by chunk in C.

    Args:
        models: one BuiltModel for every simulation, or a sequence, one per simulation (same
            sizes: built from the shipped scene with different presets). A model may hold
            several robots (physics.world_scene.build_team_model): each simulation then steps
            all of them, with six channels of ctrl per robot.
        nsim: number of simulations when one model is given.
        nthread: worker threads (0: all cores).
        record_every: keep every k-th state.
        contacts: record the foot contact sensors too.
    """

    def __init__(self, models: BuiltModel | Sequence[BuiltModel], *, nsim: int = 1,
                 nthread: int = 1, record_every: int = 5, contacts: bool = False):
        self.builts = [models] * nsim if isinstance(models, BuiltModel) else list(models)
        self.nsim = len(self.builts)
        if self.nsim < 1:
            raise ValueError("a Runner needs at least one simulation")
        self.built = self.builts[0]
        self.model = self.built.model
        self.dt = float(self.model.opt.timestep)
        self.record_every = int(record_every)
        self.contacts = bool(contacts)
        self.batch = mujoco.batch.Batch(self.model, self.nsim, nthread=nthread, persistent=True)
        distinct = {id(b.model) for b in self.builts}
        if len(distinct) > 1:
            self.batch.set_models([b.model for b in self.builts])
        self.addresses = [self.built.address(k) for k in range(len(self.built.robots))]
        self.nrobot = len(self.addresses)
        self._roots = np.array([a.root for a in self.addresses])
        self._settled = {}
        self._rest_height = None
        self.step_count = 0

    @property
    def time(self) -> float:
        """Episode time, s."""
        return self.step_count * self.dt

    def check_record_size(self, nstep: float) -> None:
        """Refuse a run of ``nstep`` timesteps whose records would not fit in memory.

        See :func:`check_record_size`.
        """
        check_record_size(self.model, nsim=self.nsim, nstep=nstep,
                          record_every=self.record_every, contacts=self.contacts)

    def reset(self, poses: np.ndarray | Sequence[float] | None = None) -> None:
        """Every simulation at rest (settled, zero volts), each robot at its start pose.

        Args:
            poses: [x, y, theta]: (3,) for all or (nsim, 3) with one robot per model;
                (nrobot, 3) for all or (nsim, nrobot, 3) with several; default the origin
                (one robot only).
        """
        if poses is None:
            if self.nrobot > 1:
                raise ValueError("a scene of several robots needs their start poses")
            poses = np.zeros(3)
        poses = np.asarray(poses, float)
        if poses.ndim == (1 if self.nrobot == 1 else 2):
            poses = np.broadcast_to(poses, (self.nsim, *poses.shape))
        poses = poses.reshape(self.nsim, self.nrobot, 3)
        self.batch.reset(stage=mujoco.mjtStage.mjSTAGE_NONE)
        qpos, qvel, act = (self.batch.bind(n) for n in ("qpos", "qvel", "act"))
        m = self.model
        for i, b in enumerate(self.builts):
            key = id(b.model)
            if key not in self._settled:
                self._settled[key] = settled_state(b)
            st = place(b, self._settled[key], poses[i])
            qpos[i] = st[1:1 + m.nq]
            qvel[i] = st[1 + m.nq:1 + m.nq + m.nv]
            act[i] = st[1 + m.nq + m.nv:1 + m.nq + m.nv + m.na]
        self._rest_height = self._settled[id(self.builts[0].model)][1 + self._roots + 2].copy()
        self.batch.forward()
        self.step_count = 0

    def step(self, ctrl: np.ndarray) -> Chunk:
        """Advance every simulation by ``ctrl.shape[1]`` steps.

        Args:
            ctrl: channel voltages, (nsim, nstep, nu) or (nstep, nu) for all, V, six per robot
                (robot k's in ``addresses[k].channels``); nstep must be a multiple of
                record_every.

        Returns:
            The sampled states.

        Raises:
            SimulationError: a MuJoCo warning, a non-finite state or a platform off the plate.
        """
        ctrl = np.asarray(ctrl, dtype=float)
        if ctrl.ndim == 2:
            ctrl = np.broadcast_to(ctrl, (self.nsim, *ctrl.shape))
        nstep = ctrl.shape[1]
        if nstep % self.record_every:
            raise ValueError(f"chunk of {nstep} steps is not a multiple of record_every")
        record = ["qpos"] + (["sensordata"] if self.contacts else [])
        t_expected = (self.step_count + nstep) * self.dt
        try:
            out = self.batch.rollout(nstep, control=np.ascontiguousarray(ctrl),
                                     control_spec=_CTRL, record=record)
        except mujoco.batch.SimulationError as exc:
            ids = list(getattr(exc, "ids", []))
            msg = self.batch.error(ids[0]) if ids else str(exc)
            raise SimulationError(f"MuJoCo error in simulation {ids[:1]}: {msg}") from None
        self.step_count += nstep
        k = self.record_every
        # Copies, not views: a strided view keeps the whole chunk (every step's state) alive in
        # the Recorder, k times the record (3.4 GB for Section V's 17 s at k = 50).
        qpos = out["qpos"][:, k - 1::k].copy()
        sens = out["sensordata"][:, k - 1::k].copy() if self.contacts else None
        self._check(qpos, t_expected)
        t = (self.step_count - nstep + np.arange(k, nstep + 1, k)) * self.dt
        return Chunk(t=t, qpos=qpos, sensordata=sens)

    def _check(self, qpos: np.ndarray, t_expected: float) -> None:
        times = self.batch.bind("time")
        for i in range(self.nsim):
            if abs(float(times[i]) - t_expected) > 0.5 * self.dt:
                data = self.batch.get_data(i)
                names = [mujoco.mjtWarning(j).name for j, w in enumerate(data.warning)
                         if w.number > 0]
                raise SimulationError(
                    f"simulation {i} stopped at t = {float(times[i]):.6g} s with MuJoCo "
                    f"warning(s) {', '.join(names) or 'unknown'}; no result is returned")
        if not np.isfinite(qpos).all():
            raise SimulationError("the state became non-finite (diverged); no result is returned")
        z = qpos[:, :, self._roots + 2]
        lift = float(np.max(z - self._rest_height))
        quat = np.stack([qpos[:, :, r + 3:r + 7] for r in self._roots], axis=2)
        tilt = 2 * np.arccos(np.clip(np.hypot(quat[..., 0], quat[..., 3]), -1.0, 1.0))
        if lift > MAX_LIFT or float(np.max(tilt)) > MAX_TILT:
            raise SimulationError(f"the platform left the plate (lift {lift * 1e3:.3g} mm, "
                                  f"tilt {math.degrees(float(np.max(tilt))):.3g} deg): the run "
                                  f"diverged; no result is returned")

    def poses(self, qpos: np.ndarray, robot: int = 0) -> np.ndarray:
        """[x, y, theta] of one robot from sampled qpos, (..., nq) -> (..., 3) (theta wrapped)."""
        r = int(self._roots[robot])
        return np.concatenate([qpos[..., r:r + 2],
                               yaw_from_quat(qpos[..., r + 3:r + 7])[..., None]], axis=-1)

    def all_poses(self, qpos: np.ndarray) -> np.ndarray:
        """[x, y, theta] of every robot, (..., nq) -> (..., nrobot, 3)."""
        return np.stack([self.poses(qpos, k) for k in range(self.nrobot)], axis=-2)

    def current_poses(self) -> np.ndarray:
        """Pose of every simulation's first robot now, (nsim, 3)."""
        return self.poses(self.batch.bind("qpos"))


class Recorder:
    """Collects chunks (and the voltages that drove them) into one Trajectory per simulation."""

    def __init__(self, runner: Runner, meta: dict | None = None):
        self.runner = runner
        self.meta = dict(meta or {})
        self._t: list[np.ndarray] = []
        self._q: list[np.ndarray] = []
        self._s: list[np.ndarray] = []
        self._v: list[np.ndarray] = []

    def add(self, chunk: Chunk, ctrl: np.ndarray) -> None:
        """Keep one chunk; ``ctrl`` is what drove it, (nsim, nstep, 6) or (nstep, 6)."""
        k = self.runner.record_every
        ctrl = np.asarray(ctrl)
        if ctrl.ndim == 2:
            ctrl = np.broadcast_to(ctrl, (self.runner.nsim, *ctrl.shape))
        self._t.append(chunk.t)
        self._q.append(chunk.qpos)
        self._v.append(ctrl[:, k - 1::k])
        if chunk.sensordata is not None:
            self._s.append(chunk.sensordata)

    def trajectories(self, initial: np.ndarray | None = None,
                     initial_sensordata: np.ndarray | None = None) -> list[Trajectory]:
        """One Trajectory per robot, simulation by simulation.

        Robot k of simulation i is at ``i * nrobot + k``.

        ``initial`` qpos (nsim, nq) and sensordata are prepended at t = 0.
        """
        r = self.runner
        t = np.concatenate(self._t)
        q = np.concatenate(self._q, axis=1)
        v = np.concatenate(self._v, axis=1)
        s = np.concatenate(self._s, axis=1) if self._s else None
        if initial is not None:
            t = np.concatenate([[0.0], t])
            q = np.concatenate([initial[:, None], q], axis=1)
            v = np.concatenate([np.zeros((r.nsim, 1, v.shape[2])), v], axis=1)
            if s is not None:
                s0 = s[:, :1] * 0 if initial_sensordata is None else initial_sensordata[:, None]
                s = np.concatenate([s0, s], axis=1)
        out = []
        for i in range(r.nsim):
            for k, adr in enumerate(r.addresses):
                pose = r.poses(q[i], k)
                pose[:, 2] = np.unwrap(pose[:, 2])
                cf = None
                if s is not None:
                    cf = contact_forces(r.builts[i], s[i], k)
                slot = r.builts[i].robots[k]
                meta = dict(self.meta, preset=slot.preset.name,
                            model_hash=r.builts[i].model_hash, timestep=r.dt,
                            record_every=r.record_every)
                if r.nrobot > 1:
                    meta.update(robot=k, robots=r.nrobot)
                out.append(Trajectory(
                    t=t.copy(), pose=pose, height=q[i, :, adr.root + 2].copy(),
                    leg_deflection=q[i][:, adr.legs].copy(), voltage=v[i][:, adr.channels].copy(),
                    quat=q[i, :, adr.root + 3:adr.root + 7].copy(), contact_force=cf,
                    meta=meta))
        return out


def contact_forces(built: BuiltModel, sensordata: np.ndarray, robot: int = 0) -> np.ndarray:
    """One robot's foot contact forces from the contact sensors.

    (n, nsensordata) -> (n, 3 feet, 3), N.
    """
    out = np.zeros((sensordata.shape[0], 3, 3))
    for i, adr in enumerate(built.address(robot).foot_sensors):
        out[:, i] = sensordata[:, adr + 1:adr + 4]
    return out



def run_open_loop(models: BuiltModel | Sequence[BuiltModel],
                  commands: dict[Axis, AxisCommand] | Sequence[dict[Axis, AxisCommand]],
                  duration: float, *, soft_start: float = 0.0,
                  start: Sequence[float] = (0.0, 0.0, 0.0), nthread: int = 1,
                  record_every: int = 5, contacts: bool = False,
                  progress: Callable[[float], None] | None = None) -> list[Trajectory]:
    """Drive each simulation with constant axis commands and record it.

    Args:
        models: one model (with ``commands`` a dict, or a list giving one dict per simulation) or
            one model per simulation.
        commands: axis commands, a dict for all or one dict per simulation.
        duration: simulated time after the start, s.
        soft_start: the stepping amplitude and frequency rise linearly from zero over this time,
            s, so that the body is not asked for more than friction can give.
        start: initial pose [x, y, theta].
        nthread: worker threads for a batch.
        record_every: keep every k-th state.
        contacts: record foot contact forces.
        progress: called with the share done after each chunk.

    Returns:
        One Trajectory per simulation.

    Raises:
        UserError: non-positive duration, or records too large for memory
            (:meth:`Runner.check_record_size`).
        SimulationError: see Runner.step.
    """
    if not (math.isfinite(duration) and duration > 0):
        raise UserError(f"duration {duration!r} s is not accepted; give a value > 0")
    per_sim = [commands] if isinstance(commands, dict) else list(commands)
    if isinstance(models, BuiltModel):
        models = [models] * len(per_sim)
    models = list(models)
    if len(per_sim) == 1 and len(models) > 1:
        per_sim = per_sim * len(models)
    runner = Runner(models, nthread=nthread, record_every=record_every, contacts=contacts)
    runner.check_record_size(duration / runner.dt)
    runner.reset(start)
    drives = [Drive(b.preset.robot, b.preset.amplifier) for b in models]
    rec = Recorder(runner, meta=dict(kind="open-loop", soft_start=soft_start))
    initial = runner.batch.bind("qpos").copy()
    initial_sens = runner.batch.bind("sensordata").copy() if contacts else None
    chunks = open_loop_chunks(duration, runner.dt, record_every)
    total = chunks[-1][1] if chunks else 0
    for done, end in chunks:
        ctrl = np.stack([open_loop_voltages(drive, per_sim[i], done, end, runner.dt,
                                            soft_start=soft_start, record_every=record_every)
                         for i, drive in enumerate(drives)])
        rec.add(runner.step(ctrl), ctrl)
        if progress is not None:
            progress(end / total)
    return rec.trajectories(initial, initial_sens)


def open_loop_chunks(duration: float, dt: float, record_every: int) -> list[tuple[int, int]]:
    """The chunks ``[start, end)`` of timesteps an open-loop run of ``duration`` is stepped in.

    Whole multiples of ``record_every``, CHUNK_TIME long; the run covers ``duration / dt``
    steps rounded down to a multiple of ``record_every``.
    """
    k = record_every
    chunk = max(k, int(round(CHUNK_TIME / dt)) // k * k)
    total = int(round(duration / dt)) // k * k
    return [(lo, min(lo + chunk, total)) for lo in range(0, total, chunk)]


def open_loop_voltages(drive: Drive, commands: dict[Axis, AxisCommand], start: int, end: int,
                       dt: float, *, soft_start: float, record_every: int = 5) -> np.ndarray:
    """Channel voltages of steps ``start`` to ``end`` of an open-loop run, (end - start, 6), V.

    The stepping amplitude and frequency rise linearly from zero over ``soft_start`` s, updated
    every 0.25 ms (whole multiples of ``record_every`` steps, counted from ``start``): the drive
    of :func:`run_open_loop`, chunk by chunk (:func:`open_loop_chunks`), so that another engine
    given the same chunks gets the same voltages to the bit. ``drive`` carries its phase across
    calls.
    """
    k = record_every
    sub = max(k, int(round(0.25e-3 / dt)) // k * k)  # soft-start resolution, 0.25 ms
    n = end - start
    out = np.empty((n, 6))
    j = 0
    while j < n:
        m = min(sub, n - j)
        share = min(1.0, (start + j + m) * dt / soft_start) if soft_start > 0 else 1.0
        cmds = {a: _scaled(c, share) for a, c in commands.items()}
        out[j:j + m] = drive.generate(cmds, m, dt)
        j += m
    return out


def _scaled(cmd: AxisCommand, share: float) -> AxisCommand:
    if share >= 1.0:
        return cmd
    return AxisCommand(cmd.mode, cmd.frequency * share, cmd.amplitude * share, cmd.direction,
                       cmd.rate * share, sync=cmd.sync)

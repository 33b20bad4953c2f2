"""The calibrated inverse drive map: requested body velocity -> per-axis stepping/scanning commands.

Calibration drives the physics along each favoured half-direction (+x, -x, +y, -y, +theta,
-theta) at a fixed peak amplitude (the rated 150 V) over a grid of sawtooth frequencies, and once
in scanning mode per half-direction, and measures the steady body velocity (:func:`measure`).
The map is tabulated, not learned: the measured speed rises monotonically with frequency over the
calibrated band (50-1200 Hz; above ~1.4 kHz the robot hops and the law is not monotone), so the
inverse frequency(speed) is a monotone PCHIP interpolant (``scipy.interpolate.PchipInterpolator``)
through the measured (speed, frequency) pairs: exact at every calibration point, monotone between
them, no overshoot. A fitted line would carry the curvature near the top of the band as a bias.

Mode switch: for ``|u_j|`` at or above the lowest calibrated stepping speed of its half-direction
(the speed at the lowest grid frequency, ~1.1 mm/s at 50 Hz) the axis steps; below it the axis
scans at ``rate = u_j / g`` with ``g`` the measured scanning gain (m/V or rad/V). Scanning never
flies back, so it lasts only while the tube has stroke left: about ``g * rated / |u_j|`` s from
the middle of the stroke (~10 ms at 1 mm/s). It is the fine mode for the last micrometres.

Mixed requests are composed by superposition per axis: each component gets the command of its
own one-axis map and the drive superposes the axis waveforms on every electrode (clipped to the
rated voltage). Nothing compensates the interaction, so a mixed request carries the emergent
mixing error that :mod:`stickslip_mj.maps.errormap` measures (the Fig. 2 pattern).

Regenerate the shipped maps after a model change with ``python -m stickslip_mj.maps.calibration
--regenerate`` (or ``stickslip calibrate --preset NAME --out stickslip_mj/data/map_NAME.npz``).
"""

from __future__ import annotations

import argparse
import dataclasses
import datetime
import json
import math
import os
import pathlib
import sys
import zipfile
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from scipy.interpolate import PchipInterpolator

from stickslip_mj.errors import UserError
from stickslip_mj.physics.drive import AXIS_ORDER, Axis, AxisCommand, Mode
from stickslip_mj.physics.model import BuiltModel
from stickslip_mj.physics.sim import run_open_loop
from stickslip_mj.physics.trajectory import atomic_savez
from stickslip_mj.resources import DATA_DIR

FORMAT = "stickslip_mj.inverse_map"
VERSION = 1
HALF_DIRECTIONS: tuple[tuple[Axis, int], ...] = tuple((a, s) for a in AXIS_ORDER for s in (1, -1))
# The calibrated band: the speed is linear in frequency up to ~1.2 kHz and rolls off (chaotic
# hopping) above ~1.4 kHz; 50 Hz still gives two whole cycles in the measurement window.
F_LOW = 50.0
F_HIGH = 1200.0
DEFAULT_GRID = 10
# Scanning calibration rate: the level must stay inside the stroke for the whole run
# (rate * (soft_start / 2 + settle + window) = 1000 * 0.095 = 95 V < 150 V).
SCAN_RATE = 1000.0
BATCH = 48  # runs per batched call (memory of the recorded states)


@dataclass(frozen=True)
class Timing:
    """How one velocity measurement runs: soft start, settling, then the averaging window.

    At 1.2 kHz the body needs ~40 ms after a 30 ms soft start to reach its steady speed
    (friction-limited acceleration); the window then holds whole cycles of the slowest stepping
    axis (at least two at 50 Hz).

    Attributes:
        soft_start: amplitude and frequency ramp, s.
        settle: time at the full command before the window, s.
        window: averaging window at the end of the run, s.
    """

    soft_start: float = 0.03
    settle: float = 0.04
    window: float = 0.04

    @property
    def duration(self) -> float:
        """Total simulated time, s."""
        return self.soft_start + self.settle + self.window


@dataclass(frozen=True)
class Measured:
    """Mean steady body velocities of a batch of drives.

    Attributes:
        velocity: mean body velocity over the window [ux, uy, omega], (n, 3), m/s, m/s, rad/s.
        repeat: |difference| between the two half-windows' means, (n, 3): the measurement's own
            repeatability (a steady drive gives equal halves).
    """

    velocity: np.ndarray
    repeat: np.ndarray


def _window_start(cmds: dict[Axis, AxisCommand], timing: Timing) -> tuple[float, float]:
    """Start and mid-point of the averaging window: whole cycles of the slowest stepping axis."""
    end = timing.duration
    freqs = [c.frequency for c in cmds.values()
             if c.mode is Mode.STEPPING and c.frequency > 0 and c.amplitude > 0]
    if not freqs:
        return end - timing.window, end - timing.window / 2
    f = min(freqs)
    ncyc = math.floor(f * timing.window + 1e-9)
    if ncyc < 2:
        return end - timing.window, end - timing.window / 2
    return end - ncyc / f, end - (ncyc // 2) / f


def measure(models: BuiltModel | Sequence[BuiltModel], commands: Sequence[dict[Axis, AxisCommand]],
            *, timing: Timing = Timing(), nthread: int = 0,
            progress: Callable[[float], None] | None = None) -> Measured:
    """Run each command set (one simulation each, batched in C) and measure its steady velocity.

    Args:
        models: one model for all, or one per command set.
        commands: axis commands per simulation, (n,).
        timing: soft start, settling and window.
        nthread: worker threads (0: all cores).
        progress: called with the share done.

    Returns:
        The velocities and their half-window repeatability, (n, 3) each.
    """
    nthread = nthread or (os.cpu_count() or 1)
    commands = list(commands)
    n = len(commands)
    per_model = not isinstance(models, BuiltModel)
    vel = np.empty((n, 3))
    rep = np.empty((n, 3))
    # Batches of BATCH runs bound the memory of the recorded states (~15 MB per 110 ms run);
    # every run is independent, so the batch size does not change any result.
    for lo in range(0, n, BATCH):
        hi = min(n, lo + BATCH)
        sub = list(models)[lo:hi] if per_model else models

        def part(share: float, lo: int = lo, hi: int = hi) -> None:
            if progress is not None:
                progress((lo + share * (hi - lo)) / n)

        trajs = run_open_loop(sub, commands[lo:hi], timing.duration,
                              soft_start=timing.soft_start, nthread=nthread, progress=part)
        for i, (cmds, tr) in enumerate(zip(commands[lo:hi], trajs, strict=True), start=lo):
            t0, tm = _window_start(cmds, timing)
            vel[i] = tr.window(t0, None).mean_velocity_body()
            rep[i] = np.abs(tr.window(t0, tm).mean_velocity_body()
                            - tr.window(tm, None).mean_velocity_body())
    return Measured(vel, rep)


@dataclass(frozen=True)
class Calibration:
    """Measurements along the six half-directions, in HALF_DIRECTIONS order.

    Attributes:
        amplitude: stepping peak amplitude, V.
        frequency: calibration frequencies, (N,), Hz.
        velocity: measured body velocity per half-direction and frequency, (6, N, 3).
        repeat: half-window repeatability of ``velocity``, (6, N, 3).
        scan_rate: scanning-calibration rate, V/s.
        scan_velocity: measured body velocity when scanning, (6, 3).
        timing: the measurement timing.
    """

    amplitude: float
    frequency: np.ndarray
    velocity: np.ndarray
    repeat: np.ndarray
    scan_rate: float
    scan_velocity: np.ndarray
    timing: Timing

    def speed(self, h: int) -> np.ndarray:
        """Speed along half-direction ``h`` (positive when it moves the right way), (N,)."""
        axis, sign = HALF_DIRECTIONS[h]
        return sign * self.velocity[h, :, AXIS_ORDER.index(axis)]

    def scan_gain(self, h: int) -> float:
        """Scanning gain of half-direction ``h``: body speed per V/s, m/V (rad/V for theta)."""
        axis, sign = HALF_DIRECTIONS[h]
        return float(sign * self.scan_velocity[h, AXIS_ORDER.index(axis)] / self.scan_rate)


def calibrate(built: BuiltModel, *, grid: int = DEFAULT_GRID, amplitude: float | None = None,
              timing: Timing = Timing(), nthread: int = 0,
              progress: Callable[[float], None] | None = None) -> InverseMap:
    """Measure the six half-directions on ``built`` and build the inverse map.

    Args:
        built: the model to calibrate.
        grid: number of frequencies in [F_LOW, F_HIGH], >= 2.
        amplitude: stepping peak amplitude, V (default the rated voltage).
        timing: measurement timing.
        nthread: worker threads (0: all cores).
        progress: called with the share done.

    Returns:
        The inverse map with its provenance.

    Raises:
        UserError: grid < 2.
    """
    if int(grid) != grid or grid < 2:
        raise UserError(f"calibration grid {grid!r} is not accepted; give an integer >= 2")
    amp = float(built.preset.robot.tube.rated_voltage if amplitude is None else amplitude)
    freqs = np.linspace(F_LOW, F_HIGH, int(grid))
    cmds = [{a: AxisCommand.stepping(f, amp, s)} for a, s in HALF_DIRECTIONS for f in freqs]
    cmds += [{a: AxisCommand.scanning(s * SCAN_RATE)} for a, s in HALF_DIRECTIONS]
    m = measure(built, cmds, timing=timing, nthread=nthread, progress=progress)
    n = len(freqs)
    cal = Calibration(amplitude=amp, frequency=freqs,
                      velocity=m.velocity[:6 * n].reshape(6, n, 3),
                      repeat=m.repeat[:6 * n].reshape(6, n, 3), scan_rate=SCAN_RATE,
                      scan_velocity=m.velocity[6 * n:], timing=timing)
    p = built.preset
    prov = dict(format=FORMAT, version=VERSION, model_hash=built.model_hash, preset=p.name,
                seed=p.seed, numerics=dataclasses.asdict(p.numerics),
                date=datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
                grid=dict(n=n, f_low=F_LOW, f_high=F_HIGH, amplitude=amp, scan_rate=SCAN_RATE,
                          timing=dataclasses.asdict(timing)))
    return InverseMap(cal, prov)


def _monotone_count(speed: np.ndarray) -> int:
    """Length of the leading strictly increasing, positive run of ``speed``."""
    if speed[0] <= 0:
        return 0
    k = 1
    while k < len(speed) and speed[k] > speed[k - 1]:
        k += 1
    return k


@dataclass(frozen=True)
class HalfMap:
    """The inverse map of one half-direction.

    Attributes:
        axis: the body axis.
        sign: +1 or -1.
        s_min: lowest calibrated stepping speed (the mode switch), m/s or rad/s.
        s_max: highest calibrated speed, m/s or rad/s.
        scan_gain: m/V (rad/V).
        speed: calibrated speeds on the monotone band, (k,).
        frequency: their frequencies, (k,), Hz.
        loo: leave-one-out interpolation residual of each interior point, (k,) (0 at the ends).
        repeat: half-window repeatability along the axis, (k,).
    """

    axis: Axis
    sign: int
    s_min: float
    s_max: float
    scan_gain: float
    speed: np.ndarray
    frequency: np.ndarray
    loo: np.ndarray
    repeat: np.ndarray

    def frequency_for(self, speed: float) -> float:
        """Stepping frequency for a speed in [s_min, s_max], Hz."""
        return float(PchipInterpolator(self.speed, self.frequency)(speed))

    @property
    def relative_accuracy(self) -> float:
        """Relative along-axis accuracy the calibration itself measured, rho (1).

        The sum of (a) the largest relative leave-one-out PCHIP residual over the band (each
        interior point predicted from the others: it holds the point's scatter about the smooth
        law, the neighbours' scatter carried by the interpolant, and the curvature across twice
        the grid spacing, so it bounds a new measurement against the interpolant) and (b) the
        largest relative half-window repeatability over the band (the drift within a window).
        The scatter comes from discrete slip events and does not vary smoothly with speed, so
        the bound is taken over the whole band, relative to speed.
        """
        return float(np.max(self.loo / self.speed) + np.max(self.repeat / self.speed))

    def expected_error(self, speed: float) -> float:
        """Along-axis error bound for a request of ``speed`` in the band: rho * speed."""
        return self.relative_accuracy * abs(float(speed))


def _half_map(cal: Calibration, h: int) -> HalfMap:
    axis, sign = HALF_DIRECTIONS[h]
    speed = cal.speed(h)
    k = _monotone_count(speed)
    gain = cal.scan_gain(h)
    if k < 2 or not (gain > 0):
        raise UserError(f"calibration of {axis.value}{'+' if sign > 0 else '-'} is unusable: "
                        f"the speed does not rise with frequency from {cal.frequency[0]:g} Hz "
                        f"(or the scanning gain is not positive)")
    s, f = speed[:k], cal.frequency[:k]
    loo = np.zeros(k)
    for i in range(1, k - 1):
        keep = np.r_[0:i, i + 1:k]
        loo[i] = abs(float(PchipInterpolator(f[keep], s[keep])(f[i])) - s[i])
    rep = cal.repeat[h, :k, AXIS_ORDER.index(axis)]
    return HalfMap(axis, sign, float(s[0]), float(s[-1]), gain, s, f, loo, rep)


class InverseMap:
    """Requested body velocity u = [u_x, u_y, u_theta] -> one AxisCommand per axis.

    Build with :func:`calibrate`, or read with :meth:`load` / :meth:`for_model` (which check the
    provenance against the model in use).

    Args:
        calibration: the measurements.
        provenance: format, version, model hash, preset, seed, numerics, date, grid.
    """

    def __init__(self, calibration: Calibration, provenance: dict):
        self.calibration = calibration
        self.provenance = dict(provenance)
        self.halves = tuple(_half_map(calibration, h) for h in range(6))

    def half(self, axis: Axis, sign: int) -> HalfMap:
        """The map of one half-direction."""
        return self.halves[HALF_DIRECTIONS.index((axis, 1 if sign >= 0 else -1))]

    @property
    def u_limits(self) -> np.ndarray:
        """Largest calibrated |u| per axis (both signs calibrated), (3,), m/s, m/s, rad/s."""
        return np.array([min(self.half(a, 1).s_max, self.half(a, -1).s_max) for a in AXIS_ORDER])

    @property
    def mode_switch(self) -> np.ndarray:
        """|u| per axis below which the map scans instead of stepping, (3,)."""
        return np.array([max(self.half(a, 1).s_min, self.half(a, -1).s_min) for a in AXIS_ORDER])

    @property
    def relative_accuracy(self) -> np.ndarray:
        """Per axis, the worse of the two half-directions' relative accuracy rho, (3,)."""
        return np.array([max(self.half(a, 1).relative_accuracy,
                             self.half(a, -1).relative_accuracy) for a in AXIS_ORDER])

    def commands(self, u: np.ndarray, *, saturate: bool = False) -> dict[Axis, AxisCommand]:
        """Axis commands for the requested body velocity.

        Args:
            u: [u_x, u_y, u_theta], (3,), m/s, m/s, rad/s.
            saturate: clip each component to ``u_limits`` instead of refusing it.

        Returns:
            One command per axis: stepping at the rated amplitude for |u_j| >= the mode switch of
            its half-direction, scanning at u_j / gain below it (rate 0 for u_j = 0).

        Raises:
            UserError: u not 3 finite numbers, or (without ``saturate``) a component beyond the
                calibrated range.
        """
        u = np.asarray(u, dtype=float).reshape(-1)
        if u.shape != (3,) or not np.isfinite(u).all():
            raise UserError(f"requested velocity {u.tolist()!r} is not 3 finite numbers")
        lim = self.u_limits
        if saturate:
            u = np.clip(u, -lim, lim)
        elif np.any(np.abs(u) > lim * (1 + 1e-12)):
            j = int(np.argmax(np.abs(u) / lim))
            raise UserError(f"requested u_{AXIS_ORDER[j].value} = {u[j]:.6g} is beyond the "
                            f"calibrated range +-{lim[j]:.6g}; request less or recalibrate")
        out = {}
        for j, axis in enumerate(AXIS_ORDER):
            hm = self.half(axis, 1 if u[j] >= 0 else -1)
            s = abs(float(u[j]))
            if s >= hm.s_min:
                out[axis] = AxisCommand.stepping(hm.frequency_for(min(s, hm.s_max)),
                                                 self.calibration.amplitude, hm.sign)
            else:
                out[axis] = AxisCommand.scanning(hm.sign * s / hm.scan_gain)
        return out

    def table(self) -> list[dict]:
        """The calibration as rows: half-direction, frequency (Hz), speed, cross velocities."""
        rows = []
        cal = self.calibration
        for h, (axis, sign) in enumerate(HALF_DIRECTIONS):
            for i, f in enumerate(cal.frequency):
                rows.append(dict(direction=f"{axis.value}{'+' if sign > 0 else '-'}",
                                 frequency_hz=float(f), speed=float(cal.speed(h)[i]),
                                 velocity_body=[float(v) for v in cal.velocity[h, i]],
                                 repeat=float(cal.repeat[h, i, AXIS_ORDER.index(axis)])))
        return rows

    def save(self, path: str | os.PathLike) -> pathlib.Path:
        """Write the map (.npz, JSON header with the provenance) atomically."""
        cal = self.calibration
        arrays = dict(frequency=cal.frequency, velocity=cal.velocity, repeat=cal.repeat,
                      scan_velocity=cal.scan_velocity,
                      header=np.array(json.dumps(self.provenance)))
        return atomic_savez(pathlib.Path(path), arrays)

    @classmethod
    def load(cls, path: str | os.PathLike, built: BuiltModel) -> InverseMap:
        """Read a map and check that it was calibrated on ``built``.

        Raises:
            UserError: missing or corrupt file, another format version, or a map built for
                another model hash, preset, seed or numerical settings.
        """
        path = pathlib.Path(path)
        if not path.is_file():
            raise UserError(f"inverse map {path} does not exist; make it with `stickslip "
                            f"calibrate --preset {built.preset.name} --out {path}`")
        try:
            with open(path, "rb") as fh, np.load(fh, allow_pickle=False) as z:
                prov = json.loads(str(z["header"]))
                data = {k: z[k] for k in ("frequency", "velocity", "repeat", "scan_velocity")}
            if not isinstance(prov, dict) or prov.get("format") != FORMAT:
                raise UserError(f"{path} is not a stickslip_mj inverse map")
            g = prov["grid"]
            timing = Timing(**g["timing"])
            amp, rate = float(g["amplitude"]), float(g["scan_rate"])
        except UserError:
            raise
        except (OSError, ValueError, KeyError, TypeError, zipfile.BadZipFile, EOFError) as exc:
            raise UserError(f"inverse map {path} is corrupt ({type(exc).__name__})") from None
        if prov.get("version") != VERSION:
            raise UserError(f"{path} has inverse-map format version {prov.get('version')!r}; "
                            f"this build reads {VERSION}; regenerate it")
        n = data["frequency"].shape[0] if data["frequency"].ndim == 1 else -1
        shapes = dict(velocity=(6, n, 3), repeat=(6, n, 3), scan_velocity=(6, 3))
        if n < 2 or any(data[k].shape != s for k, s in shapes.items()) or not all(
                np.isfinite(v).all() for v in data.values()):
            raise UserError(f"inverse map {path} is corrupt: arrays missing, misshapen or "
                            f"non-finite")
        _check_provenance(path, prov, built)
        cal = Calibration(amp, data["frequency"], data["velocity"], data["repeat"], rate,
                          data["scan_velocity"], timing)
        return cls(cal, prov)

    @classmethod
    def for_model(cls, built: BuiltModel) -> InverseMap:
        """The shipped map of ``built.preset.name`` (stickslip_mj/data/map_<preset>.npz)."""
        return cls.load(shipped_path(built.preset.name), built)


def shipped_path(preset: str) -> pathlib.Path:
    """Where the shipped map of a preset lives."""
    return DATA_DIR / f"map_{preset}.npz"


def _check_provenance(path: pathlib.Path, prov: dict, built: BuiltModel) -> None:
    p = built.preset
    fix = f"regenerate it with `stickslip calibrate --preset {p.name} --out {path}`"
    if prov.get("preset") != p.name or prov.get("seed") != p.seed:
        raise UserError(f"inverse map {path} was calibrated for preset {prov.get('preset')!r} "
                        f"(seed {prov.get('seed')!r}), not {p.name!r} (seed {p.seed!r}); "
                        f"use that preset's map or {fix}")
    if prov.get("model_hash") != built.model_hash:
        raise UserError(f"inverse map {path} was calibrated on model files "
                        f"{str(prov.get('model_hash'))[:12]}, these are {built.model_hash[:12]}; "
                        f"{fix}")
    if prov.get("numerics") != dataclasses.asdict(p.numerics):
        raise UserError(f"inverse map {path} was calibrated with other numerical settings "
                        f"({prov.get('numerics')!r}); {fix}")


def regenerate(presets: Sequence[str] = ("nominal", "as-built"), *, grid: int = DEFAULT_GRID,
               nthread: int = 0) -> list[pathlib.Path]:
    """Recalibrate and rewrite the shipped maps (after a model change)."""
    from stickslip_mj.physics.model import build_model
    from stickslip_mj.progress import Progress

    out = []
    for name in presets:
        built = build_model(name)
        with Progress(f"calibrate {name}") as progress:
            inv = calibrate(built, grid=grid, nthread=nthread, progress=progress)
        out.append(inv.save(shipped_path(name)))
        print(f"wrote {out[-1]}")
    return out


def _main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m stickslip_mj.maps.calibration",
                                     description="Regenerate the shipped inverse maps.")
    parser.add_argument("--regenerate", action="store_true", required=True)
    parser.add_argument("--grid", type=int, default=DEFAULT_GRID)
    args = parser.parse_args(argv)
    try:
        regenerate(grid=args.grid)
    except UserError as exc:
        print(f"calibration: error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(_main())

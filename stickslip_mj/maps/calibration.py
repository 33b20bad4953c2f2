"""The calibrated inverse drive map: requested body velocity -> per-axis stepping/scanning commands.

Calibration drives the physics along each favoured half-direction (+x, -x, +y, -y, +theta,
-theta) at a fixed peak amplitude (the rated 150 V) over a grid of sawtooth frequencies, and once
in scanning mode per half-direction, and measures the steady body velocity
(:func:`stickslip_mj.maps.measure.measure`, at its default timing).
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
import os
import pathlib
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from scipy.interpolate import PchipInterpolator

from stickslip_mj.core.errors import UserError
from stickslip_mj.core.files import remake, shipped, write_npz
from stickslip_mj.core.schema import (
    FREQUENCY_MAX,
    ISO_DATE,
    TIME_MAX,
    Array,
    Num,
    Schema,
    Section,
    Text,
    velocities,
)
from stickslip_mj.maps.measure import Measured, Timing, measure
from stickslip_mj.maps.provenance import NUMERICS, check_provenance, made_on
from stickslip_mj.physics.drive import AXIS_ORDER, Axis, AxisCommand, validate_stepping
from stickslip_mj.physics.model import BuiltModel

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


def calibration_runs(grid: int) -> int:
    """Measurement runs of :func:`calibrate`: ``grid`` frequencies and a scan per half."""
    return len(HALF_DIRECTIONS) * (int(grid) + 1)


def calibrate(built: BuiltModel, *, grid: int = DEFAULT_GRID, amplitude: float | None = None,
              timing: Timing | None = None, nthread: int = 0,
              progress: Callable[[float], None] | None = None,
              measurer: Callable[..., Measured] = measure) -> InverseMap:
    """Measure the six half-directions on ``built`` and build the inverse map.

    Args:
        built: the model to calibrate.
        grid: number of frequencies in [F_LOW, F_HIGH], >= 2.
        amplitude: stepping peak amplitude, V (default the rated voltage).
        timing: measurement timing (default :class:`stickslip_mj.maps.measure.Timing`'s, the
            shipped maps' timing).
        nthread: worker threads (0: all cores).
        progress: called with the share done.
        measurer: what measures the drives, with :func:`~stickslip_mj.maps.measure.measure`'s
            arguments (default ``measure``; :func:`stickslip_mj.maps.tasks.swept_measure`
            gives one that runs on a Dask cluster).

    Returns:
        The inverse map with its provenance.

    Raises:
        UserError: grid < 2, or an amplitude outside (0, rated voltage].
    """
    if int(grid) != grid or grid < 2:
        raise UserError(f"calibration grid {grid!r} is not accepted; give an integer >= 2")
    timing = Timing() if timing is None else timing
    rated = float(built.preset.robot.tube.rated_voltage)
    amp = rated if amplitude is None else float(amplitude)
    if not 0 < amp <= rated:  # NaN fails too
        raise UserError(f"calibration amplitude {amplitude!r} V is not accepted; give a value in "
                        f"(0, {rated:g}] V (the tube's rated voltage)")
    freqs = np.linspace(F_LOW, F_HIGH, int(grid))
    cmds = [{a: AxisCommand.stepping(f, amp, s)} for a, s in HALF_DIRECTIONS for f in freqs]
    cmds += [{a: AxisCommand.scanning(s * SCAN_RATE)} for a, s in HALF_DIRECTIONS]
    m = measurer(built, cmds, timing=timing, nthread=nthread, progress=progress)
    n = len(freqs)
    cal = Calibration(amplitude=amp, frequency=freqs,
                      velocity=m.velocity[:6 * n].reshape(6, n, 3),
                      repeat=m.repeat[:6 * n].reshape(6, n, 3), scan_rate=SCAN_RATE,
                      scan_velocity=m.velocity[6 * n:], timing=timing)
    prov = dict(format=FORMAT, version=VERSION, **made_on(built),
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
        self._u_limits = np.array([min(self.half(a, 1).s_max, self.half(a, -1).s_max)
                                   for a in AXIS_ORDER])

    def half(self, axis: Axis, sign: int) -> HalfMap:
        """The map of one half-direction."""
        return self.halves[HALF_DIRECTIONS.index((axis, 1 if sign >= 0 else -1))]

    @property
    def u_limits(self) -> np.ndarray:
        """Largest calibrated |u| per axis (both signs calibrated), (3,), m/s, m/s, rad/s."""
        return self._u_limits.copy()

    def saturate(self, u: np.ndarray) -> np.ndarray:
        """The request with each component clipped to ``u_limits`` (as ``commands`` saturates).

        The environment's surrogate tier (stickslip_mj.apps.env_surrogate) moves by the saturated u
        as the physics is driven with it.
        """
        return np.clip(u, -self._u_limits, self._u_limits)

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
            u = self.saturate(u)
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
                      scan_velocity=cal.scan_velocity)
        return write_npz(path, FORMAT, VERSION, self.provenance, arrays)

    @classmethod
    def load(cls, path: str | os.PathLike, built: BuiltModel) -> InverseMap:
        """Read a map, check every field (:func:`schema`) and that it was calibrated on ``built``.

        Raises:
            UserError: missing, corrupt or foreign file, another format version, a field of the
                wrong type, shape or range or inconsistent with the others (the message names
                it), or a map built for another model hash, preset, seed or numerical settings.
        """
        path = pathlib.Path(path)
        fix = remake(path, f"stickslip calibrate --preset {built.preset.name}")
        data = schema(built).read(path, hint=fix)
        prov = data.header
        check_provenance(prov, built, what="inverse map", path=path, made="calibrated", fix=fix)
        g, a = prov["grid"], data.arrays
        timing = Timing(**{k: g["timing"][k] for k in ("soft_start", "settle", "window")})
        cal = Calibration(float(g["amplitude"]), a["frequency"], a["velocity"], a["repeat"],
                          float(g["scan_rate"]), a["scan_velocity"], timing)
        try:
            return cls(cal, prov)
        except UserError as exc:  # a half-direction whose speed does not rise with frequency
            raise UserError(f"inverse map {path}: {exc}") from None

    @classmethod
    def for_model(cls, built: BuiltModel) -> InverseMap:
        """The shipped map of ``built.preset.name`` (stickslip_mj/data/map_<preset>.npz)."""
        return cls.load(shipped("map", built.preset.name), built)


# The measurement timing (maps.measure.Timing) as a map records it.
TIMING = Section("timing", (Num("soft_start", 0, TIME_MAX, "s"), Num("settle", 0, TIME_MAX, "s"),
                            Num("window", 0, TIME_MAX, "s", lo_open=True)))
# calibrate's frequencies are np.linspace(f_low, f_high, n): remade the same way they agree to
# rounding, so 1e-12 relative refuses an edited or rescaled table, not another numpy's last bit.
_GRID_RTOL = 1e-12


def schema(built: BuiltModel) -> Schema:
    """Every field of an inverse-map file, with the ranges of ``built``'s robot and amplifier.

    The stepping amplitude is in (0, rated voltage]; the scanning rate in (0, slew rate] (a
    faster ramp cannot be followed by the amplifier); the frequency table strictly increasing
    from ``grid.f_low`` to ``grid.f_high`` (the PCHIP interpolant needs it) and drivable at the
    amplitude to its top; velocities (m/s, m/s, rad/s) bounded by ``fields.SPEED_MAX`` and
    ``fields.SPIN_MAX``; the repeatability non-negative.

    Args:
        built: the model the map is loaded for.

    Returns:
        The schema.
    """
    p = built.preset

    def band(h: dict, a: dict) -> str | None:
        g, f = h["grid"], a["frequency"]
        if not g["f_low"] < g["f_high"]:
            return (f"header fields grid.f_low = {g['f_low']:g} Hz and grid.f_high = "
                    f"{g['f_high']:g} Hz do not make a band (f_low < f_high)")
        if not (np.isclose(f[0], g["f_low"], rtol=1e-12, atol=0)
                and np.isclose(f[-1], g["f_high"], rtol=1e-12, atol=0)):
            return (f"array 'frequency' spans {f[0]:g}-{f[-1]:g} Hz; header fields grid.f_low "
                    f"and grid.f_high say {g['f_low']:g}-{g['f_high']:g} Hz")
        grid = np.linspace(g["f_low"], g["f_high"], len(f))
        if not np.allclose(f, grid, rtol=_GRID_RTOL, atol=0):
            i = int(np.flatnonzero(~np.isclose(f, grid, rtol=_GRID_RTOL, atol=0))[0])
            return (f"array 'frequency' [{i}] = {f[i]:.6g} Hz is not on the calibration grid "
                    f"of grid.n = {len(f)} from grid.f_low to grid.f_high ({grid[i]:.6g} Hz)")
        try:
            validate_stepping(float(f[-1]), float(g["amplitude"]),
                              rated_voltage=p.robot.tube.rated_voltage, amplifier=p.amplifier)
        except UserError as exc:
            return f"array 'frequency' cannot be driven to its top: {exc}"
        return None

    return Schema(
        what="inverse map", format=FORMAT, version=VERSION,
        fields=(
            Text("model_hash"), Text("preset"), Num("seed", integer=True, nullable=True),
            NUMERICS, Text("date", **ISO_DATE),
            Section("grid", (
                Num("n", 2, None, integer=True, dim="n"),
                Num("f_low", 0, FREQUENCY_MAX, "Hz", lo_open=True),
                Num("f_high", 0, FREQUENCY_MAX, "Hz", lo_open=True),
                Num("amplitude", 0, p.robot.tube.rated_voltage, "V", lo_open=True),
                Num("scan_rate", 0, p.amplifier.slew_rate, "V/s", lo_open=True),
                TIMING,
            )),
        ),
        arrays=(
            Array("frequency", ("n",), 0, FREQUENCY_MAX, "Hz", increasing=True,
                  dtype="float64"),
            velocities("velocity", (6, "n", 3), dtype="float64"),
            velocities("repeat", (6, "n", 3), signed=False, dtype="float64"),
            velocities("scan_velocity", (6, 3), dtype="float64"),
        ),
        checks=(band,),
    )


def regenerate(presets: Sequence[str] = ("nominal", "as-built"), *, grid: int = DEFAULT_GRID,
               nthread: int = 0) -> list[pathlib.Path]:
    """Recalibrate and rewrite the shipped maps (after a model change)."""
    from stickslip_mj.core.progress import Progress
    from stickslip_mj.physics.model import build_model

    out = []
    for name in presets:
        built = build_model(name)
        with Progress(f"calibrate {name}") as progress:
            inv = calibrate(built, grid=grid, nthread=nthread, progress=progress)
        out.append(inv.save(shipped("map", name)))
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

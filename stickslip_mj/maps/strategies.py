"""Drive strategies: how a requested body velocity becomes the axis commands of the six channels.

All three start from the calibrated inverse map (:class:`~stickslip_mj.maps.calibration.
InverseMap`: speed against frequency along each favoured half-direction at the rated amplitude)
and hand :class:`~stickslip_mj.physics.drive.Drive` per-axis commands, which it turns into the
six channel waveforms. They differ in how a mixed request shares the channels:

* ``superpose`` (the default, today's drive): each component gets its own one-axis command at the
  rated amplitude and its own frequency; the drive sums the axis waveforms on every electrode
  and clips the sum at the rail (+-rated). A mixed request clips wherever two sawtooth peaks
  meet on one channel.
* ``budget``: the same per-axis sawtooths, with amplitudes scaled so that the sum of their peaks
  on every channel, sum_k A_k |w_k,ch|, stays within the rail: clipping never acts. The shares
  are proportional to each component's need, phi_k = |u_k| / u_limit_k, scaled up until the
  tightest channel is full, and capped at the rated amplitude. The speed lost to the smaller
  amplitude is recovered by frequency: at amplitude A the speed is assumed to be the rated one
  times the amplitude law h(A) = (A - A0) / (rated - A0) (:class:`AmplitudeLaw`), so the axis
  runs at the calibrated frequency of |u_k| / h(A_k), held at the top of its band when that is
  beyond it. A component below its mode switch steps at the band's lowest frequency at the
  amplitude the law gives, instead of scanning (a scan's level would take the whole stroke).
* ``vector``: one common frequency and phase for all channels (synced commands, one flyback per
  cycle), the amplitude ratios setting the direction of the tip path. Each axis's step per
  cycle is assumed to scale with its amplitude share alpha_k = A_k / rated (linear through zero:
  the tip path is one straight stroke, whose largest channel is at the rail, so the zero-step
  threshold acts on the whole stroke, not per axis) times its calibrated step at that frequency,
  S_k(f) = v_k(f) / f. Then u_k = f alpha_k S_k(f), and the largest channel at the rail,
  max_ch |sum_k alpha_k w_k,ch| = 1, gives f = max_ch |sum_k u_k / S_k(f) w_k,ch|, solved by
  fixed-point iteration within the band. Beyond the band's top all amplitudes scale down
  together: the speed falls short but the direction holds. Below its bottom the peak channel's
  amplitude follows the amplitude law.

A request with one non-zero component is the inverse map's own command under every strategy:
the strategies differ only where channels are shared. A mixed request whose components are all
below their mode switches steps too under budget and vector (at the band's lowest frequency, the
amplitude from the law): superposed scans would share the stroke and clip as the sawtooths do.
The amplitude law is least accurate there, near the zero-step threshold.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

import numpy as np
from scipy.interpolate import PchipInterpolator

from stickslip_mj.core.errors import UserError
from stickslip_mj.maps.calibration import HalfMap, InverseMap
from stickslip_mj.physics.drive import AXIS_ORDER, Axis, AxisCommand, Mode, axis_weights
from stickslip_mj.physics.hardware import Robot


class DriveStrategy(enum.Enum):
    """How a mixed request shares the six channels (see the module docstring)."""

    SUPERPOSE = "superpose"
    BUDGET = "budget"
    VECTOR = "vector"


DRIVES = tuple(s.value for s in DriveStrategy)
DEFAULT_DRIVE = DriveStrategy.SUPERPOSE.value
# The strategy with the smallest mixed-direction error as measured (docs/drive_strategies.md,
# mean |e|/|u| of the mixed requests: vector 11.0 / 23.8 / 24.6% in xy / x-theta / y-theta,
# superpose 18.4 / 32.4 / 28.8%, budget 19.0 / 39.9 / 34.0%): the default of `stickslip
# errormap` and of the whole-space map. The library's default stays superpose, the drive the
# shipped per-axis maps and error maps were measured with.
BEST_DRIVE = DriveStrategy.VECTOR.value
# Fixed-point iterations of the vector strategy's frequency: S_k(f) changes by a few % over the
# band, so the iteration contracts fast; 30 steps settle it to well below 1e-9 relative.
_ITERATIONS = 30


def drive_strategy(name: str | DriveStrategy) -> DriveStrategy:
    """The strategy named ``name``.

    Raises:
        UserError: an unknown name.
    """
    if isinstance(name, DriveStrategy):
        return name
    try:
        return DriveStrategy(name)
    except ValueError:
        raise UserError(f"drive {name!r} is not accepted; accepted: {', '.join(DRIVES)}"
                        ) from None


@dataclass(frozen=True)
class AmplitudeLaw:
    """Step per cycle against sawtooth amplitude, as a share of the rated amplitude's step.

    h(A) = (A - offset) / (rated - offset), 0 below the offset. Measured on the as-built robot
    (``benchmarks/drive_strategies.py`` prints it; x, y and theta at 300 and 900 Hz, 40, 75,
    110, 150 V): shares 0.24-0.27, 0.48-0.51, 0.69-0.74 at 40, 75, 110 V, against 0.267, 0.500,
    0.733 for a line through zero; a line through (A0, 0) fits them with A0 = 3-7 V, and the
    zero-step amplitude is 5-8 V (model 0.2.0; 10 V on 0.3.0, docs/physics.md); 4 V is taken.

    Attributes:
        offset: A0, V.
    """

    offset: float = 4.0

    def share(self, amplitude: float, rated: float) -> float:
        """h(amplitude), in [0, 1] for amplitude in [0, rated]."""
        return max(0.0, (amplitude - self.offset) / (rated - self.offset))

    def amplitude(self, share: float, rated: float) -> float:
        """The amplitude whose step is ``share`` of the rated one, V."""
        return self.offset + float(share) * (rated - self.offset)


def _forward(hm: HalfMap, frequency: float) -> float:
    """Calibrated speed of a half-direction at ``frequency`` (within its band), m/s or rad/s."""
    f = min(max(frequency, hm.frequency[0]), hm.frequency[-1])
    return float(PchipInterpolator(hm.frequency, hm.speed)(f))


@dataclass(frozen=True)
class DrivePlanner:
    """Requested body velocity -> axis commands under one drive strategy.

    Args:
        inverse: the calibrated inverse map.
        robot: the robot (its leg angles give the channel weights, its rated voltage the rail).
        strategy: the strategy.
        law: the amplitude law the ``budget`` strategy and the ``vector`` strategy's low end use.
    """

    inverse: InverseMap
    robot: Robot
    strategy: DriveStrategy = DriveStrategy.SUPERPOSE
    law: AmplitudeLaw = AmplitudeLaw()

    def commands(self, u: np.ndarray, *, saturate: bool = False) -> dict[Axis, AxisCommand]:
        """Axis commands for the requested body velocity (as :meth:`InverseMap.commands`).

        Args:
            u: [u_x, u_y, u_theta], (3,), m/s, m/s, rad/s.
            saturate: clip each component to the calibrated limits instead of refusing it.

        Returns:
            One command per axis.

        Raises:
            UserError: see :meth:`InverseMap.commands`.
        """
        base = self.inverse.commands(u, saturate=saturate)
        u = np.clip(np.asarray(u, float).reshape(3), -self.inverse.u_limits,
                    self.inverse.u_limits)
        active = [j for j in range(3) if u[j] != 0.0]
        if self.strategy is DriveStrategy.SUPERPOSE or len(active) < 2:
            return base
        if self.strategy is DriveStrategy.BUDGET:
            return self._budget(u, active, base)
        return self._vector(u, active, base)

    @property
    def _rated(self) -> float:
        return float(self.robot.tube.rated_voltage)

    def _half(self, u: np.ndarray, j: int) -> HalfMap:
        return self.inverse.half(AXIS_ORDER[j], 1 if u[j] >= 0 else -1)

    def _budget(self, u: np.ndarray, active: list[int], base: dict) -> dict:
        w = np.abs(axis_weights(self.robot))
        phi = np.zeros(3)
        phi[active] = np.abs(u[active]) / self.inverse.u_limits[active]
        share = np.minimum(1.0, phi / float(np.max(phi @ w)))
        out = dict(base)
        for j in active:
            hm = self._half(u, j)
            amp = share[j] * self._rated
            need = abs(float(u[j])) / max(self.law.share(amp, self._rated), 1e-12)
            if need <= hm.s_min:
                # Slower than the band's bottom at this amplitude: lower the amplitude instead.
                f = float(hm.frequency[0])
                amp = min(amp, self.law.amplitude(abs(float(u[j])) / hm.s_min, self._rated))
            else:
                f = hm.frequency_for(min(need, hm.s_max))
            out[AXIS_ORDER[j]] = AxisCommand.stepping(f, amp, hm.sign)
        # The law's offset can lift a small share above its budget: keep the sum on the rail.
        over = channel_peak(out, self.robot) / self._rated
        if over > 1.0:
            for j in active:
                c = out[AXIS_ORDER[j]]
                out[AXIS_ORDER[j]] = AxisCommand.stepping(c.frequency, c.amplitude / over,
                                                          c.direction)
        return out

    def _vector(self, u: np.ndarray, active: list[int], base: dict) -> dict:
        w = axis_weights(self.robot)
        halves = {j: self._half(u, j) for j in active}
        lo = max(float(hm.frequency[0]) for hm in halves.values())
        hi = min(float(hm.frequency[-1]) for hm in halves.values())
        f = lo
        for _ in range(_ITERATIONS):
            step = np.zeros(3)  # u_k / S_k(f): cycles per second of rated-amplitude steps
            for j, hm in halves.items():
                step[j] = u[j] * f / _forward(hm, f)
            f = min(max(float(np.max(np.abs(step @ w))), lo), hi)
        step = np.zeros(3)
        for j, hm in halves.items():
            step[j] = u[j] * f / _forward(hm, f)
        alpha = step / f  # amplitude shares, signed
        peak = float(np.max(np.abs(alpha @ w)))
        if peak > 1.0:  # beyond the band's top: all shares scale down together
            alpha = alpha / peak
        elif peak < 1.0 and f <= lo:  # below its bottom: the peak channel follows the law
            alpha = alpha * self.law.amplitude(peak, self._rated) / (peak * self._rated)
        out = dict(base)
        for j in active:
            a = float(alpha[j])
            out[AXIS_ORDER[j]] = AxisCommand.stepping(f, abs(a) * self._rated,
                                                      1 if a >= 0 else -1, sync=True)
        return out


def planner(inverse: InverseMap, robot: Robot, drive: str | DriveStrategy = DEFAULT_DRIVE
            ) -> DrivePlanner:
    """The planner of the strategy named ``drive`` over ``inverse``.

    Raises:
        UserError: an unknown drive name.
    """
    return DrivePlanner(inverse, robot, drive_strategy(drive))


def channel_peak(commands: dict[Axis, AxisCommand], robot: Robot) -> float:
    """Upper bound of |channel voltage| the stepping commands can reach, V (before clipping).

    Per-axis sawtooths at their own frequencies meet their peaks at some time, so the bound is
    max_ch sum_k A_k |w_k,ch|; synced axes share one phase, so theirs is max_ch |sum_k d_k A_k
    w_k,ch|, their exact peak. Scanning axes are not counted.
    """
    w = axis_weights(robot)
    free, synced = np.zeros(6), np.zeros(6)
    for axis, c in commands.items():
        if c.mode is not Mode.STEPPING or c.frequency <= 0 or c.amplitude <= 0:
            continue
        k = AXIS_ORDER.index(axis)
        if c.sync:
            synced += c.direction * c.amplitude * w[k]
        else:
            free += c.amplitude * np.abs(w[k])
    return float(np.max(free + np.abs(synced)))

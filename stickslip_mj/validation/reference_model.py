"""The exact reference's model: the robot reduced to one lumped body on its tubes, event-driven.

:class:`Lumped` holds the reduction of a preset (the body, the tips, the tube springs and
dampers, the friction); :class:`Sawtooth` the drive; :func:`advance` integrates one stick or slip
phase to the next event with ``solve_ivp`` (tolerance :data:`RTOL`). The runs built on it, and
the reasoning of the reduction, are :mod:`stickslip_mj.validation.reference`.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp

from stickslip_mj.core.errors import SimulationError, UserError
from stickslip_mj.physics.drive import flyback_time
from stickslip_mj.physics.hardware import GRAVITY, Amplifier, Imperfections
from stickslip_mj.physics.params import Preset

RTOL = 1e-10  # solve_ivp relative tolerance
STUCK = 0  # mode value; +1 / -1: sliding with that sign of the foot velocity

# The drive-chain fields this reduction models (min_flyback through drive.flyback_time). A field
# added to Amplifier (a new stage of the drive chain) is refused until the reference models it: a
# silently wrong reference would be worse than none.
_AMPLIFIER_FIELDS = {"slew_rate", "bandwidth_tau", "min_flyback", "max_flyback_fraction",
                     "dac_bits"}


@dataclass(frozen=True)
class Lumped:
    """The reduced (one lumped leg) problem's parameters.

    Attributes:
        platform_mass: M_p, kg.
        leg_mass: m, the three tips' modal masses, kg.
        stiffness: K, N/m.
        damping: C, N*s/m.
        force_per_volt: F_a / v_f, N/V.
        tau: amplifier filter time constant, s (``math.inf``: the filtered voltage holds).
        friction_bound: F_max = mu * M * g, N.
    """

    platform_mass: float
    leg_mass: float
    stiffness: float
    damping: float
    force_per_volt: float
    tau: float
    friction_bound: float

    @staticmethod
    def of(preset: Preset) -> Lumped:
        """The lumped parameters of a preset (refused where the reduction is not exact).

        Raises:
            UserError: a preset with imperfections, asymmetric legs, or drive-chain or tube
                fields the reference does not model.
        """
        _check_reducible(preset)
        r, tube = preset.robot, preset.robot.tube
        return Lumped(platform_mass=r.platform_mass, leg_mass=3 * r.tip_mass,
                      stiffness=3 * tube.stiffness, damping=3 * r.tube_damping,
                      force_per_volt=3 * tube.actuator_gain, tau=preset.amplifier.bandwidth_tau,
                      friction_bound=r.friction * r.total_mass * GRAVITY)


def with_tube_damping(preset: Preset, damping: float) -> Preset:
    """A copy of ``preset`` whose slide joints have viscous damping ``damping``, N*s/m.

    The damping is derived from the tube's quality factor (``Robot.tube_damping``), so this sets
    Q_m = sqrt(k m_tip) / damping.

    Raises:
        UserError: a damping that is not finite and > 0.
    """
    if not (math.isfinite(damping) and damping > 0):
        raise UserError(f"damping {damping!r} N*s/m is not accepted; give a finite value > 0")
    r = preset.robot
    q = math.sqrt(r.tube.stiffness * r.tip_mass) / damping
    tube = dataclasses.replace(r.tube, quality_factor=q)
    return dataclasses.replace(preset, robot=dataclasses.replace(r, tube=tube))


def _check_reducible(preset: Preset) -> None:
    extra = sorted({f.name for f in dataclasses.fields(Amplifier)} - _AMPLIFIER_FIELDS)
    if extra:
        raise UserError(f"the reference does not model the Amplifier field(s) "
                        f"{', '.join(extra)}; it models {', '.join(sorted(_AMPLIFIER_FIELDS))}")
    if preset.imperfections != Imperfections():
        raise UserError(f"preset {preset.name!r} has imperfections; the reference is exact only "
                        f"for a symmetric robot (e.g. 'nominal')")
    legs = preset.robot.leg_positions()
    if np.abs(legs.mean(axis=0)).max() > 1e-9 * preset.robot.leg_radius:
        raise UserError(f"preset {preset.name!r}: the legs are not placed symmetrically about the "
                        f"platform centre; the reference needs equal foot loads")


@dataclass(frozen=True)
class Sawtooth:
    """The continuous axis waveform of a stepping command (what Drive samples).

    With ``ramp = 1 - fly`` (shares of the period) and phase ``p`` in [0, 1): on the ramp
    (``p < ramp``) ``v = -d A (-1 + 2 p / ramp)``, on the flyback ``v = -d A (1 - 2 (p - ramp) /
    fly)`` (d: direction). Time 0 is at phase ``ramp / 2`` (v = 0), where Drive enters a sawtooth
    from rest; Drive's sample k (k = 1, 2, ...) is this waveform at ``t = k dt``.

    Attributes:
        frequency: Hz.
        amplitude: peak A, V.
        direction: +1 or -1.
        fly: flyback share of the period.
    """

    frequency: float
    amplitude: float
    direction: int
    fly: float

    @staticmethod
    def of(frequency: float, amplitude: float, amplifier: Amplifier, direction: int = 1
           ) -> Sawtooth:
        """The sawtooth Drive generates for this command (same flyback share as Drive)."""
        fly = min(flyback_time(amplitude, amplifier) * frequency, amplifier.max_flyback_fraction)
        return Sawtooth(float(frequency), float(amplitude), int(direction), float(fly))

    @property
    def ramp(self) -> float:
        """Ramp share of the period."""
        return 1.0 - self.fly

    @property
    def period(self) -> float:
        """Period, s."""
        return 1.0 / self.frequency

    @property
    def ramp_slope(self) -> float:
        """dv/dt on the ramp, V/s."""
        return -self.direction * 2 * self.amplitude * self.frequency / self.ramp

    def value(self, t: np.ndarray | float) -> np.ndarray:
        """v(t), V."""
        p = np.mod(self.ramp / 2 + self.frequency * np.asarray(t, float), 1.0)
        s = np.where(p < self.ramp, -1.0 + 2.0 * p / self.ramp,
                     1.0 - 2.0 * (p - self.ramp) / max(self.fly, 1e-300))
        return -self.direction * self.amplitude * s

    def pieces(self, cycle: int) -> list[tuple[float, float, float, float]]:
        """The linear pieces of cycle ``cycle`` (t from cycle/f to (cycle+1)/f).

        Returns:
            [(t0, t1, v(t0), dv/dt)], three pieces: the second half of the ramp, the flyback,
            the first half of the next ramp (a zero-length flyback is dropped).
        """
        T, r, a, d = self.period, self.ramp, self.amplitude, self.direction
        t0 = cycle * T
        t_fb, t_fe, t1 = t0 + r / 2 * T, t0 + (r / 2 + self.fly) * T, t0 + T
        slope = self.ramp_slope
        out = [(t0, t_fb, 0.0, slope)]
        if self.fly > 0:
            out.append((t_fb, t_fe, -d * a, d * 2 * a / (self.fly * T)))
        out.append((t_fe, t1, d * a, slope))
        return out


@dataclass
class State:
    """The reduced problem's state (mutable, advanced in place by :func:`advance`).

    Attributes:
        t: s.
        x: platform position X, m.
        v: platform velocity X', m/s.
        s: foot position, m.
        w: foot velocity, m/s (exactly 0 while stuck).
        vf: filtered voltage, V.
        mode: STUCK (0), or +1 / -1 sliding with that sign of w.
    """

    t: float
    x: float
    v: float
    s: float
    w: float
    vf: float
    mode: int = STUCK

    def vector(self) -> np.ndarray:
        """[x, v, s, w, vf]."""
        return np.array([self.x, self.v, self.s, self.w, self.vf])


@dataclass
class Tally:
    """What :func:`advance` collects: slip time, extrema of X and optional samples."""

    slip_time: float = 0.0
    extrema: list[tuple[float, float]] = dataclasses.field(default_factory=list)  # (t, X)
    switches: int = 0
    samples: list[np.ndarray] | None = None  # rows [t, X, s, vf, v, mode], when recording


def needed_friction(lp: Lumped, y: np.ndarray) -> float:
    """Friction that holds the foot still in state y = [X, X', s, w, v_f], N (= M_p X'')."""
    x, v, s, _, vf = y
    return lp.stiffness * (s - x) - lp.damping * v - lp.force_per_volt * vf


def _rhs(t, y, lp: Lumped, mode: int, t0: float, v0: float, slope: float):
    x, v, s, w, vf = y
    dvf = (v0 + slope * (t - t0) - vf) / lp.tau
    fa = lp.force_per_volt * vf
    if mode == STUCK:
        return [v, (lp.stiffness * (s - x) - lp.damping * v - fa) / lp.platform_mass, 0.0, 0.0,
                dvf]
    legs = lp.stiffness * (s - x) + lp.damping * (w - v) - fa  # legs' force on the platform
    return [v, legs / lp.platform_mass, w, (-legs - mode * lp.friction_bound) / lp.leg_mass,
            dvf]


def _event(fun, direction: float, terminal: bool):
    fun.direction = direction
    fun.terminal = terminal
    return fun


def advance(lp: Lumped, st: State, t1: float, v0: float, slope: float, *, atol: np.ndarray,
            tally: Tally | None = None, rtol: float = RTOL, samples: int = 0) -> None:
    """Advance ``st`` to ``t1`` under the linear voltage ``v(t) = v0 + slope (t - st.t)``.

    The mode switches (stick to slip at ``|F| = F_max``, slip to stick or reversal at ``w = 0``)
    are located by terminal events and the integration restarts there.

    Args:
        lp: the lumped parameters.
        st: the state, advanced in place.
        t1: end time, s.
        v0: voltage at ``st.t``, V.
        slope: dV/dt, V/s.
        atol: absolute tolerances of [X, X', s, w, v_f].
        tally: collects slip time, extrema of X and samples.
        rtol: relative tolerance.
        samples: when > 0 and ``tally.samples`` is a list, this many dense samples per segment.

    Raises:
        SimulationError: the integrator failed or the modes chatter without time passing.
    """
    ta = st.t
    fmax = lp.friction_bound
    stalls = 0
    while st.t < t1:
        y = st.vector()
        if st.mode == STUCK and abs(needed_friction(lp, y)) > fmax:
            st.mode = -int(np.sign(needed_friction(lp, y)))
            st.w = 0.0
            continue
        vstart = v0 + slope * (st.t - ta)
        ts = st.t
        # The switch events read their "inside" value at the segment's start: a segment starts
        # on the switching surface (w = 0 for a new slide, |F| near F_max for a new stick) and
        # solve_ivp would take that zero for a root. The first real crossing after the start is
        # then the one found.
        events = [_event(lambda t, y, *a: y[1], 0.0, False)]  # X' = 0: extrema of X
        if st.mode == STUCK:
            events += [
                _event(lambda t, y, *a, ts=ts: needed_friction(lp, y) - fmax if t > ts
                       else -fmax, 1.0, True),
                _event(lambda t, y, *a, ts=ts: -needed_friction(lp, y) - fmax if t > ts
                       else -fmax, 1.0, True),
            ]
        else:
            sigma = st.mode
            events.append(_event(lambda t, y, *a, sg=sigma, ts=ts: sg * y[3] if t > ts
                                 else 1.0, -1.0, True))
        sol = solve_ivp(_rhs, (st.t, t1), y, method="DOP853", rtol=rtol, atol=atol,
                        events=events, args=(lp, st.mode, st.t, vstart, slope),
                        dense_output=bool(samples and tally is not None
                                          and tally.samples is not None))
        if sol.status < 0:
            raise SimulationError(f"the reference integrator failed at t = {st.t:.6g} s: "
                                  f"{sol.message}")
        t_end = float(sol.t[-1])
        y_end = sol.y[:, -1]
        hit = None
        if sol.status == 1:
            for k in range(1, len(events)):
                if sol.t_events[k].size:
                    hit, t_end, y_end = k, float(sol.t_events[k][0]), sol.y_events[k][0]
                    break
        if tally is not None:
            tally.extrema.extend((float(t), float(yy[0]))
                                 for t, yy in zip(sol.t_events[0], sol.y_events[0], strict=True)
                                 if t <= t_end)
            if st.mode != STUCK:
                tally.slip_time += t_end - st.t
            if sol.sol is not None and t_end > st.t:
                tt = np.linspace(st.t, t_end, samples)
                yy = sol.sol(tt)
                tally.samples.append(np.column_stack(
                    [tt, yy[0], yy[2], yy[4], vstart + slope * (tt - st.t),
                     np.full(tt.size, st.mode)]))
        stalls = stalls + 1 if t_end - st.t <= 1e-9 * (t1 - ta) else 0
        if stalls > 50:
            raise SimulationError(f"the reference modes chatter at t = {st.t:.9g} s")
        st.t, st.x, st.v, st.s, st.w, st.vf = t_end, *(float(q) for q in y_end)
        if hit is None:
            break
        if tally is not None:
            tally.switches += 1
        if st.mode == STUCK:
            # F = +F_max (event 1): the foot is pushed along -x and slides that way, and back.
            st.mode = -1 if hit == 1 else 1
            st.w = 0.0
        else:
            st.w = 0.0
            p = -needed_friction(lp, st.vector())  # non-friction force on the held foot
            st.mode = STUCK if abs(p) <= fmax else int(np.sign(p))

"""Exact event-driven Coulomb reference for the stick-slip step of a symmetric pure x (or y) drive.

MuJoCo's friction is a soft, regularised constraint. This module solves a reduced problem with
exact (set-valued) Coulomb friction, so that the MuJoCo step can be validated against it
(``benchmarks/reference_check.py``).

The reduction
-------------
For a robot without imperfections (three identical legs, centre of mass over the centroid of the
feet) under a pure x drive, each leg's radial channel carries ``cos(a_i) * v`` and its tangential
channel ``-sin(a_i) * v`` (:func:`stickslip_mj.physics.drive.axis_weights`). The actuator filter
is linear, so the filtered channel voltages keep these weights, and the two slide-joint forces
of leg i sum to
``gain * v_f * (cos a (cos a, sin a) + sin a (sin a, -cos a)) = gain * v_f * (1, 0)``: the same
force along world +x on every tip (for body y: along +y, with the same equations). The springs and
dampers of the two joints are equal, so the tip deflection ``u`` stays along x and is the same on
every leg; the yaw moments cancel (the leg positions sum to zero) and the platform translates
without rotation. Each foot carries ``N = M g / 3`` (M = ``robot.total_mass``).

Lumping the three legs into one (mass ``m = 3 * tip_mass``, stiffness ``K = 3 k``, damping
``C = 3 c`` (c: :func:`tube_damping`), actuator force ``F_a = 3 * gain * v_f``, friction bound
``F_max = mu M g``), with platform position X (mass ``M_p = platform_mass``), foot position
``s = X + u`` and foot velocity ``w = s'``::

    v_f'    = (v(t) - v_f) / tau                        (amplifier, dyntype filterexact)
    M_p X'' = K (s - X) + C (w - X') - F_a              (reaction of the legs on the platform)
    m   s'' = F_a - K (s - X) - C (w - X') + F          (the slide joints; F: friction)

The slide-joint force ``gain * act`` acts on the tip along the joint axis, the joint spring gives
``-k u`` and the damper ``-c u'``; the platform gets the opposite. ``v(t)`` is the axis value of
the sawtooth (:class:`Sawtooth`, the continuous waveform of :meth:`Drive._advance`): with
direction +1 the slow ramp falls from +A to -A and the flyback rises in ``2 A / slew_rate``.

Modes (exact Coulomb friction, no regularisation):

* stuck (``w = 0``, s fixed): ``M_p X'' = K (s - X) - C X' - F_a``. Friction is whatever holds the
  foot: ``F = M_p X''`` (the sum of the two equations with ``s'' = 0``). The foot sticks while
  ``|F| <= F_max``; when ``|F|`` reaches ``F_max`` it slips, in the direction of the non-friction
  force on it, ``P = F_a - K (s - X) + C X' = -F``.
* sliding with ``sign(w) = sigma``: ``F = -sigma F_max``. When w reaches zero the foot sticks if
  the force needed to hold it is within the bound (``|P| <= F_max``) and otherwise slides on in the
  direction of P.

Each mode is integrated with ``scipy.integrate.solve_ivp`` (DOP853, rtol 1e-10) between the
waveform's breakpoints (flyback start and end, and the cycle boundaries), with terminal events at
the mode switches, restarting there. The local extrema of X (``X' = 0``, non-terminal events) give
the exact back-slip.

What the reduction leaves out: tilting and rocking of the platform (the friction acts at the
feet, 12.5 mm below the centre of mass, so MuJoCo's platform pitches and shifts the normal loads
from the rear feet to the front ones, and the feet break away one by one), changes of the normal
load (vertical dynamics), bounce and lift-off of the feet, the compliance of the contact (MuJoCo's
solref spring and damper), MuJoCo's creep of a "stuck" foot under a tangential force (soft
friction), the per-step zero-order hold of the drive and its DAC quantisation.

Units are SI (m, kg, s, N, V).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp
from scipy.linalg import expm
from scipy.optimize import brentq

from stickslip_mj.core.errors import SimulationError, UserError
from stickslip_mj.physics.drive import Axis, validate_stepping
from stickslip_mj.physics.params import Preset, get_preset
from stickslip_mj.validation.reference_model import (
    RTOL,
    Lumped,
    Sawtooth,
    State,
    Tally,
    advance,
)

SETTLE_RTOL = 1e-4  # two consecutive windows' mean steps agree to this share
MAX_CYCLES = 4000  # give up (SimulationError) when not settled after this many cycles
_AXES = {"x": Axis.X, "y": Axis.Y}


@dataclass(frozen=True)
class Trace:
    """Time series of the last recorded cycles (for plots).

    Attributes:
        t: s, from the start of the recorded cycles.
        platform: X, m (relative to its value at the first sample).
        foot: s, m (same origin as ``platform``).
        filtered_voltage: v_f, V.
        voltage: v, V.
        mode: 0 stuck, +1 / -1 sliding.
    """

    t: np.ndarray
    platform: np.ndarray
    foot: np.ndarray
    filtered_voltage: np.ndarray
    voltage: np.ndarray
    mode: np.ndarray


@dataclass(frozen=True)
class ReferenceResult:
    """Steady state of the reference for one drive.

    Attributes:
        preset: name of the preset.
        axis: "x" or "y".
        frequency: Hz.
        amplitude: V.
        direction: +1 or -1.
        step_per_cycle: mean platform displacement per cycle over the settled window, m.
        foot_step_per_cycle: mean foot displacement per cycle over the same window (equal to the
            step in a periodic steady state; exactly 0 when the feet never slip), m.
        back_slip: mean over the settled cycles of the largest backward excursion of the
            platform within a cycle (the definition of ``laws.back_slip``; cycles start at mid
            ramp, where Drive's phase starts), m.
        back_slip_per_cycle: per settled cycle, m.
        cycles: cycles simulated until settled.
        window: cycles per settling window.
        settle_error: estimated remaining relative error of the mean step: the last change of
            the window means times the geometric tail of the transient (see :func:`simulate`).
        slip_fraction: share of the time the feet slide in the settled window.
        stick_fraction: 1 - slip_fraction.
        switches_per_cycle: mode switches per cycle in the settled window.
        trace: time series of recorded extra cycles, or None.
    """

    preset: str
    axis: str
    frequency: float
    amplitude: float
    direction: int
    step_per_cycle: float
    foot_step_per_cycle: float
    back_slip: float
    back_slip_per_cycle: np.ndarray
    cycles: int
    window: int
    settle_error: float
    slip_fraction: float
    stick_fraction: float
    switches_per_cycle: float
    trace: Trace | None = None


def _resolve(preset: Preset | str, axis: str | Axis) -> tuple[Preset, str]:
    p = get_preset(preset) if isinstance(preset, str) else preset
    name = axis.value if isinstance(axis, Axis) else axis
    if name not in _AXES:
        raise UserError(f"axis {axis!r} is not supported by the reference; accepted: "
                        f"{', '.join(_AXES)} (theta has no one-leg reduction)")
    return p, name


def _tolerances(lp: Lumped, preset: Preset) -> np.ndarray:
    """Absolute tolerances scaled to the motion: RTOL of the half stroke at rated voltage."""
    d = preset.robot.tube.deflection_per_volt * preset.robot.tube.rated_voltage
    w_tip = math.sqrt(lp.stiffness / lp.leg_mass)
    return RTOL * np.array([d, d * w_tip, d, d * w_tip, preset.robot.tube.rated_voltage])


def _stuck_matrix(lp: Lumped) -> tuple[np.ndarray, np.ndarray]:
    """Stuck dynamics z' = A z + b v of z = [X - s, X', v_f]."""
    k, c, mp = lp.stiffness, lp.damping, lp.platform_mass
    a = np.array([[0.0, 1.0, 0.0],
                  [-k / mp, -c / mp, -lp.force_per_volt / mp],
                  [0.0, 0.0, -1.0 / lp.tau]])
    b = np.array([0.0, 0.0, 1.0 / lp.tau])
    return a, b


def stuck_orbit(lp: Lumped, saw: Sawtooth, atol: np.ndarray) -> tuple[np.ndarray, float]:
    """The periodic motion with the feet held forever, and the largest friction it needs.

    The stuck dynamics are linear: one period maps z = [X - s, X', v_f] to ``Phi z + psi`` with
    ``Phi = expm(A T)`` (exact) and ``psi`` the response from rest (integrated over the three
    pieces); the periodic orbit starts at ``z* = (I - Phi)^-1 psi``. The largest ``|F|`` along it
    is taken at the zeros of ``dF/dt`` (events) and the piece ends.

    Args:
        lp: the lumped parameters.
        saw: the waveform.
        atol: absolute tolerances of [X, X', s, w, v_f] (the X, X', v_f ones are used).

    Returns:
        z* at t = 0 (mid ramp), and the peak |F| along the orbit, N.
    """
    a, b = _stuck_matrix(lp)
    tol = atol[[0, 1, 4]] * 1e-2

    def rhs(t, z, t0, v0, slope):
        return a @ z + b * (v0 + slope * (t - t0))

    def force(z):
        return -lp.stiffness * z[0] - lp.damping * z[1] - lp.force_per_volt * z[2]

    def dforce(t, z, t0, v0, slope):
        return force(rhs(t, z, t0, v0, slope))

    def run(z, events=None):
        peak = abs(force(z))
        for t0, t1, v0, slope in saw.pieces(0):
            sol = solve_ivp(rhs, (t0, t1), z, method="DOP853", rtol=1e-12, atol=tol,
                            args=(t0, v0, slope), events=events)
            z = sol.y[:, -1]
            for zz in ([] if events is None else sol.y_events[0]):
                peak = max(peak, abs(force(zz)))
            peak = max(peak, abs(force(z)))
        return z, peak

    psi, _ = run(np.zeros(3))
    z0 = np.linalg.solve(np.eye(3) - expm(a * saw.period), psi)
    _, peak = run(z0, events=[dforce])
    return z0, peak


def initial_state(lp: Lumped, saw: Sawtooth, atol: np.ndarray) -> State:
    """The start of every run: at mid ramp (t = 0) on the periodic motion with the feet stuck.

    Below the zero-step amplitude this is the steady state itself (no transient at all); above
    it, the feet break loose at the first flyback from a platform already following the ramp.
    """
    z, _ = stuck_orbit(lp, saw, atol)
    return State(t=0.0, x=float(z[0]), v=float(z[1]), s=0.0, w=0.0, vf=float(z[2]))


def simulate(preset: Preset | str = "nominal", axis: str | Axis = "x", frequency: float = 500.0,
             amplitude: float = 150.0, direction: int = 1, *, settle_rtol: float = SETTLE_RTOL,
             max_cycles: int = MAX_CYCLES, record_cycles: int = 0,
             samples_per_segment: int = 50) -> ReferenceResult:
    """Run the reference to its periodic steady state.

    Windows of cycles are simulated until the mean step per cycle has settled, judged on two
    error estimates relative to the last window's mean: a decaying transient leaves, with ``d1``
    and ``d0`` the last two changes of the window means and ``q = d1 / d0`` its decay per window,
    a geometric tail ``d1 * max(1, q / (1 - q))``; an oscillating one (the body mode beating
    with the drive, slowly damped when the tube's Q is high) leaves at most its amplitude, half
    the spread of the per-cycle steps in the last window. The run stops when both are within
    ``settle_rtol`` (at least three windows), or when all of them are below ``settle_rtol *
    1e-2`` of the stroke at this amplitude (a motion that does not step). A window is at least
    10 cycles and at least the decay time of the stuck body mode (``2 M_p / C``), capped at
    50 ms. The run starts on the stuck periodic orbit (:func:`initial_state`).

    Args:
        preset: a Preset or a preset name.
        axis: "x" or "y" (the same reduction, by symmetry).
        frequency: Hz (> 0).
        amplitude: V, within the rated range.
        direction: +1 (body along +axis) or -1.
        settle_rtol: settling criterion.
        max_cycles: limit of simulated cycles.
        record_cycles: after settling, record this many further cycles as a Trace.
        samples_per_segment: dense samples per integration segment in the Trace.

    Returns:
        The steady-state result.

    Raises:
        UserError: a value out of range, an unsupported axis or a preset the reduction does
            not describe.
        SimulationError: not settled within ``max_cycles``.
    """
    p, name = _resolve(preset, axis)
    validate_stepping(frequency, amplitude, rated_voltage=p.robot.tube.rated_voltage,
                      amplifier=p.amplifier)
    if frequency <= 0:
        raise UserError(f"frequency {frequency!r} Hz gives no step; give a value > 0")
    if direction not in (1, -1):
        raise UserError(f"direction {direction!r} is not accepted; give +1 or -1")
    lp = Lumped.of(p)
    saw = Sawtooth.of(frequency, amplitude, p.amplifier, direction)
    atol = _tolerances(lp, p)
    g = p.robot.tube.deflection_per_volt
    st = initial_state(lp, saw, atol)
    decay = 2 * lp.platform_mass / lp.damping if lp.damping > 0 else math.inf
    window = max(10, math.ceil(frequency * min(decay, 0.05)))
    floor = settle_rtol * 1e-2 * 2 * g * max(amplitude, 1e-6)

    offset = 0.0  # platform position is re-referenced to 0 at each cycle start
    steps, feet, backs, slips, switches = [], [], [], [], []
    means: list[float] = []
    cycle = 0
    error = math.inf
    while True:
        for _ in range(window):
            tally = Tally()
            x0, s0 = st.x, st.s
            tally.extrema.append((st.t, st.x))
            for _t0, t1, v0, slope in saw.pieces(cycle):
                advance(lp, st, t1, v0, slope, atol=atol, tally=tally)
            tally.extrema.append((st.t, st.x))
            xs = direction * np.array([e[1] for e in tally.extrema])  # along the drive
            backs.append(float(np.max(np.maximum.accumulate(xs) - xs)))
            steps.append(st.x - x0)
            feet.append(st.s - s0)
            slips.append(tally.slip_time)
            switches.append(tally.switches)
            offset += st.x
            st.s -= st.x
            st.x = 0.0
            cycle += 1
        means.append(float(np.mean(steps[-window:])))
        if len(means) >= 3:
            d1, d0 = abs(means[-1] - means[-2]), abs(means[-2] - means[-3])
            q = d1 / d0 if d0 > 0 else 0.0  # decay of the transient per window
            tail = d1 * max(1.0, q / (1.0 - q)) if q < 0.95 else math.inf
            half_spread = float(np.ptp(steps[-window:])) / 2
            error = max(tail, half_spread) / max(abs(means[-1]), 1e-300)
            if error <= settle_rtol or d1 + d0 + half_spread <= floor:
                break
        if cycle >= max_cycles:
            raise SimulationError(f"the reference did not settle in {cycle} cycles at "
                                  f"{frequency:g} Hz, {amplitude:g} V (estimated error "
                                  f"{error:.2g})")
    trace = None
    if record_cycles > 0:
        tally = Tally(samples=[])
        c0 = cycle
        for c in range(c0, c0 + record_cycles):
            for _t0, t1, v0, slope in saw.pieces(c):
                advance(lp, st, t1, v0, slope, atol=atol, tally=tally,
                        samples=samples_per_segment)
        rows = np.concatenate(tally.samples)
        trace = Trace(t=rows[:, 0] - c0 / frequency, platform=rows[:, 1] - rows[0, 1],
                      foot=rows[:, 2] - rows[0, 1], filtered_voltage=rows[:, 3],
                      voltage=rows[:, 4], mode=rows[:, 5].astype(int))
    period = 1.0 / frequency
    slip = float(np.sum(slips[-window:])) / (window * period)
    back = np.array(backs[-window:])
    return ReferenceResult(
        preset=p.name, axis=name, frequency=float(frequency), amplitude=float(amplitude),
        direction=direction, step_per_cycle=means[-1],
        foot_step_per_cycle=float(np.mean(feet[-window:])), back_slip=float(back.mean()),
        back_slip_per_cycle=back, cycles=cycle, window=window, settle_error=error,
        slip_fraction=slip, stick_fraction=1.0 - slip,
        switches_per_cycle=float(np.mean(switches[-window:])), trace=trace)


def step_per_cycle(preset: Preset | str = "nominal", axis: str | Axis = "x",
                   frequency: float = 500.0, amplitude: float = 150.0) -> float:
    """Steady-state step per cycle of the reference, m (see :func:`simulate`)."""
    return simulate(preset, axis, frequency, amplitude).step_per_cycle


def quasi_static_threshold(preset: Preset | str = "nominal") -> float:
    """Closed-form zero-step amplitude of the reference in the quasi-static limit, V peak.

    Feet stuck, slow ramp: the platform follows the tips with ``X'' = 0``, so the friction
    needed is zero. A flyback much shorter than the body mode (``2 pi sqrt(M_p / K)``, 4.5 ms
    nominal, against at most ``2 A / slew_rate`` and ``tau``, tens of us) moves ``v_f`` by 2A
    before X or X' change, so the needed friction ``F = K (s - X) - C X' - F_a`` jumps by
    ``3 gain 2A``; later it only rings down (its largest value is this first one). The foot
    holds while ``6 gain A <= mu M g``: ``A* = mu M g / (6 gain)``, the same bound as
    ``laws.flyback_threshold`` (derived there per leg).
    """
    p = get_preset(preset) if isinstance(preset, str) else preset
    lp = Lumped.of(p)
    return lp.friction_bound / (2 * lp.force_per_volt)


def peak_stuck_friction(preset: Preset | str, frequency: float, amplitude: float) -> float:
    """Largest friction the periodic motion with the feet held forever needs, N (stuck_orbit)."""
    p = get_preset(preset) if isinstance(preset, str) else preset
    lp = Lumped.of(p)
    _, peak = stuck_orbit(lp, Sawtooth.of(frequency, amplitude, p.amplifier),
                          _tolerances(lp, p))
    return peak


def zero_step_amplitude(preset: Preset | str = "nominal", frequency: float = 500.0, *,
                        xtol: float = 1e-4) -> float:
    """Largest amplitude at which the reference's feet stay stuck for good, V peak.

    Below it the periodic motion with the feet held needs less friction than ``mu M g``
    everywhere, so a robot started on it never slips: zero step. Found by root finding on
    :func:`peak_stuck_friction` (the flyback time grows with the amplitude, so the peak is not
    exactly linear in it). Returns the largest amplitude the frequency allows when the feet
    hold even there.
    """
    p = get_preset(preset) if isinstance(preset, str) else preset
    lp = Lumped.of(p)
    amp = p.amplifier
    top = p.robot.tube.rated_voltage
    if frequency > 0:
        top = min(top, amp.max_flyback_fraction * amp.slew_rate / (2 * frequency)
                  * (1 - 1e-12))
    validate_stepping(frequency, top, rated_voltage=p.robot.tube.rated_voltage, amplifier=amp)

    def excess(a):
        return peak_stuck_friction(p, frequency, a) / lp.friction_bound - 1.0

    if excess(top) <= 0:
        return top
    return float(brentq(excess, 1e-6 * top, top, xtol=xtol))

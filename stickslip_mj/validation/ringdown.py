"""Ring-down of each mode: kick the resting robot in one mode's shape, step freely, fit.

From the settled state (0 V, feet stuck) the platform gets an initial velocity in a linearised
mode's shape (``validation.modes``), small enough that no foot lifts or slips: the largest
foot's normal excursion is a tenth of its static penetration W / k_n, and the largest tube
deflection a tenth of the deflection that would load the foot to its friction limit mu W / k.
MuJoCo then steps the full nonlinear model (contacts, friction cones and all) with the tubes at
0 V for a whole number of the mode's periods. The modal velocity (the mass-weighted projection
of the velocities on the shape) is fitted with a damped sinusoid
A exp(-sigma t) cos(w_d t + phi) + c by least squares (variable projection: A, phi and c are
linear, sigma and w_d are searched from the periodogram's peak), independently of the
linearisation: f = sqrt(sigma^2 + w_d^2) / (2 pi) and zeta = sigma / (2 pi f). The
periodogram resolves frequency to 1 / T_record, the bound the fit is held to.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import mujoco
import numpy as np
import scipy.optimize
from mujoco import rollout

from stickslip_mj.core.errors import SimulationError, UserError
from stickslip_mj.physics.model import CHANNELS, FOOT_GEOMS, BuiltModel
from stickslip_mj.validation.modes import STUCK_RATIO, LinearisedModes, Mode, foot_friction_ratio

# The kick's size: the largest foot excursion is this share of the limits above.
KICK_SHARE = 0.1
# Samples per period kept for the fit (the rollout steps every dt, some 300-2300 per period).
SAMPLES_PER_PERIOD = 40
_FULL = mujoco.mjtState.mjSTATE_FULLPHYSICS


@dataclass(frozen=True)
class RingDown:
    """One mode's free ring-down and its fit.

    Attributes:
        name: the mode's name.
        t: sample times from the kick, (n,), s.
        signal: modal velocity, (n,), in the shape's units per second (m/s per unit of the
            shape's largest entry).
        frequency_hz: the fit's undamped frequency sqrt(sigma^2 + w_d^2) / (2 pi), Hz.
        damping_ratio: the fit's sigma / (2 pi f), 1.
        amplitude, phase, offset: the fit's A (signal units), phi (rad) and c.
        record_time: T_record, s.
        linearised_hz, linearised_damping: the mode's values from the linearisation.
        max_friction_ratio: the largest |F_t| / (mu F_n) of any foot at the samples, 1.
        min_normal_force: the smallest normal force of any foot at the samples, N.
    """

    name: str
    t: np.ndarray
    signal: np.ndarray
    frequency_hz: float
    damping_ratio: float
    amplitude: float
    phase: float
    offset: float
    record_time: float
    linearised_hz: float
    linearised_damping: float
    max_friction_ratio: float
    min_normal_force: float

    @property
    def resolution_hz(self) -> float:
        """The periodogram's frequency resolution 1 / T_record, Hz."""
        return 1.0 / self.record_time

    def fitted(self, t: np.ndarray | None = None) -> np.ndarray:
        """The fitted damped sinusoid at ``t`` (default: the samples), signal units."""
        t = self.t if t is None else np.asarray(t, float)
        w = 2 * math.pi * self.frequency_hz
        sigma = self.damping_ratio * w
        wd = math.sqrt(max(w**2 - sigma**2, 0.0))
        return self.amplitude * np.exp(-sigma * t) * np.cos(wd * t + self.phase) + self.offset


def fit_damped_sinusoid(t: np.ndarray, y: np.ndarray) -> tuple[float, float, float, float,
                                                                 float]:
    """Least-squares fit of y = A exp(-sigma t) cos(w_d t + phi) + c.

    The start is the periodogram's peak (zero-padded 8x), then sigma and w_d are refined with
    A, phi and c solved linearly at each trial.

    Args:
        t: sample times, evenly spaced, (n,), s.
        y: the samples, (n,).

    Returns:
        (f, zeta, A, phi, c): undamped frequency sqrt(sigma^2 + w_d^2) / (2 pi) in Hz, damping
        ratio sigma / (2 pi f), and the linear parameters.
    """
    t, y = np.asarray(t, float), np.asarray(y, float)
    dt = t[1] - t[0]
    spec = np.abs(np.fft.rfft(y - y.mean(), n=8 * len(y)))
    freqs = np.fft.rfftfreq(8 * len(y), dt)
    w0 = 2 * math.pi * freqs[1 + int(np.argmax(spec[1:]))]

    def linear(p):
        sigma, wd = p
        e = np.exp(-sigma * t)
        basis = np.stack([e * np.cos(wd * t), e * np.sin(wd * t), np.ones_like(t)], axis=1)
        coef, *_ = np.linalg.lstsq(basis, y, rcond=None)
        return basis, coef

    def residual(p):
        basis, coef = linear(p)
        return basis @ coef - y

    span = t[-1] - t[0]
    sol = scipy.optimize.least_squares(residual, [1.0 / span, w0], x_scale=[1.0 / span, w0],
                                       xtol=1e-14, ftol=1e-14, gtol=1e-14)
    sigma, wd = sol.x
    _, (a, b, c) = linear(sol.x)
    w = math.hypot(sigma, wd)
    # a cos + b sin = A cos(w_d t + phi) with A = hypot(a, b), phi = atan2(-b, a)
    return w / (2 * math.pi), sigma / w, math.hypot(a, b), math.atan2(-b, a), float(c)


def _kick(built: BuiltModel, data: mujoco.MjData, shape: np.ndarray) -> float:
    """The displacement scale of the shape that keeps every foot at KICK_SHARE of its limits."""
    m, robot = built.model, built.preset.robot
    jac = np.zeros((3, m.nv))
    normal = 0.0
    for foot in FOOT_GEOMS:
        mujoco.mj_jacBody(m, data, jac, None, m.body(foot).id)
        normal = max(normal, abs(jac[2] @ shape))
    slides = max(abs(shape[m.joint(j).dofadr[0]]) for j in CHANNELS)
    penetration = robot.foot_load / robot.normal_stiffness
    slip = robot.friction * robot.foot_load / robot.tube.stiffness
    limits = [lim / ext for lim, ext in ((penetration, normal), (slip, slides)) if ext > 0]
    return KICK_SHARE * min(limits)


def ring_down(built: BuiltModel, linearised: LinearisedModes, mode: Mode | str, *,
              periods: int = 50) -> RingDown:
    """Kick the resting robot in one mode's shape and fit its free ring-down.

    Args:
        built: the model ``linearised`` was computed on.
        linearised: :func:`validation.modes.linearised_modes` of it.
        mode: the mode or its name.
        periods: the record's length in the mode's periods; the fit resolves 1 / T_record.

    Raises:
        UserError: periods not a whole number >= 2, or an unknown mode name.
        SimulationError: a foot lifted off or slid during the ring-down (the kick left the
            linear regime), or MuJoCo's state diverged.
    """
    if isinstance(periods, bool) or not isinstance(periods, int) or periods < 2:
        raise UserError(f"periods must be a whole number >= 2, got {periods!r}")
    mode = linearised.mode(mode) if isinstance(mode, str) else mode
    m = built.model
    d = mujoco.MjData(m)
    mujoco.mj_setState(m, d, linearised.state, _FULL)
    mujoco.mj_forward(m, d)
    w = 2 * math.pi * mode.frequency_hz
    shape = mode.shape * _kick(built, d, mode.shape)
    state = linearised.state.copy()
    state[1 + m.nq:1 + m.nq + m.nv] = w * shape  # a velocity kick: the displacement peaks at shape
    dt = m.opt.timestep
    nstep = int(math.ceil(periods / mode.frequency_hz / dt))
    states, _ = rollout.rollout(m, d, state[None], np.zeros((1, nstep, m.nu)))
    states = states[0]
    if not np.all(np.isfinite(states)):
        raise SimulationError(f"the ring-down of {mode.name} diverged")
    stride = max(1, int(round(1.0 / (mode.frequency_hz * SAMPLES_PER_PERIOD * dt))))
    keep = np.arange(stride - 1, nstep, stride)
    qvel = states[keep, 1 + m.nq:1 + m.nq + m.nv]
    full = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, d, full)
    weight = full @ mode.shape / (mode.shape @ full @ mode.shape)
    signal = qvel @ weight
    ratio, normal = _contact_extremes(built, states[keep[:: max(1, len(keep) // 200)]])
    if ratio >= STUCK_RATIO or normal <= 0.0:
        raise SimulationError(f"the ring-down of {mode.name} left the stuck regime: friction "
                              f"ratio {ratio:.3g}, smallest normal force {normal:.3g} N")
    t = (keep + 1) * dt
    f, zeta, amp, phase, offset = fit_damped_sinusoid(t, signal)
    return RingDown(name=mode.name, t=t, signal=signal, frequency_hz=f, damping_ratio=zeta,
                    amplitude=amp, phase=phase, offset=offset, record_time=nstep * dt,
                    linearised_hz=mode.frequency_hz, linearised_damping=mode.damping_ratio,
                    max_friction_ratio=ratio, min_normal_force=normal)


def _contact_extremes(built: BuiltModel, states: np.ndarray) -> tuple[float, float]:
    """The largest friction ratio and smallest normal force of any foot over some states."""
    m = built.model
    d = mujoco.MjData(m)
    worst, low = 0.0, math.inf
    f6 = np.zeros(6)
    for s in states:
        mujoco.mj_setState(m, d, s, _FULL)
        mujoco.mj_forward(m, d)
        ratio = foot_friction_ratio(built, d)
        if np.isnan(ratio).any():
            return math.inf, 0.0
        worst = max(worst, float(ratio.max()))
        for c in range(d.ncon):
            mujoco.mj_contactForce(m, d, c, f6)
            low = min(low, f6[0])
    return worst, low


def ring_downs(built: BuiltModel, linearised: LinearisedModes, names: Sequence[str], *,
               periods: int = 50) -> tuple[RingDown, ...]:
    """:func:`ring_down` of each named mode."""
    return tuple(ring_down(built, linearised, n, periods=periods) for n in names)

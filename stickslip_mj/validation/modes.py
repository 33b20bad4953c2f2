"""The robot's modes at rest with its feet stuck: MuJoCo linearised against a closed form.

:func:`linearised_modes` settles the robot on the plate at 0 V (``physics.sim.settled_state``),
checks that the three feet touch the plate and hold strictly inside the friction cone, and
linearises MuJoCo's discrete transition there (``mujoco.mjd_transitionFD``, centred
differences). Each eigenvalue lambda of A is a mode of the step map; s = ln(lambda) / dt is its
continuous root, f = |s| / (2 pi) its undamped frequency and zeta = -Re(s) / |s| its damping
ratio. The soft contact constraints are linearised as they are: the normal rows are the penalty
spring-dampers (k_n, c_n) of the materials, and the friction rows, whose deadbeat damping
(``physics.model.friction_solref``) cancels a foot's tangential velocity in one step, appear
as six eigenvalues near 0 (the stuck feet) and six near 1 (where the feet stand, which nothing
restores). The oscillating modes are the platform's six rigid-body modes on its legs; the tubes'
own tip modes (4.9 kHz with the platform held) do not exist with the feet stuck, because the
tip masses are the feet. Each mode is named by the coordinate of the platform's free joint
(``root``: x, y, z, rx, ry, rz) or leg joint (by its name) that carries most of its kinetic
energy.

:func:`closed_form_modes` is the rigid platform on three legs, built from the preset's geometry
and materials without MuJoCo; :func:`compare_modes` puts the two side by side (docs/modes.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np
import scipy.linalg

from stickslip_mj.core.errors import SimulationError, UserError
from stickslip_mj.physics.model import CHANNELS, FOOT_PAIRS, BuiltModel, build_model
from stickslip_mj.physics.params import Preset, get_preset
from stickslip_mj.physics.sim import settled_state

# The platform's six modes, named by the coordinate that carries most of the kinetic energy.
MODE_NAMES = ("sway x", "sway y", "yaw", "heave", "roll", "pitch")
ROOT_COORDS = ("x", "y", "z", "rx", "ry", "rz")
_LABELS = {"x": "sway x", "y": "sway y", "z": "heave", "rx": "roll", "ry": "pitch", "rz": "yaw"}
# Degenerate pairs of the symmetric tripod: the eigensolver returns any basis of their plane,
# so the pair is named together (the mode with the larger share of the first coordinate first).
_PAIRS = (("x", "y"), ("rx", "ry"))
# Centred-difference step of mjd_transitionFD, in tangent-space units (m, rad, m/s, rad/s). It
# must stay far below the static penetration of a foot (0.116 um): at 1e-6 the feet leave the
# plate in the differences and the heave reads 1.09 kHz instead of 1.46. It must stay above the
# differences' numerical noise: at 1e-9 and below spurious modes (6-12 Hz, 556 Hz) appear at
# dt <= 1 us, with any solver tolerance (1e-10 or 0). The nearly hard friction rows (regulariser
# R_f = 0.33 1/kg against the normal rows' 3.3e7) are the likely source; not isolated.
# Between these bounds the frequencies scatter by up to 4e-4 with eps (1e-8 to 5e-8, at 0.5, 1
# and 2 us: discrete jumps, not a trend; the degenerate sway pair splits by 1.9e-4 at 1e-8),
# the linearisation's own accuracy; the ring-downs lie within that scatter (docs/modes.md).
# At 1e-7 the as-built robot's pitch moves by 1.1% (its lightest-loaded foot nearly lifts).
FD_EPS = 1e-8
# A foot is stuck when its friction force is well inside the cone (test_contact.py's criterion).
STUCK_RATIO = 0.5
_DEADBEAT = 0.1  # |lambda| below: a velocity cancelled within a step (the friction rows)
_DRIFT = 1.0 - 1e-6  # |lambda| above: a position that nothing restores (where a foot stands)


@dataclass(frozen=True)
class Mode:
    """One oscillating mode.

    Attributes:
        name: ``sway x``, ``sway y``, ``yaw``, ``heave``, ``roll``, ``pitch``, or
            ``tip <joint>`` where a leg joint carries most of the energy.
        frequency_hz: undamped natural frequency |s| / (2 pi), Hz.
        damping_ratio: -Re(s) / |s|, 1.
        share: the share of the kinetic energy on the coordinate it is named by, 1.
        shape: the displacement shape, real, largest entry 1, (ncoord,) in the coordinates of
            its result (m and rad).
    """

    name: str
    frequency_hz: float
    damping_ratio: float
    share: float
    shape: np.ndarray


class _NamedModes:
    """Look-up of a result's ``modes`` by name."""

    modes: tuple[Mode, ...]

    def mode(self, name: str) -> Mode:
        """The mode called ``name``.

        Raises:
            UserError: no mode has that name.
        """
        for m in self.modes:
            if m.name == name:
                return m
        found = ", ".join(m.name for m in self.modes)
        raise UserError(f"no mode named {name!r}; found: {found}")


@dataclass(frozen=True)
class LinearisedModes(_NamedModes):
    """MuJoCo's modes at rest, from the linearised step map.

    Attributes:
        modes: the oscillating modes, one per conjugate pair, by frequency.
        coordinates: names of the nv tangent-space coordinates (``x`` ... ``rz`` of the free
            joint, then the leg joints by name), (nv,).
        mass_diagonal: diagonal of MuJoCo's mass matrix at rest, kg and kg m^2, (nv,).
        timestep: dt of the step map, s.
        eps: the finite-difference step.
        friction_ratio: |F_t| / (mu F_n) of each foot at the settled state, (3,).
        n_deadbeat: real eigenvalues with |lambda| < 0.1 (velocities the friction rows cancel).
        n_drift: real eigenvalues with |lambda| > 1 - 1e-6 (positions nothing restores).
        n_other: the remaining real eigenvalues (the actuators' filters, exp(-dt / tau)).
        state: the settled state linearised about (MuJoCo's full physics state).
    """

    modes: tuple[Mode, ...]
    coordinates: tuple[str, ...]
    mass_diagonal: np.ndarray
    timestep: float
    eps: float
    friction_ratio: np.ndarray
    n_deadbeat: int
    n_drift: int
    n_other: int
    state: np.ndarray


@dataclass(frozen=True)
class ClosedFormModes(_NamedModes):
    """The rigid platform's modes on its three legs, K v = w^2 M v in (x, y, z, rx, ry, rz).

    Attributes:
        modes: the six modes, by frequency; each shape is (6,) in ROOT_COORDS about the
            platform's centre of mass.
        mass, stiffness, damping: M, K and C, (6, 6), SI.
    """

    modes: tuple[Mode, ...]
    mass: np.ndarray
    stiffness: np.ndarray
    damping: np.ndarray


@dataclass(frozen=True)
class ModeComparison:
    """Closed form against MuJoCo, per mode of MODE_NAMES.

    Attributes:
        names: MODE_NAMES.
        closed_form_hz, linearised_hz: the frequencies, Hz, (6,).
        relative_difference: linearised / closed form - 1, (6,).
        closed_form_damping: the closed form's modal damping ratio, (6,).
        linearised_damping: MuJoCo's, (6,).
        linearised: MuJoCo's result; closed_form: the closed form's.
    """

    names: tuple[str, ...]
    closed_form_hz: np.ndarray
    linearised_hz: np.ndarray
    relative_difference: np.ndarray
    closed_form_damping: np.ndarray
    linearised_damping: np.ndarray
    linearised: LinearisedModes
    closed_form: ClosedFormModes


def _as_preset(preset: Preset | str) -> Preset:
    return get_preset(preset) if isinstance(preset, str) else preset


def _coordinate_names(model: mujoco.MjModel) -> tuple[str, ...]:
    """The tangent-space coordinates by joint name: the free joint's six, then each slide."""
    names = [""] * model.nv
    root = model.joint("root")
    for k, c in enumerate(ROOT_COORDS):
        names[int(root.dofadr[0]) + k] = c
    for j in CHANNELS:
        names[int(model.joint(j).dofadr[0])] = j
    return tuple(names)


def _name_modes(shapes: np.ndarray, mass_diagonal: np.ndarray, coords: tuple[str, ...]
                ) -> tuple[list[str], np.ndarray]:
    """Name each shape (rows of ``shapes``) by the coordinate with most kinetic energy.

    The energy share of coordinate j is m_jj v_j^2 / sum_k m_kk v_k^2 (m the mass matrix's
    diagonal, so metres and radians compare through the inertia they move). A degenerate pair
    (sway x and y, roll and pitch) is named together: the mode with the larger share of the
    first coordinate takes the first name. Returns the names and the shares of each shape on
    each coordinate, (nmode, ncoord).
    """
    energy = mass_diagonal * shapes**2
    shares = energy / energy.sum(axis=1, keepdims=True)
    dominant = [coords[j] for j in np.argmax(shares, axis=1)]
    for a, b in _PAIRS:
        group = [i for i, c in enumerate(dominant) if c in (a, b)]
        if len(group) == 2:
            ia, ib = coords.index(a), coords.index(b)
            first = max(group, key=lambda i: shares[i, ia] - shares[i, ib])
            for i in group:
                dominant[i] = a if i == first else b
    return [_LABELS.get(c, f"tip {c}") for c in dominant], shares


def _real_shape(v: np.ndarray) -> np.ndarray:
    """A complex mode shape turned real: rotated so its largest entry is real, then scaled to 1."""
    k = int(np.argmax(np.abs(v)))
    return (v * np.conj(v[k]) / abs(v[k]) ** 2).real


def foot_friction_ratio(built: BuiltModel, data: mujoco.MjData) -> np.ndarray:
    """|F_t| / (mu F_n) of each foot's contact with the plate, (3,); NaN where it has none."""
    m = built.model
    ratio = np.full(len(FOOT_PAIRS), np.nan)
    pair_of = {int(m.pair_geom2[m.pair(p).id]): k for k, p in enumerate(FOOT_PAIRS)}
    f6 = np.zeros(6)
    for c in range(data.ncon):
        k = pair_of.get(int(data.contact.geom2[c]))
        if k is None:
            continue
        mujoco.mj_contactForce(m, data, c, f6)
        ratio[k] = math.hypot(f6[1], f6[2]) / (data.contact.friction[c][0] * f6[0])
    return ratio


def linearised_modes(preset: Preset | str | BuiltModel = "nominal", *, eps: float = FD_EPS
                     ) -> LinearisedModes:
    """MuJoCo's modes at rest on the plate at 0 V, feet stuck (see the module docstring).

    Args:
        preset: a preset, its name, or a model built from one.
        eps: the finite-difference step, tangent-space units (m, rad, m/s, rad/s).

    Returns:
        The modes and the eigenvalue census of the step map.

    Raises:
        UserError: eps not a positive finite number, or an unknown preset.
        SimulationError: a foot is off the plate or not stuck at the settled state.
    """
    if not (isinstance(eps, int | float) and math.isfinite(eps) and eps > 0):
        raise UserError(f"eps must be a positive finite number, got {eps!r}")
    built = preset if isinstance(preset, BuiltModel) else build_model(_as_preset(preset))
    m = built.model
    state = settled_state(built)
    d = mujoco.MjData(m)
    mujoco.mj_setState(m, d, state, mujoco.mjtState.mjSTATE_FULLPHYSICS)
    mujoco.mj_forward(m, d)
    ratio = foot_friction_ratio(built, d)
    if np.isnan(ratio).any() or ratio.max() >= STUCK_RATIO:
        raise SimulationError(f"the feet are not stuck at rest: |F_t| / mu F_n = {ratio}, "
                              f"expected every foot in contact and below {STUCK_RATIO}")
    nx = 2 * m.nv + m.na
    a = np.zeros((nx, nx))
    mujoco.mjd_transitionFD(m, d, eps, True, a, None, None, None)
    lam, vecs = np.linalg.eig(a)
    dt = m.opt.timestep
    scale = 1e-9  # an eigenvalue is real when its imaginary part is below this, i.e. f < 1e-4 Hz
    real = np.abs(lam.imag) <= scale
    upper = np.flatnonzero(lam.imag > scale)  # one of each conjugate pair
    s = np.log(lam[upper]) / dt
    order = np.argsort(np.abs(s))
    upper, s = upper[order], s[order]
    shapes = np.array([_real_shape(vecs[:m.nv, i]) for i in upper])
    full = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, d, full)
    coords = _coordinate_names(m)
    names, shares = _name_modes(shapes, np.diag(full), coords)
    modes = tuple(
        Mode(name=n, frequency_hz=float(abs(si)) / (2 * math.pi),
             damping_ratio=float(-si.real / abs(si)),
             share=float(shares[k, coords.index(_coord_of(n))]), shape=shapes[k])
        for k, (n, si) in enumerate(zip(names, s, strict=True)))
    if len(set(names)) != len(names):
        raise SimulationError(f"the linearisation found modes {names}, two of one name: "
                              f"a finite-difference step eps={eps:g} below the roundoff of the "
                              f"friction rows gives spurious modes; use eps={FD_EPS:g}")
    mag = np.abs(lam[real])
    n_dead, n_drift = int((mag < _DEADBEAT).sum()), int((mag > _DRIFT).sum())
    return LinearisedModes(modes=modes, coordinates=coords, mass_diagonal=np.diag(full).copy(),
                           timestep=dt, eps=float(eps), friction_ratio=ratio,
                           n_deadbeat=n_dead, n_drift=n_drift,
                           n_other=int(real.sum()) - n_dead - n_drift, state=state)


def _coord_of(name: str) -> str:
    """The coordinate a mode name stands for (inverse of the labels)."""
    for c, label in _LABELS.items():
        if label == name:
            return c
    return name.removeprefix("tip ")


def _contact_point_rows(q: np.ndarray) -> np.ndarray:
    """d(displacement of a point at q)/d(u, theta) for a rigid body, (3, 6): [I | -[q]x].

    A small rotation theta moves the point by theta x q; the rows are x, y, z.
    """
    x, y, z = q
    return np.hstack([np.eye(3), np.array([[0.0, z, -y], [-z, 0.0, x], [y, -x, 0.0]])])


def closed_form_modes(preset: Preset | str = "nominal", *, coupled: bool = True,
                      tip_masses: bool = True) -> ClosedFormModes:
    """The rigid platform on three stuck legs, from the preset's geometry and materials.

    Coordinates: the platform's displacement u = (x, y, z) and small rotation theta = (rx, ry,
    rz) about its centre of mass. Every term, with its source (models/miniman3/README.md):

    * Platform: mass m_p = ``Robot.platform_mass`` (the robot's 30 g less three tip masses) and
      the disc's principal inertia ``Robot.platform_inertia`` about its centre of mass, which
      the preset's ``com_offset`` moves (0 on the nominal robot).
    * Foot i: its contact point, the bottom of the ball, is at q_i = (x_i, y_i, -h) from the
      centre of mass, with (x_i, y_i) the leg's place on the 10 mm circle
      (``Robot.leg_positions``) and h = foot radius + tube length + half the platform's
      thickness = 15.5 mm. A rigid motion moves it by G_i (u, theta), G_i = [I | -[q_i]x].
    * Stuck: the contact point does not move tangentially, so the tube's tip, which is the
      foot, is deflected by s_i = -(G_i (u, theta))_xy relative to the platform.
    * Tube: bending spring k = 3 Y I / L^3 (``PiezoTube.stiffness``, 19 320 N/m) on s_i in
      both x and y, as MuJoCo's two slide joints are. Its rows G_i,x and G_i,y contain h:
      a sway x of the platform bends the tube and so tilts the platform about y (the foot's
      height below the centre of mass couples sway and rocking; ``coupled=False`` puts the
      feet at the height of the centre of mass to remove it).
    * Contact: the normal spring k_n = ``Robot.normal_stiffness`` (Hertz at the static load in
      series with the tube's axial Y A / L, 8.43e5 N/m) on the foot's vertical displacement
      G_i,z (u, theta) = z + rx y_i - ry x_i.
    * Tip mass m_t = ``Robot.tip_mass`` (0.2427 of the tube plus the ball): it moves with the
      foot, vertically by G_i,z and horizontally by theta x (0, 0, r_f) (the ball's centre is
      r_f above the stuck contact point): m_t (G_z^T G_z + r_f^2 (e_rx e_rx^T + e_ry e_ry^T)).
    * Damping C: the tube's c = sqrt(k m_t) / Q_m on s_i and the contact's
      c_n = 2 zeta_e sqrt(k_n m / 3) on G_i,z, as in the model; modal damping ratio
      zeta = v^T C v / (2 w v^T M v) (light damping: first-order perturbation of the modes).

    Neglected, with their size: gravity's geometric stiffness (m g h / K_rocking = 3e-5), the
    feet's rotary inertia in the model (3e-12 kg m^2, 2e-6 of the platform's), MuJoCo's soft
    contact impedance d = 1e-3 (the normal spring is k_n / (1 - d)) and the friction rows'
    creep (their regulariser is a tangential damper of about 1 / (R_f dt) = 1.5e6 N s/m in
    series with the tube: 1e-5 of the damping).

    Args:
        preset: a preset or its name.
        coupled: False drops the sway-rocking coupling (the tube rows at the centre of mass's
            height), for the experiment that shows how much it matters.
        tip_masses: False leaves the tip masses out of M.
    """
    robot = _as_preset(preset).robot
    com = np.asarray(_as_preset(preset).imperfections.com_offset, float)
    h = robot.foot_radius + robot.tube.length + robot.platform_thickness / 2
    k, kn = robot.tube.stiffness, robot.normal_stiffness
    c, cn = robot.tube_damping, robot.normal_damping
    mt, rf = robot.tip_mass, robot.foot_radius
    mass = scipy.linalg.block_diag(robot.platform_mass * np.eye(3),
                                   np.diag(robot.platform_inertia))
    stiff, damp = np.zeros((6, 6)), np.zeros((6, 6))
    for x, y in robot.leg_positions():
        q = np.array([x, y, -h]) - com
        gx, gy, gz = _contact_point_rows(q)
        if not coupled:
            gx, gy, _ = _contact_point_rows(np.array([q[0], q[1], 0.0]))
        tube = np.outer(gx, gx) + np.outer(gy, gy)
        stiff += k * tube + kn * np.outer(gz, gz)
        damp += c * tube + cn * np.outer(gz, gz)
        if tip_masses:
            mass += mt * np.outer(gz, gz)
            mass[3, 3] += mt * rf**2
            mass[4, 4] += mt * rf**2
    w2, vecs = scipy.linalg.eigh(stiff, mass)
    shapes = np.array([v / v[np.argmax(np.abs(v))] for v in vecs.T])
    names, shares = _name_modes(shapes, np.diag(mass), ROOT_COORDS)
    modes = []
    for n, wk, v, sh in zip(names, np.sqrt(w2), shapes, shares, strict=True):
        zeta = float(v @ damp @ v / (2 * wk * (v @ mass @ v)))
        modes.append(Mode(name=n, frequency_hz=float(wk / (2 * math.pi)), damping_ratio=zeta,
                          share=float(sh[ROOT_COORDS.index(_coord_of(n))]), shape=v))
    return ClosedFormModes(modes=tuple(modes), mass=mass, stiffness=stiff, damping=damp)


def compare_modes(preset: Preset | str | BuiltModel = "nominal", *, eps: float = FD_EPS
                  ) -> ModeComparison:
    """The closed form and MuJoCo's linearisation of the same preset, per mode of MODE_NAMES.

    Args:
        preset: a preset, its name, or a model built from one (the closed form takes its
            preset).
        eps: the finite-difference step of :func:`linearised_modes`.

    Raises:
        UserError: a mode of MODE_NAMES is missing from either (a preset so asymmetric that a
            mode changes its dominant coordinate).
    """
    p = preset.preset if isinstance(preset, BuiltModel) else _as_preset(preset)
    lin, cf = linearised_modes(preset, eps=eps), closed_form_modes(p)
    f_cf = np.array([cf.mode(n).frequency_hz for n in MODE_NAMES])
    f_lin = np.array([lin.mode(n).frequency_hz for n in MODE_NAMES])
    return ModeComparison(
        names=MODE_NAMES, closed_form_hz=f_cf, linearised_hz=f_lin,
        relative_difference=f_lin / f_cf - 1.0,
        closed_form_damping=np.array([cf.mode(n).damping_ratio for n in MODE_NAMES]),
        linearised_damping=np.array([lin.mode(n).damping_ratio for n in MODE_NAMES]),
        linearised=lin, closed_form=cf)

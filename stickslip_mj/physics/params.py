"""Numerical settings, named presets of the robot, and their validation and ``--set`` overrides.

A :class:`Preset` is a robot build (:mod:`stickslip_mj.physics.hardware`: tube, materials,
contact, amplifier, imperfections) with the MuJoCo settings (:class:`Numerics`) it is simulated
with. Every value is SI (m, kg, s, N, V, rad).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

from stickslip_mj.core.errors import UserError
from stickslip_mj.physics.hardware import Amplifier, Imperfections, Robot


@dataclass(frozen=True)
class Numerics:
    """MuJoCo settings; the defaults are chosen by ``benchmarks/convergence.py``.

    Attributes:
        timestep: s.
        contact_impedance: MuJoCo's constraint impedance d of the foot contacts (solimp with
            dmin = dmax = d). With the stiffness/damping form of solref, a soft constraint of
            small d is the penalty spring-damper (k_n, c_n) of ``Robot`` to a relative error of
            d; the foot's static penetration is (1 - d) W / k_n.
        impratio: frictional-to-normal impedance ratio (elliptic cones): the friction rows'
            regulariser is R_f = R_n / impratio. With the friction rows' deadbeat damping
            (model.friction_solref) a foot holding a tangential force F creeps at
            F R_f dt A_t / (A_t + R_f) (docs/contact.md): 1e8 keeps a foot at the full cone
            (mu N = 14.7 mN) to 9.6 nm/s, 0.04% of a step per second.
        noslip_iterations: post-solve no-slip iterations (0: not needed, see impratio).
        tolerance: constraint-solver tolerance.
        iterations: largest number of solver iterations.
        integrator: MuJoCo integrator name (``implicitfast``, ``Euler``, ``implicit``, ``RK4``).
        solver: MuJoCo constraint solver (``Newton``, ``CG``, ``PGS``; SOLVERS).
    """

    timestep: float = 2.0e-6
    contact_impedance: float = 1.0e-3
    impratio: float = 1.0e8
    noslip_iterations: int = 0
    # PGS at tolerance 1e-6 and 50 iterations: the cheapest row of the solver study
    # (docs/solver.md) that keeps the regular steps within its 2% rule (Newton's to 5e-10) and
    # the feet stuck at rest every step (tests/physics/test_contact.py), at 0.84 of Newton's
    # cost per step. Newton (tolerance 1e-10) stays selectable: --set numerics.solver=Newton.
    tolerance: float = 1e-6
    iterations: int = 50
    integrator: str = "implicitfast"
    solver: str = "PGS"


# Numerics fields added after the maps began to record their numerics, with the value every
# earlier map was made with (files.check_provenance fills them in where a record lacks them).
NUMERICS_BEFORE_RECORDED = {"solver": "Newton"}


@dataclass(frozen=True)
class Preset:
    """A named robot build with the numerical settings it is simulated with."""

    name: str
    robot: Robot = field(default_factory=Robot)
    amplifier: Amplifier = field(default_factory=Amplifier)
    imperfections: Imperfections = field(default_factory=Imperfections)
    numerics: Numerics = field(default_factory=Numerics)
    seed: int | None = None

    def replace(self, **changes) -> Preset:
        """A copy with fields replaced (dataclasses.replace)."""
        return dataclasses.replace(self, **changes)

    def with_numerics(self, **changes) -> Preset:
        """A copy with some numerical settings replaced."""
        return dataclasses.replace(self, numerics=dataclasses.replace(self.numerics, **changes))


AS_BUILT_SEED = 3  # the one as-built robot we ship; any seed gives a build with Imperfections.draw


def _presets() -> dict[str, Preset]:
    return {
        "nominal": Preset(name="nominal"),
        "as-built": Preset(name="as-built", imperfections=Imperfections.draw(AS_BUILT_SEED),
                           seed=AS_BUILT_SEED),
    }


PRESET_NAMES = ("nominal", "as-built")
DEFAULT_PRESET = "as-built"


def get_preset(name: str) -> Preset:
    """The preset called ``name``.

    Raises:
        UserError: for an unknown name.
    """
    presets = _presets()
    if name not in presets:
        raise UserError(f"unknown preset {name!r}; accepted: {', '.join(PRESET_NAMES)}")
    return presets[name]


def robot_preset(seed: int) -> Preset:
    """The as-built robot of build seed ``seed``: its imperfections drawn from the seed.

    Seed 3 is the shipped as-built robot (``get_preset("as-built")``).
    """
    return get_preset("as-built").replace(imperfections=Imperfections.draw(int(seed)),
                                          seed=int(seed))


INTEGRATORS = ("implicitfast", "Euler", "implicit", "RK4")
SOLVERS = ("Newton", "CG", "PGS")  # MuJoCo's mjtSolver names (mjSOL_NEWTON, ...)


def validate_preset(preset: Preset) -> None:
    """Refuse a preset whose physical or numerical values are not numbers or out of range.

    Raises:
        UserError: one line naming the first bad field, its value and what is accepted.
    """
    r, t, c, a, n = (preset.robot, preset.robot.tube, preset.robot.contact, preset.amplifier,
                     preset.numerics)
    # Physical ranges. The model (rigid platform, Euler-Bernoulli tubes, Hertz contact) is one of
    # a MINIMAN III-class robot: sizes and mass within a factor of 10 of that class (cm-sized
    # platform, mm-sized tubes and balls, tens of grams), material values within what solids
    # offer (moduli from 0.1 GPa to diamond's 1.2 TPa, densities from 100 kg/m^3 to osmium's
    # 22.6e3, |d31| up to PMN-PT single crystals' ~2e-9 m/V, Q_m up to ~1e4 for hard PZT).
    checks = [
        ("robot.tube.length", t.length, _within(1e-3, 0.1), "a length in [1 mm, 100 mm]"),
        ("robot.tube.outer_diameter", t.outer_diameter, _within(1e-4, 0.02),
         "a diameter in [0.1 mm, 20 mm]"),
        ("robot.tube.wall", t.wall, lambda v: _pos(v) and 2 * v < t.outer_diameter,
         "a finite number > 0 and below half the outer diameter"),
        ("robot.tube.youngs_modulus", t.youngs_modulus, _within(1e8, 1.2e12), _MODULI),
        ("robot.tube.density", t.density, _within(100.0, 2.3e4), _DENSITIES),
        ("robot.tube.d31", t.d31, _within(1e-13, 2e-9), "a magnitude in [1e-13, 2e-9] m/V"),
        ("robot.tube.quality_factor", t.quality_factor, _within(1.0, 1e4), "a number in [1, 1e4]"),
        ("robot.tube.rated_voltage", t.rated_voltage, _within(1.0, 1000.0),
         "a voltage in [1, 1000] V"),
        ("robot.foot_radius", r.foot_radius, lambda v: _pos(v) and v <= t.outer_diameter,
         "a finite number > 0 and at most the tube's outer diameter"),
        ("robot.foot_density", r.foot_density, _within(100.0, 2.3e4), _DENSITIES),
        ("robot.platform_radius", r.platform_radius, _within(1e-3, 0.1),
         "a radius in [1 mm, 100 mm]"),
        ("robot.platform_thickness", r.platform_thickness, _within(1e-4, 0.05),
         "a thickness in [0.1 mm, 50 mm]"),
        ("robot.leg_radius", r.leg_radius, lambda v: _pos(v) and v <= r.platform_radius,
         "a finite number > 0 and at most the platform radius"),
        ("robot.leg_angles", r.leg_angles,
         lambda v: len(v) == 3 and all(_finite(x) for x in v), "three finite angles, rad"),
        ("robot.total_mass", r.total_mass, lambda v: _pos(v) and 3 * r.tip_mass < v <= 1.0,
         "a mass above the three tip masses and at most 1 kg"),
        ("robot.friction", r.friction, lambda v: _pos(v) and v <= 2.0, "a number in (0, 2]"),
        ("robot.contact.foot.youngs_modulus", c.foot.youngs_modulus, _within(1e8, 1.2e12),
         _MODULI),
        ("robot.contact.plate.youngs_modulus", c.plate.youngs_modulus, _within(1e8, 1.2e12),
         _MODULI),
        ("robot.contact.foot.poisson", c.foot.poisson, _poisson, "a number in [0, 0.5)"),
        ("robot.contact.plate.poisson", c.plate.poisson, _poisson, "a number in [0, 0.5)"),
        ("robot.contact.restitution", c.restitution, lambda v: _finite(v) and 0 < v <= 1,
         "a number in (0, 1]"),
        ("amplifier.slew_rate", a.slew_rate, _within(1e2, 1e9), "a rate in [100, 1e9] V/s"),
        ("amplifier.bandwidth_tau", a.bandwidth_tau, _within(1e-8, 1e-2),
         "a time constant in [1e-8, 0.01] s"),
        ("amplifier.min_flyback", a.min_flyback, lambda v: _finite(v) and 0 <= v <= 1e-2,
         "a time in [0, 0.01] s"),
        # Below 1e-7 s the 20 ms settle alone is 2e5 steps; the convergence study goes to 5e-7.
        # Above 1/20 of the tip's period (10 us for the nominal tube) the stiff tubes and the
        # contact are no longer resolved and the implicit step diverges (1e-4 s did).
        ("numerics.timestep", n.timestep, lambda v: _pos(v) and 1e-7 <= v <= _max_timestep(r),
         f"a number in [1e-7, {_max_timestep_or_nan(r):.3g}] s (1/20 of the tube tip's "
         f"period)"),
        ("numerics.contact_impedance", n.contact_impedance,
         lambda v: _finite(v) and 0 < v < 1, "a number in (0, 1)"),
        ("numerics.impratio", n.impratio, _within(1e-2, 1e9), "a number in [0.01, 1e9]"),
        ("numerics.tolerance", n.tolerance, lambda v: _finite(v) and 0 <= v <= 1e-2,
         "a number in [0, 0.01]"),
        ("numerics.iterations", n.iterations,
         lambda v: isinstance(v, int) and not isinstance(v, bool) and 1 <= v <= 1000,
         "an integer in [1, 1000]"),
        ("numerics.noslip_iterations", n.noslip_iterations,
         lambda v: isinstance(v, int) and v >= 0, "an integer >= 0"),
        ("numerics.integrator", n.integrator, lambda v: v in INTEGRATORS,
         ", ".join(INTEGRATORS)),
        ("numerics.solver", n.solver, lambda v: v in SOLVERS, ", ".join(SOLVERS)),
    ]
    for name, value, ok, accepted in checks:
        try:
            good = ok(value)
        except (OverflowError, ZeroDivisionError):  # a derived quantity out of any float's range
            good = False
        if not good:
            raise UserError(f"preset {preset.name!r}: {name} = {value!r} is not accepted; "
                            f"give {accepted}")


_MODULI = "a modulus in [1e8, 1.2e12] Pa"
_DENSITIES = "a density in [100, 2.3e4] kg/m^3"


def _within(lo: float, hi: float):
    """A check that a value is a finite number in [lo, hi]."""
    return lambda v: _finite(v) and lo <= v <= hi


def _max_timestep(robot: Robot) -> float:
    """Largest accepted timestep: 1/20 of the tube tip's resonance period, s."""
    return 1.0 / (20.0 * robot.tip_resonance_hz)


def _max_timestep_or_nan(robot: Robot) -> float:
    try:
        return _max_timestep(robot)
    except (ArithmeticError, ValueError):
        return math.nan


def _finite(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def _pos(v) -> bool:
    return _finite(v) and v > 0


def _poisson(v) -> bool:
    return _finite(v) and 0 <= v < 0.5


def override(preset: Preset, assignment: str) -> Preset:
    """A copy of ``preset`` with one field set from ``"dotted.path=value"``.

    The path names dataclass fields from the preset down, e.g. ``robot.contact.restitution=0.9``
    or ``robot.tube.quality_factor=30``; the value is parsed as the field's current type. The
    result is validated (:func:`validate_preset`).

    Raises:
        UserError: a malformed assignment, an unknown field, or a value that is refused.
    """
    path, sep, text = assignment.partition("=")
    names = path.strip().split(".")
    if not sep or not path.strip() or not text.strip():
        raise UserError(f"--set {assignment!r}: give FIELD=VALUE, e.g. "
                        f"robot.contact.restitution=0.9")
    chain = [preset]
    for name in names[:-1]:
        node = chain[-1]
        if not dataclasses.is_dataclass(node) or name not in _field_names(node):
            raise UserError(f"--set {assignment!r}: no field {name!r} in "
                            f"{type(node).__name__}; accepted: {_listing(node)}")
        chain.append(getattr(node, name))
    leaf, node = names[-1], chain[-1]
    if not dataclasses.is_dataclass(node) or leaf not in _field_names(node) or \
            dataclasses.is_dataclass(getattr(node, leaf)) or leaf == "name":
        raise UserError(f"--set {assignment!r}: no settable field {leaf!r} in "
                        f"{type(node).__name__}; accepted: {_listing(node)}")
    current = getattr(node, leaf)
    value = _parse(text.strip(), current, assignment)
    new = dataclasses.replace(node, **{leaf: value})
    for parent, name in zip(reversed(chain[:-1]), reversed(names[:-1]), strict=True):
        new = dataclasses.replace(parent, **{name: new})
    validate_preset(new)
    return new


def _field_names(node) -> list[str]:
    return [f.name for f in dataclasses.fields(node)]


def _listing(node) -> str:
    if not dataclasses.is_dataclass(node):
        return "(none: not a group of fields)"
    return ", ".join(n for n in _field_names(node) if n != "name")


def _parse(text: str, current, assignment: str):
    try:
        if isinstance(current, bool):
            raise ValueError
        if isinstance(current, int):
            return int(text)
        if isinstance(current, float):
            return float(text)
        if isinstance(current, str):
            return text
    except ValueError:
        pass
    raise UserError(f"--set {assignment!r}: {text!r} is not a {type(current).__name__}")

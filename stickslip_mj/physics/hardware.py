"""The robot's physical parameters as frozen dataclasses: tube, materials, contact, amplifier.

Also the robot they make up, and the per-leg imperfections of a build and their spread. Every
value is SI (m, kg, s, N, V, rad). The derived quantities (tube stiffness, volts to deflection,
modal tip mass, first resonance) follow from geometry and material by closed forms documented in
``models/miniman3/README.md``; ``tests/physics/test_model.py`` checks that the numbers written in
``miniman3.xml`` are these. The numerical settings, the presets and their validation are in
:mod:`stickslip_mj.physics.params`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

# Effective (modal) mass of the first bending mode of a uniform cantilever, as a fraction of its
# mass, referred to the tip: 33/140 ~ 0.2357 (Rayleigh) to 0.2427 (exact first mode); we use the
# exact-mode value.
CANTILEVER_TIP_MASS_FRACTION = 0.2427
GRAVITY = 9.81  # m/s^2, as in the scene's <option gravity>


@dataclass(frozen=True)
class PiezoTube:
    """A quartered-electrode piezo tube leg, clamped at the platform, ball foot at its tip.

    Attributes:
        length: free length L, m.
        outer_diameter: D, m.
        wall: wall thickness h, m.
        youngs_modulus: Y (short-circuit, Y11^E), Pa.
        density: kg/m^3.
        d31: transverse piezoelectric coefficient (magnitude), m/V.
        quality_factor: mechanical quality factor Q_m of the ceramic, 1; it sets the viscous
            damping of the tip mode (``Robot.tube_damping``).
        rated_voltage: largest |V| on one electrode pair, V.
    """

    length: float = 12.0e-3
    outer_diameter: float = 1.5e-3
    wall: float = 0.2e-3
    youngs_modulus: float = 63.0e9
    density: float = 7750.0
    d31: float = 1.71e-10
    quality_factor: float = 75.0
    rated_voltage: float = 150.0

    @property
    def second_moment(self) -> float:
        """Area moment of inertia of the tube section, m^4."""
        di = self.outer_diameter - 2 * self.wall
        return math.pi / 64 * (self.outer_diameter**4 - di**4)

    @property
    def section_area(self) -> float:
        """Cross-section area, m^2."""
        di = self.outer_diameter - 2 * self.wall
        return math.pi / 4 * (self.outer_diameter**2 - di**2)

    @property
    def stiffness(self) -> float:
        """Tip bending stiffness of the clamped tube, 3*Y*I/L^3, N/m."""
        return 3 * self.youngs_modulus * self.second_moment / self.length**3

    @property
    def axial_stiffness(self) -> float:
        """Axial (length-wise) stiffness of the tube, Y*A/L, N/m."""
        return self.youngs_modulus * self.section_area / self.length

    @property
    def deflection_per_volt(self) -> float:
        """Free tip deflection per volt on one electrode pair, 2*sqrt(2)*d31*L^2/(pi*D*h), m/V."""
        return (2 * math.sqrt(2) * self.d31 * self.length**2
                / (math.pi * self.outer_diameter * self.wall))

    @property
    def mass(self) -> float:
        """Mass of the tube, kg."""
        return self.density * self.section_area * self.length

    @property
    def actuator_gain(self) -> float:
        """Blocked force per volt, k*g, N/V."""
        return self.stiffness * self.deflection_per_volt


@dataclass(frozen=True)
class Material:
    """An isotropic elastic solid.

    Attributes:
        youngs_modulus: E, Pa.
        poisson: Poisson's ratio nu, 1.
    """

    youngs_modulus: float
    poisson: float

    @property
    def shear_modulus(self) -> float:
        """G = E / (2 (1 + nu)), Pa."""
        return self.youngs_modulus / (2 * (1 + self.poisson))


# Reference: sapphire/ruby (single-crystal Al2O3), E 345-470 GPa by orientation, nu 0.22-0.29
# (Kyocera and Rubicon sapphire datasheets); polycrystal-averaged values.
RUBY = Material(youngs_modulus=400e9, poisson=0.23)
# Reference: soda-lime float glass, E 70-72 GPa, nu 0.22 (Pilkington / Saint-Gobain data).
FLOAT_GLASS = Material(youngs_modulus=70e9, poisson=0.22)


@dataclass(frozen=True)
class Contact:
    """Foot-on-plate contact materials and losses.

    Attributes:
        foot: material of the ball feet.
        plate: material of the plate.
        restitution: normal coefficient of restitution of a foot on the plate, 1; it sets the
            contact damping ratio of the linearised spring-damper.
    """

    foot: Material = RUBY
    plate: Material = FLOAT_GLASS
    restitution: float = 0.97

    @property
    def effective_modulus(self) -> float:
        """Hertz's E* = 1 / ((1 - nu1^2)/E1 + (1 - nu2^2)/E2), Pa."""
        a, b = self.foot, self.plate
        return 1.0 / ((1 - a.poisson**2) / a.youngs_modulus
                      + (1 - b.poisson**2) / b.youngs_modulus)

    @property
    def effective_shear_modulus(self) -> float:
        """Mindlin's G* = 1 / ((2 - nu1)/G1 + (2 - nu2)/G2), Pa."""
        a, b = self.foot, self.plate
        return 1.0 / ((2 - a.poisson) / a.shear_modulus + (2 - b.poisson) / b.shear_modulus)

    @property
    def damping_ratio(self) -> float:
        """Damping ratio of a linear spring-damper with this restitution, 1.

        e = exp(-zeta pi / sqrt(1 - zeta^2)), so zeta = -ln e / sqrt(pi^2 + ln^2 e).
        """
        le = math.log(self.restitution)
        return -le / math.sqrt(math.pi**2 + le**2)


@dataclass(frozen=True)
class Robot:
    """The platform and its three legs.

    Attributes:
        tube: the leg tube.
        total_mass: robot mass including the tubes' tips, kg.
        platform_radius: m (inertia of a disc of this radius and thickness).
        platform_thickness: m.
        leg_radius: radius of the circle of leg attachments, m.
        leg_angles: angle of each leg position about the platform centre, rad, shape (3,).
        foot_radius: ruby ball radius, m.
        foot_density: kg/m^3.
        friction: foot-on-glass sliding friction coefficient.
        contact: materials and losses of the foot-on-plate contact.
    """

    tube: PiezoTube = field(default_factory=PiezoTube)
    total_mass: float = 0.030
    platform_radius: float = 13.0e-3
    platform_thickness: float = 6.0e-3
    leg_radius: float = 10.0e-3
    leg_angles: tuple[float, float, float] = (math.pi / 2, math.pi / 2 + 2 * math.pi / 3,
                                              math.pi / 2 + 4 * math.pi / 3)
    foot_radius: float = 0.5e-3
    foot_density: float = 3980.0
    friction: float = 0.15
    contact: Contact = field(default_factory=Contact)

    @property
    def foot_load(self) -> float:
        """Static normal load of one foot on the plate, m g / 3, N."""
        return self.total_mass * GRAVITY / 3

    @property
    def contact_radius(self) -> float:
        """Hertz contact radius at the static load, a = (3 W R / 4 E*)^(1/3), m."""
        return (3 * self.foot_load * self.foot_radius
                / (4 * self.contact.effective_modulus)) ** (1 / 3)

    @property
    def hertz_stiffness(self) -> float:
        """Normal contact stiffness linearised at the static load, k = 2 E* a, N/m."""
        return 2 * self.contact.effective_modulus * self.contact_radius

    @property
    def mindlin_stiffness(self) -> float:
        """Tangential (no-slip) contact stiffness at the static load, 8 G* a, N/m."""
        return 8 * self.contact.effective_shear_modulus * self.contact_radius

    @property
    def normal_stiffness(self) -> float:
        """Vertical stiffness under one foot, N/m: Hertz in series with the tube's axial one."""
        return 1.0 / (1.0 / self.hertz_stiffness + 1.0 / self.tube.axial_stiffness)

    @property
    def normal_damping(self) -> float:
        """Viscous damping of one foot's normal spring, 2 zeta sqrt(k m/3), N*s/m.

        The mass is the robot's share per foot (the heave mode), so that a foot's impact
        rebounds with the contact's coefficient of restitution.
        """
        return (2 * self.contact.damping_ratio
                * math.sqrt(self.normal_stiffness * self.total_mass / 3))

    @property
    def tube_damping(self) -> float:
        """Viscous damping of the tip mode from the ceramic's Q_m, sqrt(k m_tip) / Q, N*s/m."""
        return math.sqrt(self.tube.stiffness * self.tip_mass) / self.tube.quality_factor

    @property
    def tip_mass(self) -> float:
        """Modal tip mass of one leg: tube share plus the ruby ball, kg."""
        ball = self.foot_density * 4 / 3 * math.pi * self.foot_radius**3
        return CANTILEVER_TIP_MASS_FRACTION * self.tube.mass + ball

    @property
    def platform_mass(self) -> float:
        """Mass carried by the free joint, kg."""
        return self.total_mass - 3 * self.tip_mass

    @property
    def platform_inertia(self) -> tuple[float, float, float]:
        """Principal inertia of the platform disc, kg*m^2."""
        m, r, t = self.platform_mass, self.platform_radius, self.platform_thickness
        ixx = m * (3 * r**2 + t**2) / 12
        return (ixx, ixx, m * r**2 / 2)

    @property
    def tip_resonance_hz(self) -> float:
        """First bending resonance of a leg with the platform held, Hz."""
        return math.sqrt(self.tube.stiffness / self.tip_mass) / (2 * math.pi)

    @property
    def body_resonance_hz(self) -> float:
        """Translation mode of the platform on its three legs with the feet stuck, Hz."""
        return math.sqrt(3 * self.tube.stiffness / self.total_mass) / (2 * math.pi)

    @property
    def stroke(self) -> float:
        """Peak-to-peak free tip deflection at the rated voltage, m."""
        return 2 * self.tube.rated_voltage * self.tube.deflection_per_volt

    def leg_positions(self) -> np.ndarray:
        """Leg attachment points in the platform frame, (3, 2), m."""
        a = np.asarray(self.leg_angles)
        return self.leg_radius * np.stack([np.cos(a), np.sin(a)], axis=1)


@dataclass(frozen=True)
class Amplifier:
    """The high-voltage amplifier driving every electrode pair.

    Attributes:
        slew_rate: largest |dV/dt|, V/s; sets the flyback duration (swing / slew_rate).
        bandwidth_tau: first-order time constant of the amplifier into the tube's capacitance, s.
        min_flyback: shortest flyback, s: the drive stretches a faster flyback to this duration.
            A ramp lasting one period of the tube's first bending mode leaves an undamped mode
            with no residual vibration (input shaping); the default is that period for the
            nominal tube (``Robot.tip_resonance_hz``). 0 leaves the flyback slew-limited.
        max_flyback_fraction: the flyback may take at most this share of a period.
        dac_bits: resolution of the converter setting each channel's voltage over the rated
            range (0: ideal, continuous); the drive's output is quantised to its step.
    """

    slew_rate: float = 3.0e6
    bandwidth_tau: float = 2.0e-5
    min_flyback: float = field(default_factory=lambda: 1.0 / Robot().tip_resonance_hz)
    max_flyback_fraction: float = 0.5
    dac_bits: int = 16


@dataclass(frozen=True)
class Imperfections:
    """Per-leg deviations of a real build from the drawing.

    Attributes:
        gain_scale: piezo gain of each leg relative to nominal, shape (3,).
        electrode_angle: rotation of each leg's electrode axes about z, rad, shape (3,).
        friction_scale: foot friction relative to nominal, shape (3,).
        com_offset: centre-of-mass offset of the platform, m, shape (3,).
    """

    gain_scale: tuple[float, float, float] = (1.0, 1.0, 1.0)
    electrode_angle: tuple[float, float, float] = (0.0, 0.0, 0.0)
    friction_scale: tuple[float, float, float] = (1.0, 1.0, 1.0)
    com_offset: tuple[float, float, float] = (0.0, 0.0, 0.0)

    @classmethod
    def draw(cls, seed: int, spread: ImperfectionSpread | None = None) -> Imperfections:
        """Draw one build from the spread with a seeded generator (same seed, same build)."""
        s = spread or ImperfectionSpread()
        rng = np.random.default_rng(seed)
        gain = 1.0 + np.clip(rng.normal(0.0, s.gain_sigma, 3), -3 * s.gain_sigma,
                             3 * s.gain_sigma)
        angle = np.clip(rng.normal(0.0, s.angle_sigma, 3), -3 * s.angle_sigma, 3 * s.angle_sigma)
        fric = 1.0 + np.clip(rng.normal(0.0, s.friction_sigma, 3), -3 * s.friction_sigma,
                             3 * s.friction_sigma)
        com = np.clip(rng.normal(0.0, s.com_sigma, 3), -3 * s.com_sigma, 3 * s.com_sigma)
        com[2] = 0.0
        return cls(tuple(gain.tolist()), tuple(angle.tolist()), tuple(fric.tolist()),
                   tuple(com.tolist()))


@dataclass(frozen=True)
class ImperfectionSpread:
    """Standard deviations of the imperfections (Estimates, see the model README).

    Attributes:
        gain_sigma: relative piezo gain spread (d31 and electrode tolerance), 1.
        angle_sigma: electrode misalignment, rad.
        friction_sigma: relative foot friction spread (ball finish, contamination), 1.
        com_sigma: platform centre-of-mass offset in x and y, m.
    """

    gain_sigma: float = 0.05
    angle_sigma: float = math.radians(1.5)
    friction_sigma: float = 0.10
    com_sigma: float = 0.5e-3

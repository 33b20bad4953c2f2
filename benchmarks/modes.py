"""The modes at rest, feet stuck: closed form, MuJoCo linearised, and ring-downs.

For the nominal robot at the default timestep (2 us) and at the convergence study's finest
(0.5 us, benchmarks/convergence.py): each mode's frequency from the closed-form rigid platform on
three legs (stickslip_mj.validation.modes.closed_form_modes), from MuJoCo's linearised step
map (mjd_transitionFD) and from a free ring-down fitted with a damped sinusoid
(stickslip_mj.validation.ringdown), with the damping ratios of each and the closed form's
expectation from Q_m and the restitution. Then: the linearisation's scatter with its
finite-difference step, the closed form with one ingredient removed (the sway-rocking coupling,
the tip masses), the eigenvalue census, the damping against impratio (the friction rows'
creep) and the as-built robot. Writes docs/modes_ringdown.png.

    python benchmarks/modes.py [--quick] [--out docs/modes_ringdown.png]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from stickslip_mj.figures.modes import ring_down_figure
from stickslip_mj.figures.plots import save_figure
from stickslip_mj.physics.model import build_model, tangential_inverse_inertia
from stickslip_mj.physics.params import get_preset
from stickslip_mj.validation.modes import (
    FD_EPS,
    MODE_NAMES,
    closed_form_modes,
    compare_modes,
    linearised_modes,
)
from stickslip_mj.validation.ringdown import ring_downs

FINEST = 0.5e-6  # benchmarks/convergence.py's finest timestep
PERIODS = 50  # ring-down length: the fit resolves 1 / T_record = 2% of f


def table(timestep: float, periods: int):
    preset = get_preset("nominal").with_numerics(timestep=timestep)
    built = build_model(preset)
    t0 = time.perf_counter()
    cmp = compare_modes(built)
    rds = ring_downs(built, cmp.linearised, MODE_NAMES, periods=periods)
    wall = time.perf_counter() - t0
    print(f"\nnominal, dt = {timestep * 1e6:g} us, eps = {FD_EPS:g}, ring-downs of {periods} "
          f"periods ({wall:.0f} s)")
    print("| mode | closed form Hz | MuJoCo linearised Hz | ring-down Hz | lin. vs closed form "
          "| ring-down - lin. (1/T) | zeta lin. | zeta ring-down | zeta expected |")
    print("|---|---|---|---|---|---|---|---|---|")
    for k, (name, rd) in enumerate(zip(MODE_NAMES, rds, strict=True)):
        print(f"| {name} | {cmp.closed_form_hz[k]:.3f} | {cmp.linearised_hz[k]:.3f} | "
              f"{rd.frequency_hz:.3f} | {cmp.relative_difference[k]:+.3%} | "
              f"{rd.frequency_hz - cmp.linearised_hz[k]:+.3f} Hz ({rd.resolution_hz:.1f}) | "
              f"{cmp.linearised_damping[k]:.4e} | {rd.damping_ratio:.4e} | "
              f"{cmp.closed_form_damping[k]:.4e} |")
    worst = max(r.max_friction_ratio for r in rds)
    low = min(r.min_normal_force for r in rds)
    print(f"during the ring-downs: largest |F_t| / mu F_n {worst:.3f}, smallest normal force "
          f"{low * 1e3:.1f} mN (static {preset.robot.foot_load * 1e3:.1f} mN)")
    lin = cmp.linearised
    print(f"eigenvalues of A ({2 * built.model.nv + built.model.na}): "
          f"{2 * len(lin.modes)} oscillating (conjugate pairs), {lin.n_deadbeat} deadbeat "
          f"(|lambda| < 0.1: the friction rows), {lin.n_drift} at 1 (where the feet stand), "
          f"{lin.n_other} others (actuator filters, exp(-dt/tau) = "
          f"{np.exp(-timestep / preset.amplifier.bandwidth_tau):.6f}); friction ratio at rest "
          f"{lin.friction_ratio.max():.1e}")
    return rds


def eps_scatter() -> None:
    print("\nlinearisation against its finite-difference step (nominal), Hz")
    print("| dt | eps | " + " | ".join(MODE_NAMES) + " |")
    print("|---" * (len(MODE_NAMES) + 2) + "|")
    for dt in (2e-6, 1e-6, FINEST):
        built = build_model(get_preset("nominal").with_numerics(timestep=dt))
        for eps in (1e-8, 2e-8, 5e-8):
            lin = linearised_modes(built, eps=eps)
            cells = " | ".join(f"{lin.mode(n).frequency_hz:.3f}" for n in MODE_NAMES)
            print(f"| {dt * 1e6:g} us | {eps:g} | {cells} |")


def ablations() -> None:
    lin = linearised_modes("nominal")
    print("\nclosed form with one ingredient removed, against MuJoCo linearised (nominal, 2 us)")
    print("| closed form | " + " | ".join(MODE_NAMES) + " |")
    print("|---" * (len(MODE_NAMES) + 1) + "|")
    for label, kw in (("full", {}), ("no sway-rocking coupling (feet at the c.o.m. height)",
                                     {"coupled": False}),
                      ("no tip masses", {"tip_masses": False})):
        cf = closed_form_modes("nominal", **kw)
        cells = " | ".join(f"{cf.mode(n).frequency_hz:.2f} Hz "
                           f"({lin.mode(n).frequency_hz / cf.mode(n).frequency_hz - 1:+.2%})"
                           for n in MODE_NAMES)
        print(f"| {label} | {cells} |")


def creep_damping() -> None:
    """The sway and yaw damping above the closed form's, against impratio (2 us)."""
    print("\nMuJoCo's damping above the closed form's, against impratio (nominal, 2 us); "
          "yaw's predicted by the friction rows' creep")
    print("| impratio | sway x | yaw | heave | pitch | yaw predicted: k^2 / (c_f w^2) / c |")
    print("|---|---|---|---|---|---|")
    for imp in (1e9, 1e8, 1e7, 1e6):
        # The finite differences need the solver converged below their step's effect: PGS at
        # the default tolerance (1e-6) gives spurious modes at impratio 1e7 and 1e6, at 1e-10
        # at 1e6; at 1e-12 none (docs/solver.md). Newton at 1e-10 gave none either.
        preset = get_preset("nominal").with_numerics(impratio=imp, tolerance=1e-12)
        built = build_model(preset)
        cmp = compare_modes(built)
        cells = " | ".join(f"{cmp.linearised_damping[k] / cmp.closed_form_damping[k] - 1:+.2%}"
                           for k in (0, 2, 3, 5))
        # A foot holding F creeps at F R_f dt A_t / (A_t + R_f) (docs/contact.md): a damper
        # c_f in series with the tube's spring k, which dissipates as a parallel damper
        # k^2 / (c_f w^2) at the mode's w; yaw's damping is the tubes' c alone.
        robot, num = preset.robot, preset.numerics
        m = built.model
        w0 = float(m.body_invweight0[m.body("foot0").id][0])
        r_f = (1 - num.contact_impedance) / num.contact_impedance * w0 / imp
        a_t = tangential_inverse_inertia(m, "foot0")
        c_f = (a_t + r_f) / (r_f * num.timestep * a_t)
        w = 2 * np.pi * cmp.closed_form_hz[2]
        pred = robot.tube.stiffness**2 / (c_f * w**2) / robot.tube_damping
        print(f"| {imp:g} | {cells} | {pred:+.2%} |")


def as_built() -> None:
    cmp = compare_modes("as-built")
    print("\nas-built robot (centre of mass offset 1.50, 0.11 mm), 2 us: closed form / MuJoCo "
          "linearised / difference")
    print("| mode | closed form Hz | MuJoCo Hz | difference | energy share, MuJoCo |")
    print("|---|---|---|---|---|")
    for k, name in enumerate(MODE_NAMES):
        print(f"| {name} | {cmp.closed_form_hz[k]:.3f} | {cmp.linearised_hz[k]:.3f} | "
              f"{cmp.relative_difference[k]:+.3%} | {cmp.linearised.mode(name).share:.2f} |")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="the default timestep only")
    ap.add_argument("--out", default="docs/modes_ringdown.png", help="the ring-down figure")
    args = ap.parse_args()
    rds = table(get_preset("nominal").numerics.timestep, PERIODS)
    save_figure(ring_down_figure(rds), args.out)
    print(f"wrote {args.out}")
    if not args.quick:
        table(FINEST, PERIODS)
        eps_scatter()
    ablations()
    creep_damping()
    as_built()


if __name__ == "__main__":
    main()

"""Which numbers to trust: the headline laws against the physical parameters they rest on.

Each row changes one parameter of the nominal robot and re-measures:
* the step per cycle along x at 1 kHz, 150 V (mean over 0.1 s);
* the top speed along x over 800-2000 Hz at 150 V;
* the zero-step amplitude at 500 Hz (largest amplitude whose step is below 2% of the full one);
* the mixed-direction error, x 1200 Hz + y 840 Hz against the sum of the two alone;
* the back-slip at 10 Hz (largest backward excursion per cycle);
* the largest platform lift over these runs.

The parameters: contact stiffness x0.3, x1, x3 (the foot's solref stiffness scaled, its damping
ratio kept), friction mu 0.10, 0.15, 0.30, and the ceramic's Q_m 30, 75, 200.

    python benchmarks/sensitivity.py [--nthread N]
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import time

import numpy as np

from stickslip_mj.maps.locomotion import (
    DriveSetting,
    amplitude_sweep,
    back_slip,
    frequency_sweep,
    superposition_error,
)
from stickslip_mj.maps.measure import Timing, measure
from stickslip_mj.physics.drive import Axis, AxisCommand
from stickslip_mj.physics.model import FOOT_PAIRS, build_model
from stickslip_mj.physics.params import get_preset
from stickslip_mj.physics.sim import run_open_loop

TOP = (800, 1000, 1200, 1400, 1600, 2000)
AMPS = (5, 10, 15, 20, 30, 50, 150)


def variant(stiffness: float = 1.0, mu: float | None = None, qm: float | None = None):
    p = get_preset("nominal")
    robot = p.robot
    if mu is not None:
        robot = dataclasses.replace(robot, friction=mu)
    if qm is not None:
        robot = dataclasses.replace(robot, tube=dataclasses.replace(robot.tube,
                                                                    quality_factor=qm))
    built = build_model(p.replace(robot=robot))
    m = built.model
    for pair in FOOT_PAIRS:  # k x s, c x sqrt(s): the same damping ratio (the friction rows'
        pid = m.pair(pair).id  # damping does not depend on k: model.friction_solref)
        m.pair_solref[pid] = [m.pair_solref[pid][0] * stiffness,
                              m.pair_solref[pid][1] * math.sqrt(stiffness)]
    return built


def laws(built, nthread: int) -> list[float]:
    step = measure(built, [DriveSetting.single(Axis.X, 1000, 150)], timing=Timing(window=0.1),
                   nthread=nthread)
    top = frequency_sweep(built, Axis.X, TOP, 150.0, nthread=nthread)
    amp = amplitude_sweep(built, Axis.X, AMPS, 500.0, nthread=nthread)
    mixed = superposition_error(built, (Axis.X, AxisCommand.stepping(1200, 150, 1)),
                                (Axis.Y, AxisCommand.stepping(840, 150, 1)), nthread=nthread)
    f = 10.0
    (tr,) = run_open_loop(built, {Axis.X: AxisCommand.stepping(f, 150.0, 1)}, 0.03 + 3.0 / f,
                          soft_start=0.03, record_every=5)
    bs = back_slip(tr, Axis.X, f, t0=0.03 + 1.0 / f)
    lift = max(float(step.max_lift[0]), float(np.max(tr.height) - tr.height[0]))
    return [float(step.step_per_cycle[0]), float(np.max(top.velocity)), amp.threshold, mixed,
            float(bs.per_cycle.mean()), lift]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--nthread", type=int, default=2)
    args = ap.parse_args()
    rows = [("contact stiffness x0.3", dict(stiffness=0.3)),
            ("contact stiffness x1 (nominal)", {}),
            ("contact stiffness x3", dict(stiffness=3.0)),
            ("mu 0.10", dict(mu=0.10)), ("mu 0.30", dict(mu=0.30)),
            ("Q_m 30", dict(qm=30.0)), ("Q_m 200", dict(qm=200.0))]
    print(f"{'variant':>32s} | {'step 1 kHz um':>13s} | {'top mm/s':>8s} | {'zero-step V':>11s}"
          f" | {'mixed err':>9s} | {'back-slip um':>12s} | {'lift um':>7s} | {'wall s':>6s}")
    for name, kw in rows:
        t = time.perf_counter()
        s, top, thr, mixed, bs, lift = laws(variant(**kw), args.nthread)
        print(f"{name:>32s} | {s * 1e6:13.3f} | {top * 1e3:8.2f} | {thr:11.1f} | "
              f"{mixed:9.1%} | {bs * 1e6:12.4f} | {lift * 1e6:7.3f} | "
              f"{time.perf_counter() - t:6.1f}", flush=True)


if __name__ == "__main__":
    main()

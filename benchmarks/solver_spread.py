"""An error map's change with the solver against its change with the last bits, at equal requests.

The as-built robot's xy error map (N x N requests over the calibrated limits plus the favoured
axis sweep, superposed drive, as `make maps`), measured through one inverse map (the shipped
one) on three numerical settings: the default (PGS, tolerance 1e-6), the default with the
timestep changed by one part in 1e12 (a last-bit change), and Newton at tolerance 1e-10 (the
former default). The requests are the same in all three, so what differs is the physics' answer:
the mean in-plane |e| per point, and how far each point's performed velocity moves from the
default's. docs/solver.md, "The maps on PGS".

    python benchmarks/solver_spread.py [--grid 9]    # about 4 min on two free cores
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from stickslip_mj.maps.calibration import InverseMap
from stickslip_mj.maps.errormap import measure_errormap
from stickslip_mj.physics.model import build_model
from stickslip_mj.physics.params import get_preset


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--grid", type=int, default=9)
    args = ap.parse_args()
    preset = get_preset("as-built")
    default = build_model(preset)
    inverse = InverseMap.for_model(default)
    n = preset.numerics
    rows = {f"{n.solver} {n.tolerance:g} (default)": default,
            "the default, timestep x (1 + 1e-12)": build_model(
                preset.with_numerics(timestep=n.timestep * (1 + 1e-12))),
            "Newton 1e-10 (former default)": build_model(
                preset.with_numerics(solver="Newton", tolerance=1e-10))}
    print(f"as-built, xy, {args.grid} x {args.grid} + axis sweep, superpose, one inverse map")
    print(f"{'setting':>36s} | {'mean |e| mm/s':>13s} | {'vs default':>10s} | "
          f"{'mean |dv| mm/s':>14s} | {'max |dv| mm/s':>13s} | {'s':>5s}")
    base = None
    for name, built in rows.items():
        t = time.perf_counter()
        r = measure_errormap(built, inverse, "xy", args.grid, nthread=2, drive="superpose")
        e = r.error_norm(plane_only=True).mean()
        base = (r, e) if base is None else base
        dv = np.linalg.norm((r.performed - base[0].performed)[..., :2], axis=-1)
        print(f"{name:>36s} | {e * 1e3:13.4f} | {e / base[1] - 1:+10.2%} | "
              f"{dv.mean() * 1e3:14.4f} | {dv.max() * 1e3:13.3f} | "
              f"{time.perf_counter() - t:5.0f}", flush=True)


if __name__ == "__main__":
    main()

"""A 7 x 7 error map through the sweep layer: local threads against a Dask LocalCluster, one run.

Every configuration measures the same map (as-built, xy plane, the shipped inverse map and its
110 ms runs, 6 speeds per favoured half-direction for (3)-(4): 49 + 36 runs, cut into tasks of
``maps.tasks.RUNS_PER_TASK``) and must give the same bits. Rows:

* ``plain``: one ``measure`` call on ``--workers`` rollout threads (the code before the sweep
  layer);
* ``threads``: the sweep layer's default, tasks on ``--workers`` local threads;
* ``local``: a ``LocalCluster`` of ``--workers`` processes (one thread each); its start is timed
  apart, and each worker builds and settles its model on its first task (inside the time).

Speed-up is against ``threads``. The overhead per task is the extra worker time a task costs,
(wall - wall_threads) * workers / tasks; the no-op row times the same number of empty tasks on
the cluster (the bare Dask round trip). Prints a table; asserts nothing but equal bits.

    python benchmarks/sweep.py [--workers 2] [--grid 7] [--repeat 1]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from stickslip_mj.core.sweep import DaskSweeper, ThreadSweeper
from stickslip_mj.maps.calibration import InverseMap
from stickslip_mj.maps.errormap import measure_errormap
from stickslip_mj.maps.tasks import RUNS_PER_TASK, swept_measure
from stickslip_mj.physics.model import build_model


def noop(spec: int, *, nthread: int, progress) -> int:
    """An empty task."""
    return spec


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--grid", type=int, default=7)
    parser.add_argument("--repeat", type=int, default=1,
                        help="rounds of the three configurations, interleaved; the table gives "
                             "each one's fastest (the machine may be shared)")
    args = parser.parse_args()
    import distributed

    built = build_model("as-built")
    inv = InverseMap.for_model(built)
    w = args.workers

    def errormap(measurer=None):
        kw = {} if measurer is None else dict(measurer=measurer)
        t = time.perf_counter()
        res = measure_errormap(built, inv, "xy", args.grid, nthread=w, **kw)
        return res, time.perf_counter() - t

    t0 = time.perf_counter()
    with distributed.LocalCluster(n_workers=w, threads_per_worker=1, processes=True,
                                  host="127.0.0.1", dashboard_address=None,
                                  silence_logs=50) as cluster, distributed.Client(cluster) as c:
        t_start = time.perf_counter() - t0
        dask = DaskSweeper(c, "local")
        walls: dict[str, list[float]] = {"plain": [], "threads": [], "local": []}
        ref = None
        same = True
        for _ in range(args.repeat):
            for name, measurer in (("plain", None), ("threads", swept_measure(ThreadSweeper(w))),
                                   ("local", swept_measure(dask))):
                res, wall = errormap(measurer)
                walls[name].append(wall)
                ref = res if ref is None else ref
                same = same and np.array_equal(res.performed, ref.performed) and \
                    np.array_equal(res.axis_performed, ref.axis_performed)
        runs = ref.requested.shape[0] * ref.requested.shape[1] + ref.axis_requested.shape[0]
        tasks = -(-runs // RUNS_PER_TASK)
        t = time.perf_counter()
        dask.run(noop, range(tasks))
        t_noop = time.perf_counter() - t
    assert same, "the configurations disagree"
    t_plain, t_threads, t_local = (min(walls[k]) for k in ("plain", "threads", "local"))

    def row(name, wall, note=""):
        over = (wall - t_threads) * w / tasks * 1e3
        print(f"| {name} | {wall:.1f} | {t_threads / wall:.2f} | {over:+.0f} | {note} |")

    print(f"{args.grid} x {args.grid} xy map, as-built: {runs} runs of "
          f"{inv.calibration.timing.duration * 1e3:.0f} ms in {tasks} tasks of "
          f"{RUNS_PER_TASK}; {w} workers; fastest of {args.repeat}; results bit-identical: "
          f"{same}")
    print("\n| scheduler | wall (s) | speed-up vs threads | overhead per task (ms) | note |")
    print("|---|---|---|---|---|")
    row("plain measure", t_plain, "measure as before the sweep layer, no tasks")
    row("threads", t_threads, "default")
    row(f"local, {w} workers", t_local, f"cluster start {t_start:.1f} s not included")
    print(f"| local, {tasks} no-op tasks | {t_noop:.2f} | - | {t_noop * w / tasks * 1e3:.1f} "
          f"| bare Dask round trip |")
    print("\nall walls (s): " + "; ".join(f"{k} " + ", ".join(f"{v:.1f}" for v in walls[k])
                                         for k in walls))


if __name__ == "__main__":
    main()

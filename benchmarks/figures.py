"""Figures from shipped data (docs/calibration.md): Fig. 2 and Fig. 4 of the as-built robot.

Reads ``stickslip_mj/data/errormap_as-built_xy.npz`` (regenerate it with ``stickslip errormap``)
and writes docs/fig2_fig4_as-built.png.

    python benchmarks/figures.py [--out docs/fig2_fig4_as-built.png]
"""

from __future__ import annotations

import argparse
import pathlib

from matplotlib.figure import Figure

from stickslip_mj.figures.errormap import plot_axis_errors, plot_error_contours, save_figure
from stickslip_mj.maps.errormap_result import ErrorMapResult

DATA = pathlib.Path(__file__).resolve().parent.parent / "stickslip_mj" / "data"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="docs/fig2_fig4_as-built.png")
    args = ap.parse_args()
    result = ErrorMapResult.load(DATA / "errormap_as-built_xy.npz")
    fig = Figure(figsize=(11.0, 4.5), layout="constrained")
    left, right = fig.subplots(1, 2)
    plot_error_contours(result, ax=left)
    plot_axis_errors(result, ax=right)
    print(f"wrote {save_figure(fig, args.out)}")


if __name__ == "__main__":
    main()

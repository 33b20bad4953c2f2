"""Progress reporting for long runs: a tqdm bar on a terminal, silence otherwise."""

from __future__ import annotations

import sys
from collections.abc import Callable, Sequence

import numpy as np


class Progress:
    """A context manager that yields a ``callback(share_done)`` updating a bar on stderr.

    The bar is shown only when stderr is a terminal (and ``enabled``), so logs and CI stay clean.
    """

    def __init__(self, desc: str, *, enabled: bool = True):
        self.desc = desc
        self.enabled = enabled and sys.stderr.isatty()
        self._bar = None

    def __enter__(self) -> Callable[[float], None]:
        if self.enabled:
            from tqdm import tqdm

            self._bar = tqdm(total=1000, desc=self.desc, unit="", leave=False,
                             bar_format="{desc}: {percentage:3.0f}%|{bar}| {elapsed}<{remaining}")
        return self.update

    def update(self, share: float) -> None:
        """Set the bar to ``share`` (0..1) done."""
        if self._bar is not None:
            n = int(round(1000 * min(max(share, 0.0), 1.0)))
            self._bar.update(n - self._bar.n)

    def __exit__(self, *exc) -> None:
        if self._bar is not None:
            self._bar.close()


def stages(progress: Callable[[float], None] | None, weights: Sequence[float]
           ) -> list[Callable[[float], None] | None]:
    """Split one progress callback into consecutive stages, each its weight's share of it.

    Stage k's callback maps its own share x in [0, 1] to the whole's
    ``(sum of the weights before k + x * weight_k) / sum of the weights``. A stage of weight 0,
    or every stage without ``progress``, gets None.
    """
    if progress is None:
        return [None] * len(weights)
    w = np.asarray(weights, float) / float(np.sum(weights))
    start = np.concatenate([[0.0], np.cumsum(w)])
    return [(lambda x, a=a, b=b: progress(float(a + x * b))) if b > 0 else None
            for a, b in zip(start[:-1], w, strict=True)]

"""Progress reporting for long runs: a tqdm bar on a terminal, silence otherwise."""

from __future__ import annotations

import sys
from collections.abc import Callable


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

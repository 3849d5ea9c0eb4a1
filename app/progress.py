"""Progress lines on stderr for anything longer than a few seconds."""

from __future__ import annotations

import sys
import time
from typing import Callable

__all__ = ["Progress", "ProgressFn", "silent"]

ProgressFn = Callable[[str], None]


def silent(message: str) -> None:
    """A progress callback that prints nothing."""


class Progress:
    """Numbered, timed progress lines: ``[ 3/12  41.2 s] flexible arm, 2 modes``.

    Parameters
    ----------
    total
        Number of steps announced (0: unknown).
    stream
        Where to write (default stderr).
    """

    def __init__(self, total: int = 0, stream=None) -> None:
        self.total = total
        self.count = 0
        self.start = time.perf_counter()
        self.stream = stream or sys.stderr

    def __call__(self, message: str) -> None:
        self.count += 1
        elapsed = time.perf_counter() - self.start
        of = f"/{self.total}" if self.total else ""
        print(f"[{self.count:>2}{of} {elapsed:6.1f} s] {message}", file=self.stream, flush=True)

"""Cheap case functions for testing and benchmarking :mod:`flexmbs.app.sweep` (no Exudyn model).

They are importable by name in worker processes (``"flexmbs.app.sweep_testing:quadratic"``).
"""

from __future__ import annotations

import math
import os
import time
from pathlib import Path
from typing import Any

__all__ = ["quadratic", "counting", "busy"]


def quadratic(x: float, y: float = 0.0, *, fail_above: float | None = None) -> dict[str, Any]:
    """``x**2 + sin(y)``, and a few derived columns; raises ``ValueError`` for ``x > fail_above``."""
    if fail_above is not None and x > fail_above:
        raise ValueError(f"x = {x:g} is above {fail_above:g} (test failure)")
    return {"f": x * x + math.sin(y), "g": [x, y], "label": f"x={x:g}"}


def counting(x: float, *, log_dir: str, die_at: float | None = None, sleep_s: float = 0.0) -> dict[str, Any]:
    """Record one evaluation in ``log_dir`` (a file per call), sleep ``sleep_s``, then return ``{"f": 2 x}``.

    With ``die_at``: the *first* evaluation of ``x == die_at`` ends its worker process at once
    (``os._exit``), as a crashed or killed worker would; later evaluations return normally.
    """
    d = Path(log_dir)
    d.mkdir(parents=True, exist_ok=True)
    (d / f"eval-{x:g}-{os.getpid()}-{time.time_ns()}").write_text("")
    if die_at is not None and x == die_at:
        flag = d / f"died-{x:g}"
        try:
            fd = os.open(flag, os.O_CREAT | os.O_EXCL | os.O_WRONLY)
        except FileExistsError:
            pass
        else:
            os.close(fd)
            time.sleep(0.2)  # let the other worker finish a case or two
            os._exit(17)
    if sleep_s:
        time.sleep(float(sleep_s))
    return {"f": 2.0 * x}


def busy(x: float, *, seconds: float = 0.05) -> dict[str, Any]:
    """Spin the CPU for ``seconds`` (executor overhead benchmarks)."""
    t_end = time.perf_counter() + seconds
    n = 0
    while time.perf_counter() < t_end:
        n += 1
    return {"f": float(x), "spins": n > 0}

"""Output directories that never look complete unless they are.

:func:`staged_output_dir` gives a temporary sibling folder; on success it is
renamed to the target, on failure it is removed. An existing target is only
replaced when it was written by flexmbs (it holds the marker file).
"""

from __future__ import annotations

import contextlib
import json
import shutil
import tempfile
import time
from pathlib import Path
from typing import Iterator

__all__ = ["staged_output_dir", "OutputError", "MARKER"]

MARKER = ".flexmbs-output"


class OutputError(ValueError):
    """The output directory cannot be used (one-line message)."""


@contextlib.contextmanager
def staged_output_dir(target: str | Path, what: str) -> Iterator[Path]:
    """Yield a staging folder that becomes ``target`` only if the block succeeds.

    Parameters
    ----------
    target
        Final output folder.
    what
        Name of the command, recorded in the marker file.
    """
    target = Path(target).resolve()
    if target.exists() and not target.is_dir():
        raise OutputError(f"--out {target}: exists and is not a directory")
    if target.is_dir() and any(target.iterdir()) and not (target / MARKER).exists():
        raise OutputError(f"--out {target}: directory is not empty and was not written by flexmbs; choose another")
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        stage = Path(tempfile.mkdtemp(prefix=f".{target.name}.partial-", dir=target.parent))
    except OSError as err:
        raise OutputError(f"--out {target}: cannot create ({err.strerror})") from None
    try:
        yield stage
        (stage / MARKER).write_text(json.dumps({"command": what, "finished_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())}))
        if target.exists():
            old = target.with_name(f".{target.name}.old-{int(time.time() * 1e6)}")
            target.rename(old)
            stage.rename(target)
            shutil.rmtree(old, ignore_errors=True)
        else:
            stage.rename(target)
    except BaseException:
        shutil.rmtree(stage, ignore_errors=True)
        raise

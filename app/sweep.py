"""Parameter sweeps over a ``concurrent.futures.Executor``: resumable, one file per case.

A sweep is a *case function* (an importable ``"module:function"`` name) plus a
table of cases (:class:`SweepDefinition`: a grid, a list, or a seeded Latin
hypercube), and constant keyword arguments shared by every case (``fixed``).
:func:`run_sweep` evaluates the cases on

* ``"process"`` (default): a local process pool (``spawn``), each worker with
  its BLAS thread pools pinned to one thread (EXUDYN_NOTES "Set-up");
* ``"serial"``: in the calling process (debugging, tiny sweeps);
* ``"dask-local"``: a ``dask.distributed`` LocalCluster bound to 127.0.0.1,
  one thread per worker process, no dashboard;
* ``"tcp://host:port"``: an existing Dask scheduler (the workers need
  flexmbs installed);
* any ``concurrent.futures.Executor`` or ``dask.distributed.Client`` you pass
  (not shut down afterwards).

Every case runs in a worker and builds its own model there. The process pool
starts its workers with ``spawn`` (no fork of a process with threads, the same on
every platform): a script that runs a sweep must guard its entry point with
``if __name__ == "__main__":``. The sweep folder::

    OUT/sweep.json            the definition and its hash (a folder of another sweep is refused)
    OUT/cases/<case_id>.json  one per finished case, written atomically when it completes:
                              {"case_id", "index", "params", "status": "ok" | "error",
                               "result": {...} | "error": "...", "provenance": {...}}
    OUT/results.csv           derived from the case files (one row per case, in case order)

Running the same definition into the same folder again skips every case that has
a file (resume after a crash, a killed worker or a lost cluster); failed cases
are retried only with ``retry_failed=True``. A case function that raises is
recorded as ``status = "error"`` and the others go on; a case whose worker
died is not recorded and the run ends in :class:`SweepInterrupted` once the
remaining cases are done, so that a re-run resumes.
"""

from __future__ import annotations

import contextlib
import csv
import difflib
import hashlib
import importlib
import inspect
import io
import itertools
import json
import math
import os
import socket
import sys
import time
import traceback
from concurrent.futures import Executor, Future, as_completed
from dataclasses import asdict, dataclass, field, is_dataclass
from pathlib import Path
from typing import Any, Callable, Iterable, Iterator, Mapping, Sequence

__all__ = [
    "SweepDefinition",
    "SweepResult",
    "SweepError",
    "SweepInterrupted",
    "run_sweep",
    "parse_grid_spec",
    "parse_range_spec",
    "resolve_function",
    "check_case_params",
    "pin_blas_threads",
    "SWEEP_STUDIES",
    "sweep_function_name",
    "sweep_executor",
    "load_sweep",
]

SWEEP_FORMAT = 1

SWEEP_STUDIES = {
    "bounce": "flexmbs.app.sweep_cases:bounce_case",
    "contact_modes": "flexmbs.app.sweep_cases:contact_modes_case",
    "arm_f1": "flexmbs.app.sweep_cases:arm_f1_case",
    "arm_rms": "flexmbs.app.sweep_cases:arm_rms_case",
}
"""Short names of the packaged case functions (``flexmbs sweep STUDY``)."""

_BLAS_VARS = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS", "NUMEXPR_NUM_THREADS",
              "VECLIB_MAXIMUM_THREADS")


class SweepError(ValueError):
    """A sweep cannot run as asked (bad definition, folder, or scheduler): one-line message."""


class SweepInterrupted(RuntimeError):
    """Some cases were not finished (a worker died or the cluster went away); re-run to resume."""


# ----------------------------------------------------------------------------------------------- definition


def _canonical(obj: Any) -> Any:
    """Plain JSON data for hashing and for the files (ParameterSet, dataclasses, numpy, Path)."""
    if obj is None or isinstance(obj, (bool, str, int)):
        return obj
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else repr(obj)
    if isinstance(obj, Mapping):
        return {str(k): _canonical(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_canonical(v) for v in obj]
    if isinstance(obj, Path):
        return str(obj)
    tname = type(obj).__name__
    if hasattr(obj, "params") and hasattr(obj, "with_values") and hasattr(obj, "name"):  # ParameterSet
        return {"__parameter_set__": obj.name, "origin": str(getattr(obj, "origin", "")),
                "values": {k: _canonical(p.value) for k, p in obj.params.items()}}
    if is_dataclass(obj) and not isinstance(obj, type):
        return {"__type__": tname, **_canonical(asdict(obj))}
    mod = type(obj).__module__
    if mod == "numpy" or mod.startswith("numpy."):
        if hasattr(obj, "tolist"):
            return _canonical(obj.tolist())
    raise SweepError(f"sweep value of type {tname} cannot be stored in a sweep definition: use numbers, strings, "
                     "lists, dicts, parameter sets or dataclasses")


def _dumps(obj: Any) -> str:
    return json.dumps(_canonical(obj), sort_keys=True, separators=(",", ":"), allow_nan=False)


def _plain_number(v: Any) -> Any:
    """numpy scalars to Python numbers (case tables are stored as JSON)."""
    if hasattr(v, "item") and type(v).__module__.startswith("numpy"):
        return v.item()
    return v


@dataclass
class SweepDefinition:
    """What a sweep computes: a case function, a table of cases and constant arguments.

    Parameters
    ----------
    function
        Importable ``"module:function"``; called as ``function(**case, **fixed)`` in a worker and
        returning a dict of JSON-serialisable results (numbers, strings, lists).
    cases
        The case table: one dict of keyword arguments per case.
    fixed
        Keyword arguments shared by every case (numbers, strings, parameter sets, dataclasses...).
    name
        A label for files and progress lines (not part of the hash).
    """

    function: str
    cases: list[dict[str, Any]]
    fixed: dict[str, Any] = field(default_factory=dict)
    name: str = ""

    def __post_init__(self) -> None:
        if ":" not in self.function:
            raise SweepError(f"case function '{self.function}': expected 'module:function'")
        self.cases = [{str(k): _plain_number(v) for k, v in dict(c).items()} for c in self.cases]
        self.fixed = dict(self.fixed or {})
        if not self.cases:
            raise SweepError(f"sweep {self.name or self.function}: the case table is empty")
        clash = sorted(set(self.fixed) & set().union(*(c.keys() for c in self.cases)))
        if clash:
            raise SweepError(f"sweep {self.name or self.function}: {', '.join(clash)} both fixed and varied")
        _canonical(self.cases)
        _canonical(self.fixed)

    # -- constructors -------------------------------------------------------------------------------------------
    @classmethod
    def grid(cls, function: str, axes: Mapping[str, Iterable[Any]], fixed: Mapping[str, Any] | None = None,
             name: str = "") -> "SweepDefinition":
        """Full factorial grid; the first axis varies slowest."""
        keys = list(axes)
        values = [list(axes[k]) for k in keys]
        for k, v in zip(keys, values):
            if not v:
                raise SweepError(f"grid axis {k}: no values")
        cases = [dict(zip(keys, combo)) for combo in itertools.product(*values)]
        return cls(function, cases, dict(fixed or {}), name)

    @classmethod
    def from_list(cls, function: str, cases: Iterable[Mapping[str, Any]], fixed: Mapping[str, Any] | None = None,
                  name: str = "") -> "SweepDefinition":
        """An explicit list of cases."""
        return cls(function, [dict(c) for c in cases], dict(fixed or {}), name)

    @classmethod
    def latin_hypercube(cls, function: str, bounds: Mapping[str, tuple[float, float]], n: int, seed: int = 0,
                        log: Sequence[str] = (), fixed: Mapping[str, Any] | None = None,
                        name: str = "") -> "SweepDefinition":
        """``n`` cases of a seeded Latin hypercube (``scipy.stats.qmc``) over ``bounds``.

        Keys in ``log`` are sampled uniformly in log space (their bounds must be > 0).
        """
        from scipy.stats import qmc

        if n < 1:
            raise SweepError(f"Latin hypercube: n = {n} must be >= 1")
        keys = list(bounds)
        if not keys:
            raise SweepError("Latin hypercube: no parameters")
        lo, hi = [], []
        for k in keys:
            a, b = (float(x) for x in bounds[k])
            if not a < b:
                raise SweepError(f"Latin hypercube {k}: need lower < upper, got {a:g}, {b:g}")
            if k in log:
                if a <= 0:
                    raise SweepError(f"Latin hypercube {k}: log spacing needs bounds > 0")
                a, b = math.log(a), math.log(b)
            lo.append(a)
            hi.append(b)
        try:
            engine = qmc.LatinHypercube(d=len(keys), rng=int(seed))
        except TypeError:  # scipy < 1.15
            engine = qmc.LatinHypercube(d=len(keys), seed=int(seed))
        pts = qmc.scale(engine.random(int(n)), lo, hi)
        cases = []
        for row in pts:
            cases.append({k: (math.exp(float(v)) if k in log else float(v)) for k, v in zip(keys, row)})
        return cls(function, cases, dict(fixed or {}), name)

    # -- identity -------------------------------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """Plain data (what ``sweep.json`` stores, plus the hash)."""
        return {"format": SWEEP_FORMAT, "function": self.function, "fixed": _canonical(self.fixed),
                "cases": _canonical(self.cases)}

    @property
    def hash(self) -> str:
        """SHA-256 of the function, the case table and the fixed arguments (not the name)."""
        return hashlib.sha256(_dumps(self.to_dict()).encode()).hexdigest()

    @property
    def param_keys(self) -> list[str]:
        """Varied keys, in first-seen order."""
        keys: dict[str, None] = {}
        for c in self.cases:
            keys.update(dict.fromkeys(c))
        return list(keys)

    def case_id(self, index: int) -> str:
        """``NNNN-hhhhhhhh``: the index and a short hash of the case's parameters."""
        digest = hashlib.sha256(_dumps(self.cases[index]).encode()).hexdigest()[:8]
        return f"{index:04d}-{digest}"

    def __len__(self) -> int:
        return len(self.cases)


def parse_range_spec(text: str) -> tuple[str, tuple[float, float], bool]:
    """``KEY=LOWER:UPPER`` or ``KEY=LOWER:UPPER:log`` (a Latin-hypercube range): ``(key, (lo, hi), log)``.

    Raises
    ------
    SweepError
        One line naming the spec.
    """
    key, sep, spec = text.partition("=")
    key, parts = key.strip(), spec.strip().split(":")
    if not sep or not key or len(parts) not in (2, 3) or (len(parts) == 3 and parts[2] not in ("lin", "log")):
        raise SweepError(f"--range '{text}': expected KEY=LOWER:UPPER or KEY=LOWER:UPPER:log")
    try:
        lo, hi = float(parts[0]), float(parts[1])
    except ValueError:
        raise SweepError(f"--range '{text}': LOWER and UPPER must be numbers") from None
    if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
        raise SweepError(f"--range '{text}': need finite LOWER < UPPER")
    log = len(parts) == 3 and parts[2] == "log"
    if log and lo <= 0:
        raise SweepError(f"--range '{text}': log spacing needs LOWER > 0")
    return key, (lo, hi), log


def parse_grid_spec(text: str) -> tuple[str, list[float]]:
    """``KEY=START:STOP:N`` (linear), ``KEY=START:STOP:N:log`` (geometric) or ``KEY=V1,V2,...``.

    Raises
    ------
    SweepError
        One line naming the spec.
    """
    if "=" not in text:
        raise SweepError(f"--grid '{text}': expected KEY=START:STOP:N or KEY=V1,V2,...")
    key, _, spec = text.partition("=")
    key, spec = key.strip(), spec.strip()
    if not key:
        raise SweepError(f"--grid '{text}': empty key")
    try:
        if ":" in spec:
            parts = spec.split(":")
            if len(parts) not in (3, 4) or (len(parts) == 4 and parts[3] not in ("lin", "log")):
                raise SweepError(f"--grid '{text}': expected START:STOP:N or START:STOP:N:log")
            try:
                a, b, n = float(parts[0]), float(parts[1]), int(parts[2])
            except ValueError:
                raise SweepError(f"--grid '{text}': START and STOP must be numbers, N an integer") from None
            if n < 1:
                raise SweepError(f"--grid '{text}': empty grid (N = {n}); N must be >= 1")
            if len(parts) == 4 and parts[3] == "log":
                if a <= 0 or b <= 0:
                    raise SweepError(f"--grid '{text}': log spacing needs START, STOP > 0")
                vals = [a] if n == 1 else [a * (b / a) ** (i / (n - 1)) for i in range(n)]
            else:
                vals = [a] if n == 1 else [a + (b - a) * i / (n - 1) for i in range(n)]
            vals[-1] = b if n > 1 else vals[-1]
            return key, vals
        vals = [float(v) for v in spec.split(",") if v.strip()]
    except SweepError:
        raise
    except ValueError:
        raise SweepError(f"--grid '{text}': values are not numbers") from None
    if not vals:
        raise SweepError(f"--grid '{text}': empty grid")
    return key, vals


def sweep_function_name(study: str) -> str:
    """A short name from :data:`SWEEP_STUDIES` or a ``module:function`` to the function name."""
    if study in SWEEP_STUDIES:
        return SWEEP_STUDIES[study]
    if ":" in study:
        return study
    close = difflib.get_close_matches(study, list(SWEEP_STUDIES), n=3, cutoff=0.3)
    raise SweepError(f"unknown sweep study '{study}'; available: {', '.join(close or SWEEP_STUDIES)} "
                     "(or a module:function)")


def resolve_function(name: str) -> Callable[..., Any]:
    """Import ``"module:function"``."""
    mod_name, _, attr = name.partition(":")
    try:
        mod = importlib.import_module(mod_name)
    except ImportError as err:
        raise SweepError(f"case function '{name}': cannot import module {mod_name} ({err})") from None
    try:
        fn = getattr(mod, attr)
    except AttributeError:
        close = difflib.get_close_matches(attr, [n for n in dir(mod) if not n.startswith("_")], n=3, cutoff=0.5)
        raise SweepError(f"case function '{name}': {mod_name} has no '{attr}'"
                         + (f"; closest: {', '.join(close)}" if close else "")) from None
    if not callable(fn):
        raise SweepError(f"case function '{name}' is not callable")
    return fn


def check_case_params(definition: SweepDefinition) -> None:
    """Fail before any work if a case's keys do not fit the case function.

    The function's signature is checked (unknown keywords when it takes no
    ``**kwargs``, missing required arguments); a function with a
    ``check_params(kwargs)`` attribute checks the rest (e.g. parameter keys).
    """
    fn = resolve_function(definition.function)
    sig = inspect.signature(fn)
    names = [p.name for p in sig.parameters.values() if p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY)]
    var_kw = any(p.kind is p.VAR_KEYWORD for p in sig.parameters.values())
    required = [p.name for p in sig.parameters.values()
                if p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY) and p.default is p.empty]
    checker = getattr(fn, "check_params", None)
    seen: set[frozenset[str]] = set()
    for case in definition.cases:  # the keys decide; values are checked when a case runs (and recorded)
        kw = {**definition.fixed, **case}
        if frozenset(kw) in seen:
            continue
        seen.add(frozenset(kw))
        if not var_kw:
            for k in kw:
                if k not in names:
                    close = difflib.get_close_matches(k, names, n=3, cutoff=0.5)
                    raise SweepError(f"{definition.function}: unknown parameter '{k}'"
                                     + (f"; closest valid names: {', '.join(close)}" if close else
                                        f"; valid: {', '.join(names)}"))
        missing = [r for r in required if r not in kw]
        if missing:
            raise SweepError(f"{definition.function}: every case needs {', '.join(missing)} (in the grid or fixed)")
        if checker is not None:
            checker(kw)


# ----------------------------------------------------------------------------------------------- workers


def pin_blas_threads(n: int = 1) -> None:
    """Limit BLAS/OpenMP thread pools of this process to ``n`` threads (pool initializer)."""
    for var in _BLAS_VARS:
        os.environ[var] = str(n)
    try:
        from threadpoolctl import threadpool_limits

        threadpool_limits(n)
    except ImportError:  # pragma: no cover - threadpoolctl is a dependency
        pass


_PINNED = False


def _execute_case(function: str, case_id: str, index: int, params: dict[str, Any], fixed: dict[str, Any],
                  definition_hash: str, pin: bool = True) -> dict[str, Any]:
    """Run one case in the worker; never raises for errors of the case function itself."""
    global _PINNED
    if pin and not _PINNED:  # Dask workers get no initializer; "serial" leaves the caller's process alone
        pin_blas_threads(1)
        _PINNED = True
    t0 = time.perf_counter()
    record: dict[str, Any] = {"case_id": case_id, "index": index, "params": _canonical(params)}
    try:
        fn = resolve_function(function)
        out = fn(**params, **fixed)
        if not isinstance(out, Mapping):
            out = {"value": out}
        record["status"] = "ok"
        record["result"] = _result_json(out)
    except Exception as err:  # noqa: BLE001 - recorded, the sweep goes on
        msg = str(err).strip().splitlines()[0] if str(err).strip() else ""
        record["status"] = "error"
        record["error"] = f"{type(err).__name__}: {msg}" if msg else type(err).__name__
        record["traceback"] = traceback.format_exc(limit=20)
    wall_s = time.perf_counter() - t0
    prov: dict[str, Any] = {}
    try:
        from flexmbs.app.simulate import provenance_base

        prov = provenance_base()
    except Exception as err:  # noqa: BLE001 - provenance must not lose a result
        prov = {"provenance_error": str(err)}
    prov.update({"function": function, "definition_hash": definition_hash, "host": socket.gethostname(),
                 "pid": os.getpid(), "wall_time_s": wall_s})
    record["provenance"] = prov
    return record


def _result_json(out: Mapping[str, Any]) -> dict[str, Any]:
    def conv(v: Any) -> Any:
        if isinstance(v, Mapping):
            return {str(k): conv(x) for k, x in v.items()}
        if isinstance(v, (list, tuple)):
            return [conv(x) for x in v]
        if hasattr(v, "tolist") and type(v).__module__.startswith("numpy"):
            return conv(v.tolist())
        if isinstance(v, float) and not math.isfinite(v):
            return None
        if v is None or isinstance(v, (bool, int, float, str)):
            return v
        return str(v)

    return {str(k): conv(v) for k, v in out.items()}


# ----------------------------------------------------------------------------------------------- executors


class _SerialExecutor(Executor):
    """Runs each submitted call at once in this process."""

    def submit(self, fn, /, *args, **kwargs):  # type: ignore[override]
        fut: Future = Future()
        try:
            fut.set_result(fn(*args, **kwargs))
        except BaseException as err:  # noqa: BLE001
            fut.set_exception(err)
        return fut


def _check_reachable(address: str, timeout_s: float) -> None:
    from urllib.parse import urlparse

    u = urlparse(address)
    if not u.hostname or not u.port:
        raise SweepError(f"Dask scheduler address '{address}': expected tcp://HOST:PORT")
    try:
        with socket.create_connection((u.hostname, u.port), timeout=timeout_s):
            pass
    except OSError as err:
        why = err.strerror or type(err).__name__
        raise SweepError(f"cannot reach Dask scheduler {address}: {why}") from None


class _Backend:
    """An executor and how to close it (``closer(cancel)``)."""

    def __init__(self, executor: Executor, kind: str, closer: Callable[[bool], None] | None = None, workers: int = 0):
        self.executor, self.kind, self.closer, self.workers = executor, kind, closer, workers

    def close(self, cancel: bool = False) -> None:
        if self.closer is not None:
            try:
                self.closer(cancel)
            except Exception:  # noqa: BLE001 - closing must not hide the result
                pass


class _SharedBackend:
    """A backend opened by :func:`sweep_executor`: used by :func:`run_sweep`, closed by its owner."""

    def __init__(self, backend: _Backend):
        self.backend = backend

    @property
    def kind(self) -> str:
        return self.backend.kind


def _backend(executor: Any, workers: int | None, connect_timeout_s: float) -> _Backend:
    if isinstance(executor, _SharedBackend):
        b = executor.backend
        return _Backend(b.executor, b.kind, None, b.workers)
    n = int(workers) if workers else (os.cpu_count() or 1)
    if n < 1:
        raise SweepError(f"workers = {workers}: must be >= 1")
    if executor is None or executor == "process":
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor

        pool = ProcessPoolExecutor(max_workers=n, mp_context=multiprocessing.get_context("spawn"),
                                   initializer=pin_blas_threads, initargs=(1,))
        return _Backend(pool, f"process pool ({n} workers)",
                        lambda cancel: pool.shutdown(wait=not cancel, cancel_futures=True), n)
    if executor == "serial":
        return _Backend(_SerialExecutor(), "serial (this process)", None, 1)
    if executor == "dask-local":
        import logging

        from dask.distributed import Client, LocalCluster

        cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, host="127.0.0.1",
                               dashboard_address=None, silence_logs=logging.ERROR)
        client = Client(cluster)
        def _close(cancel: bool) -> None:
            client.close()
            cluster.close()

        return _Backend(client.get_executor(pure=False), f"Dask LocalCluster ({n} workers, 127.0.0.1)", _close, n)
    if isinstance(executor, str) and "://" in executor:
        from dask.distributed import Client

        _check_reachable(executor, connect_timeout_s)
        try:
            client = Client(executor, timeout=connect_timeout_s)
        except (OSError, TimeoutError) as err:
            raise SweepError(f"cannot connect to Dask scheduler {executor}: {str(err).splitlines()[0] if str(err) else type(err).__name__}") from None
        nw = len(client.scheduler_info().get("workers", {}))
        return _Backend(client.get_executor(pure=False), f"Dask scheduler {executor} ({nw} workers)",
                        lambda cancel: client.close(), nw)
    if isinstance(executor, str):
        raise SweepError(f"executor '{executor}': use 'process', 'serial', 'dask-local', a tcp:// scheduler address, "
                         "an Executor or a dask Client")
    if hasattr(executor, "get_executor") and hasattr(executor, "scheduler_info"):  # dask Client
        return _Backend(executor.get_executor(pure=False), "Dask client", None,
                        len(executor.scheduler_info().get("workers", {})))
    if isinstance(executor, Executor):
        return _Backend(executor, type(executor).__name__, None, getattr(executor, "_max_workers", 0) or 0)
    raise SweepError(f"executor of type {type(executor).__name__} is not a concurrent.futures.Executor")


@contextlib.contextmanager
def sweep_executor(executor: Any = None, workers: int | None = None, connect_timeout_s: float = 10.0) -> Iterator[Any]:
    """One executor for several :func:`run_sweep` calls (a pool or cluster started once).

    ``executor`` as for :func:`run_sweep`; yields what to pass as its ``executor``.
    """
    if isinstance(executor, Executor) or (hasattr(executor, "get_executor") and hasattr(executor, "scheduler_info")):
        yield executor
        return
    backend = _backend(executor, workers, connect_timeout_s)
    try:
        yield _SharedBackend(backend)
    finally:
        backend.close()


# ----------------------------------------------------------------------------------------------- results


@dataclass
class SweepResult:
    """The case records of a sweep folder after a run.

    Attributes
    ----------
    records
        The case files' contents, in case order (cases without a file are absent).
    n_evaluated, n_skipped
        Cases computed in this run, and cases found finished from an earlier run.
    lost
        Case ids whose worker died in this run (not recorded: a re-run computes them).
    """

    out_dir: Path
    definition: SweepDefinition
    records: list[dict[str, Any]]
    n_evaluated: int = 0
    n_skipped: int = 0
    lost: list[str] = field(default_factory=list)
    backend: str = ""
    wall_time_s: float = 0.0

    @property
    def n_ok(self) -> int:
        return sum(r.get("status") == "ok" for r in self.records)

    @property
    def n_failed(self) -> int:
        return sum(r.get("status") == "error" for r in self.records)

    @property
    def complete(self) -> bool:
        return len(self.records) == len(self.definition.cases)

    @property
    def table_path(self) -> Path:
        return self.out_dir / "results.csv"

    def rows(self, provenance: bool = False) -> list[dict[str, Any]]:
        """One flat dict per case: id, parameters, results, error (and wall time with ``provenance``)."""
        return _flat_rows(self.definition, self.records, provenance)

    def value(self, key: str, default: float = math.nan) -> list[Any]:
        """Result ``key`` of every case in case order (``default`` where missing or failed)."""
        by_index = {r["index"]: r for r in self.records}
        out = []
        for i in range(len(self.definition.cases)):
            r = by_index.get(i)
            out.append(r["result"].get(key, default) if r and r.get("status") == "ok" else default)
        return out

    def errors(self) -> dict[str, str]:
        """``{case_id: error}`` of the failed cases."""
        return {r["case_id"]: r["error"] for r in self.records if r.get("status") == "error"}


def _flat_rows(definition: SweepDefinition, records: list[dict[str, Any]], provenance: bool) -> list[dict[str, Any]]:
    pkeys = definition.param_keys
    rkeys: dict[str, None] = {}
    for r in records:
        rkeys.update(dict.fromkeys((r.get("result") or {}).keys()))
    rows = []
    for r in records:
        row: dict[str, Any] = {"case_id": r["case_id"], "index": r["index"], "status": r.get("status")}
        for k in pkeys:
            row[k] = r["params"].get(k)
        res = r.get("result") or {}
        for k in rkeys:
            v = res.get(k)
            row[k] = json.dumps(v) if isinstance(v, (list, dict)) else v
        row["error"] = r.get("error", "")
        if provenance:
            row["wall_time_s"] = r.get("provenance", {}).get("wall_time_s")
        rows.append(row)
    return rows


def _write_table(out: Path, definition: SweepDefinition, records: list[dict[str, Any]]) -> None:
    from flexmbs.app.simulate import atomic_write_text

    rows = _flat_rows(definition, records, provenance=True)
    buf = io.StringIO()
    if rows:
        w = csv.DictWriter(buf, fieldnames=list(rows[0]))
        w.writeheader()
        for r in rows:
            w.writerow({k: ("" if v is None else (repr(v) if isinstance(v, float) else v)) for k, v in r.items()})
    atomic_write_text(out / "results.csv", buf.getvalue())


def _read_records(out: Path, definition: SweepDefinition) -> dict[int, dict[str, Any]]:
    recs: dict[int, dict[str, Any]] = {}
    cases_dir = out / "cases"
    for i in range(len(definition.cases)):
        path = cases_dir / f"{definition.case_id(i)}.json"
        if path.is_file():
            try:
                rec = json.loads(path.read_text(encoding="utf-8"))
            except (OSError, ValueError):
                continue  # unreadable: computed again
            if rec.get("case_id") == definition.case_id(i):
                recs[i] = rec
    return recs


def _check_dir(out: Path, definition: SweepDefinition) -> bool:
    """Refuse a folder of another sweep or a foreign folder; True when it already holds this sweep."""
    if out.exists() and not out.is_dir():
        raise SweepError(f"--out {out}: exists and is not a directory")
    meta = out / "sweep.json"
    if meta.is_file():
        try:
            old = json.loads(meta.read_text(encoding="utf-8"))
        except (OSError, ValueError):
            raise SweepError(f"--out {out}: sweep.json is unreadable; choose another folder") from None
        if old.get("hash") != definition.hash:
            raise SweepError(f"--out {out}: holds a different sweep ({old.get('function', '?')}, "
                             f"{len(old.get('cases', []))} cases, hash {str(old.get('hash'))[:12]} != "
                             f"{definition.hash[:12]}); choose another folder rather than mixing them")
        return True
    if out.is_dir() and any(out.iterdir()):
        raise SweepError(f"--out {out}: directory is not empty and is not a sweep folder; choose another")
    return False


def _write_definition(out: Path, definition: SweepDefinition) -> None:
    from flexmbs.app.simulate import atomic_write_text, provenance_base

    out.mkdir(parents=True, exist_ok=True)
    payload = {**definition.to_dict(), "name": definition.name, "hash": definition.hash,
               "case_ids": [definition.case_id(i) for i in range(len(definition.cases))],
               "provenance": provenance_base()}
    atomic_write_text(out / "sweep.json", json.dumps(payload, indent=1))


def _fmt_s(s: float) -> str:
    if not math.isfinite(s):
        return "?"
    if s < 90:
        return f"{s:.0f} s"
    if s < 5400:
        return f"{s / 60:.1f} min"
    return f"{s / 3600:.1f} h"


def _stderr(message: str) -> None:
    print(message, file=sys.stderr, flush=True)


def run_sweep(definition: SweepDefinition, out_dir: str | Path, executor: Any = None, workers: int | None = None,
              progress: Callable[[str], None] | None = None, retry_failed: bool = False,
              progress_interval_s: float = 2.0, connect_timeout_s: float = 10.0) -> SweepResult:
    """Run (or resume) a sweep into ``out_dir``.

    Parameters
    ----------
    definition
        The sweep.
    out_dir
        The sweep folder (created; an existing folder must hold the same definition).
    executor
        ``None``/``"process"`` (default), ``"serial"``, ``"dask-local"``, ``"tcp://HOST:PORT"``, a
        ``concurrent.futures.Executor`` or a ``dask.distributed.Client`` (see module docstring).
    workers
        Worker processes of a process pool or LocalCluster (default: CPU count).
    progress
        Callback for the progress lines (default: stderr).
    retry_failed
        Also run again the cases recorded as failed.
    progress_interval_s
        Minimum time between two progress lines (the first and the last are always given).
    connect_timeout_s
        Timeout to reach a scheduler address.

    Returns
    -------
    SweepResult

    Raises
    ------
    SweepError
        Bad definition, foreign folder, unreachable scheduler (before any case runs).
    SweepInterrupted
        A worker died: the finished cases are on disk, re-run to compute the rest.
    """
    from flexmbs.app.simulate import atomic_write_text

    say = progress or _stderr
    out = Path(out_dir).resolve()
    check_case_params(definition)
    existing = _check_dir(out, definition)
    recs = _read_records(out, definition) if existing else {}
    n_total = len(definition.cases)
    pending = [i for i in range(n_total) if i not in recs or (retry_failed and recs[i].get("status") == "error")]
    n_skipped = n_total - len(pending)
    label = definition.name or definition.function
    t_start = time.perf_counter()
    lost: list[str] = []
    n_eval = 0
    backend_kind = ""
    if pending:
        backend = _backend(executor, workers, connect_timeout_s)  # an unreachable scheduler fails here
        backend_kind = backend.kind
        if not existing:
            try:
                _write_definition(out, definition)
            except BaseException:
                backend.close(cancel=True)
                raise
        say(f"sweep {label}: {n_total} cases, {n_skipped} already done, {len(pending)} to run on {backend.kind}")
        cases_dir = out / "cases"
        cases_dir.mkdir(exist_ok=True)
        last = -math.inf
        futures: dict[Future, int] = {}
        interrupted = False
        try:
            h = definition.hash

            serial = isinstance(backend.executor, _SerialExecutor)

            def _submit(i: int) -> Future:
                fut = backend.executor.submit(_execute_case, definition.function, definition.case_id(i), i,
                                              definition.cases[i], definition.fixed, h, not serial)
                futures[fut] = i
                return fut

            if serial:  # one at a time: each case is on disk when done
                completed: Iterable[Future] = (_submit(i) for i in pending)
            else:
                for i in pending:
                    _submit(i)
                completed = as_completed(futures)
            for fut in completed:
                i = futures[fut]
                try:
                    rec = fut.result()
                except BaseException as err:  # noqa: BLE001 - worker lost / cluster gone: not recorded
                    if isinstance(err, KeyboardInterrupt):
                        raise
                    lost.append(definition.case_id(i))
                    if not lost[1:]:
                        say(f"sweep {label}: case {definition.case_id(i)} lost ({type(err).__name__}: "
                            f"{str(err).splitlines()[0] if str(err) else ''}); it will run on the next resume")
                    continue
                rec["definition_hash"] = h
                atomic_write_text(cases_dir / f"{rec['case_id']}.json", json.dumps(rec, indent=1))
                recs[i] = rec
                n_eval += 1
                now = time.perf_counter()
                finished = n_eval + len(lost)
                if now - last >= progress_interval_s or finished == len(pending):
                    last = now
                    n_ok = sum(r.get("status") == "ok" for r in recs.values())
                    n_err = sum(r.get("status") == "error" for r in recs.values())
                    remaining = len(pending) - finished
                    eta = (now - t_start) / n_eval * remaining if n_eval else math.inf
                    say(f"sweep {label}: {n_ok} done, {n_err} failed, {remaining} remaining"
                        + (f", {len(lost)} lost" if lost else "") + f", elapsed {_fmt_s(now - t_start)}, ETA {_fmt_s(eta)}")
        except BaseException:
            interrupted = True
            for f in futures:
                f.cancel()
            raise
        finally:
            backend.close(cancel=interrupted)
            _write_table(out, definition, [recs[i] for i in sorted(recs)])
    else:
        say(f"sweep {label}: all {n_total} cases already done in {out}")
        _write_table(out, definition, [recs[i] for i in sorted(recs)])
    result = SweepResult(out, definition, [recs[i] for i in sorted(recs)], n_eval, n_skipped, lost, backend_kind,
                         time.perf_counter() - t_start)
    if lost or (not result.complete):
        missing = n_total - len(result.records)
        hint = ""
        if n_eval == 0 and "process pool" in backend_kind:
            hint = (" (no case came back: if this runs from a script, guard its entry point with "
                    "`if __name__ == \"__main__\":`, the pool starts its workers with spawn)")
        raise SweepInterrupted(f"sweep {label}: {missing} of {n_total} cases not finished (worker lost); "
                               f"re-run the same sweep into {out} to resume{hint}")
    return result


def load_sweep(out_dir: str | Path) -> SweepResult:
    """Read a sweep folder (definition from ``sweep.json``, records from the case files)."""
    out = Path(out_dir).resolve()
    try:
        meta = json.loads((out / "sweep.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        raise SweepError(f"{out}: not a sweep folder (no readable sweep.json)") from None
    d = SweepDefinition(meta["function"], meta["cases"], meta.get("fixed", {}), meta.get("name", ""))
    recs = _read_records(out, d)
    return SweepResult(out, d, [recs[i] for i in sorted(recs)])


"""Time-domain simulation: ``simulate(model, scenario, settings) -> Result``.

A :class:`Result` holds named signals (numpy arrays, first axis = time) and
provenance. It is saved as files a user can open without flexmbs:
``NAME.npz`` (arrays), ``NAME.csv`` (one column per signal component) and
``NAME.json`` (provenance), written atomically.
"""

from __future__ import annotations

import csv
import io
import json
import os
import platform
import subprocess
import tempfile
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from flexmbs.models.base import Model
from flexmbs.models.solver import SolverSettings, SolveError, solve_dynamic, solver_settings

__all__ = ["Scenario", "Result", "simulate", "arm_scenario", "provenance_base", "atomic_write_text", "git_commit"]


@dataclass(frozen=True)
class Scenario:
    """What is simulated: a name, the end time and a free description.

    Parameters
    ----------
    name
        Short identifier, used in file names.
    end_time_s
        End time of the simulation.
    description
        One line for reports.
    """

    name: str
    end_time_s: float
    description: str = ""


def arm_scenario(params, end_time_s: float | None = None) -> Scenario:
    """The seed 001 scenario: torques until t_off, free decay until the end time."""
    t_end = float(params["end_time_s"]) if end_time_s is None else float(end_time_s)
    return Scenario(
        name="arm_torque_pulse",
        end_time_s=t_end,
        description=(
            f"tau_i = tau_i0 sin({params['torque_omega_rad_s']:g} t) for t <= {params['torque_off_time_s']:g} s, "
            f"then free decay to {t_end:g} s"
        ),
    )


_COMMIT_CACHE: dict[str, str] = {}


def git_commit() -> str:
    """The git commit of the flexmbs source tree, or ``"unknown"``."""
    here = str(Path(__file__).resolve().parent)
    if here not in _COMMIT_CACHE:
        try:
            out = subprocess.run(
                ["git", "rev-parse", "HEAD"], cwd=here, capture_output=True, text=True, timeout=5, check=False
            )
            commit = out.stdout.strip() if out.returncode == 0 else "unknown"
            dirty = subprocess.run(
                ["git", "status", "--porcelain", "--untracked-files=no"], cwd=here, capture_output=True, text=True, timeout=5
            )
            if commit != "unknown" and dirty.stdout.strip():
                commit += "+dirty"
        except (OSError, subprocess.SubprocessError):
            commit = "unknown"
        _COMMIT_CACHE[here] = commit
    return _COMMIT_CACHE[here]


def provenance_base() -> dict[str, Any]:
    """Versions and commit common to every result."""
    import exudyn

    return {
        "flexmbs_commit": git_commit(),
        "exudyn_version": exudyn.__version__,
        "numpy_version": np.__version__,
        "python_version": platform.python_version(),
        "created_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
    }


def atomic_write_text(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` via a temporary file and ``os.replace``."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def _jsonable(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, (np.floating, np.integer)):
        return obj.item()
    if isinstance(obj, float) and not np.isfinite(obj):
        return None
    return obj


@dataclass
class Result:
    """Signals and provenance of one simulation.

    Attributes
    ----------
    signals
        ``{name: array}``, every array with the time axis first; ``time_s`` is
        always present. Arm results have ``joint_angles_rad`` (n, 2),
        ``tip_position_m`` (n, 2), ``link_deflection_m`` (n, 2) and, when
        simulated against a rigid reference, ``elastic_tip_displacement_m``
        (n, 2) = x_f - x_r.
    provenance
        Parameters, scenario, solver settings, model, versions, commit, wall time.
    success, message
        Whether the run finished, and why not.
    """

    signals: dict[str, np.ndarray]
    provenance: dict[str, Any] = field(default_factory=dict)
    success: bool = True
    message: str = ""

    def __getattr__(self, name: str) -> np.ndarray:
        sig = self.__dict__.get("signals", {})
        if name in sig:
            return sig[name]
        raise AttributeError(f"Result has no signal '{name}'; has: {', '.join(sig)}")

    @property
    def kind(self) -> str:
        return str(self.provenance.get("model", {}).get("kind", "?"))

    def save(self, out_dir: str | Path, name: str) -> list[Path]:
        """Write ``name``.npz/.csv/.json into ``out_dir`` atomically; return the paths."""
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        npz_path = out / f"{name}.npz"
        fd, tmp = tempfile.mkstemp(prefix=f".{name}.", suffix=".npz", dir=out)
        os.close(fd)
        np.savez_compressed(tmp, **self.signals)
        os.replace(tmp, npz_path)
        buf = io.StringIO()
        names, cols = [], []
        for key, arr in self.signals.items():
            a = np.asarray(arr)
            if a.ndim == 1:
                names.append(key)
                cols.append(a)
            else:
                for j in range(a.shape[1]):
                    names.append(f"{key}[{j}]")
                    cols.append(a[:, j])
        writer = csv.writer(buf)
        writer.writerow(names)
        for row in np.column_stack(cols):
            writer.writerow([f"{v:.9g}" for v in row])
        atomic_write_text(out / f"{name}.csv", buf.getvalue())
        meta = {"success": self.success, "message": self.message, "provenance": self.provenance}
        atomic_write_text(out / f"{name}.json", json.dumps(_jsonable(meta), indent=2))
        return [npz_path, out / f"{name}.csv", out / f"{name}.json"]

    @classmethod
    def load(cls, out_dir: str | Path, name: str) -> "Result":
        """Read a result written by :meth:`save`."""
        out = Path(out_dir)
        with np.load(out / f"{name}.npz") as data:
            signals = {k: data[k] for k in data.files}
        meta = json.loads((out / f"{name}.json").read_text(encoding="utf-8"))
        return cls(signals, meta.get("provenance", {}), bool(meta.get("success", True)), meta.get("message", ""))


def simulate(
    model: Model,
    scenario: Scenario,
    settings: SolverSettings | None = None,
    reference: Result | None = None,
) -> Result:
    """Integrate ``model`` over ``scenario`` and collect its standard outputs.

    Parameters
    ----------
    model
        A built model (its ``read_outputs`` defines the signals).
    scenario
        End time and name.
    settings
        Solver settings (default: :func:`flexmbs.models.solver.solver_settings`).
    reference
        A rigid result on the same time grid; when given,
        ``elastic_tip_displacement_m`` = x_f - x_r is added (seed 001, eq. u = x_f - x_r).

    Returns
    -------
    Result

    Raises
    ------
    flexmbs.models.solver.SolveError
        When the integration fails (one-line message).
    """
    settings = settings or solver_settings()
    t0 = time.perf_counter()
    stats = solve_dynamic(model, settings, scenario.end_time_s)
    wall_s = time.perf_counter() - t0
    if model.read_outputs is None:
        raise SolveError(f"model '{model.kind}' defines no outputs")
    signals = {k: np.asarray(v) for k, v in model.read_outputs(model).items()}
    for key, arr in signals.items():
        if not np.all(np.isfinite(arr)):
            raise SolveError(f"{model.kind}: signal '{key}' is not finite; the integration diverged (try a smaller step)")
    if reference is not None and "tip_position_m" in signals:
        t_ref = reference.signals["time_s"]
        t = signals["time_s"]
        if len(t_ref) != len(t) or not np.allclose(t_ref, t, atol=0.25 * settings.step_s):
            x_r = np.column_stack([np.interp(t, t_ref, reference.signals["tip_position_m"][:, j]) for j in range(2)])
        else:
            x_r = reference.signals["tip_position_m"]
        signals["elastic_tip_displacement_m"] = signals["tip_position_m"] - x_r
    prov = provenance_base()
    prov.update(
        {
            "model": {"kind": model.kind, "options": model.options, "info": model.info},
            "parameters": {"name": model.params.name, "origin": model.params.origin, "values": model.params.to_dict()},
            "scenario": asdict(scenario),
            "solver": settings.to_dict(),
            "solver_stats": stats,
            "wall_time_s": wall_s,
        }
    )
    return Result(signals, prov, True, "")

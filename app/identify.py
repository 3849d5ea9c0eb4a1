"""FRF-based parameter identification (seed 000): a seeded genetic algorithm, then a local polish.

Objective (drive point, over a band)::

    r = H_model / H_measured
    J = w_mag * mean(ln|r|^2) + w_phase * mean(arg(r)^2)

i.e. the log-magnitude error (natural log: 0.01 = 1 % magnitude) and the phase
error (rad) at every measured frequency in the band; ``J = 0`` for a perfect fit.
The other measured points are for verification only (FRAC, log-magnitude error,
peak frequency error), never fitted.

Search: in the unit cube (a parameter with ``log=True`` maps to
``lower * (upper/lower)^u``). Genetic algorithm: Latin-hypercube start,
tournament selection (3), BLX-0.3 crossover, Gaussian mutation, 2 elites kept
with their fitness. Every evaluation is appended to ``RUN/evaluations.csv``;
after each generation ``RUN/checkpoint.json`` (population, fitness, random
generator state) is written atomically, so a killed run resumes after its last
finished generation and gives the same result as an uninterrupted one. Then
Nelder-Mead (scipy, bounded) from the best individual.

Steps (:data:`STEPS`, seed 000's procedure): ``free`` (free-free press roller:
chain damping beta and Young's modulus as the chain's stiffness scaling; the
inertia of the outer (journal) bodies is *not* fitted: the model takes every
body's mass and inertia exactly from the roller geometry and exposes no inertia
parameter, so the seed's ~15 % inertia correction has no counterpart here),
``installed`` / ``installed_z`` (press bearing stiffness and damping in x / in
z, each from its own drive point), ``contact`` (contact stiffness a1 and the
bearing stiffening factor; at one preload a1 is the *tangent* stiffness and
a2, a3 are not identifiable, DESIGN.md), ``contact_infeeds`` (a1, a2, a3 from
drive-point FRFs at several infeeds, one objective summed over them, the
bearing stiffening held at the ``contact`` result). :func:`identify_all` runs
them in order, each step starting from the previous step's identified set, and
tests the two coupled-mode hypotheses of the colour-unit study (A: bearings
stiffened x 1.5, B: no stiffening; a1 fitted under each) against the contact
data. Every result is a parameter set whose identified values carry the
source ``"identified: <run id>"``.

Parallel evaluations go through :func:`flexmbs.app.sweep.sweep_executor` (a
local spawn process pool by default, or any executor / Dask client): the
objective is a pure function of the trial vector and results are gathered in
order, so a parallel run gives bit-identical results to a serial one.
"""

from __future__ import annotations

import contextlib
import csv
import hashlib
import io
import json
import math
import time
from concurrent.futures import Executor
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterator, Mapping, Sequence

import numpy as np

from flexmbs.app.measurements import Layout, MeasuredFRF, MeasurementError, MeasurementSet, band, seed_layout
from flexmbs.models.colour_unit import ColourUnitParams
from flexmbs.models.parameters import ParameterError, ParameterSet

__all__ = [
    "IdentifyError",
    "FitParameter",
    "StepSpec",
    "STEPS",
    "Problem",
    "IdentificationResult",
    "with_values",
    "parse_fit",
    "make_problem",
    "identify_step",
    "write_parameter_set",
    "write_identification",
    "model_frf",
    "frf_error",
]

PENALTY = 1.0e6
"""Objective of a parameter vector whose model fails (recorded, never the optimum)."""


class IdentifyError(ValueError):
    """Bad identification input (bounds, names, run folder); one-line message."""


@dataclass(frozen=True)
class FitParameter:
    """One parameter to fit: ``press.KEY``, ``anilox.KEY`` or a colour-unit KEY, with bounds."""

    name: str
    lower: float
    upper: float
    log: bool = True

    def check(self) -> None:
        if not (math.isfinite(self.lower) and math.isfinite(self.upper)) or not self.lower < self.upper:
            raise IdentifyError(f"fit parameter {self.name}: bounds {self.lower:g} .. {self.upper:g}; need lower < upper, finite")
        if self.log and self.lower <= 0:
            raise IdentifyError(f"fit parameter {self.name}: log-scaled bounds must be > 0, got lower = {self.lower:g}")

    def to_phys(self, u: float) -> float:
        if self.log:
            return float(self.lower * (self.upper / self.lower) ** u)
        return float(self.lower + u * (self.upper - self.lower))

    def to_unit(self, v: float) -> float:
        if self.log:
            return float(math.log(v / self.lower) / math.log(self.upper / self.lower))
        return float((v - self.lower) / (self.upper - self.lower))


@dataclass(frozen=True)
class StepSpec:
    """One identification step: configuration, direction, default band and parameters."""

    configuration: str
    direction: str
    band_hz: tuple[float, float]
    parameters: tuple[FitParameter, ...]
    note: str


STEPS: dict[str, StepSpec] = {
    "free": StepSpec("free", "x", (100.0, 500.0), (
        FitParameter("press.chain_damping_beta_s", 1.0e-6, 1.0e-4),
        FitParameter("press.youngs_modulus_pa", 1.5e11, 2.7e11, log=False),
    ), "free-free press cylinder: chain damping (beta) and bending stiffness scaling (E)"),
    "installed": StepSpec("installed", "x", (40.0, 300.0), (
        FitParameter("press_bearing_stiffness_x_n_per_m", 5.0e6, 2.0e8),
        FitParameter("press_bearing_damping_x_n_s_per_m", 2.0e2, 3.0e4),
    ), "press cylinder on its bearings: radial bearing stiffness and damping in x (per end)"),
    "installed_z": StepSpec("installed", "z", (40.0, 300.0), (
        FitParameter("press_bearing_stiffness_z_n_per_m", 5.0e6, 2.0e8),
        FitParameter("press_bearing_damping_z_n_s_per_m", 2.0e2, 3.0e4),
    ), "press cylinder on its bearings: radial bearing stiffness and damping in z (per end)"),
    "contact": StepSpec("contact", "x", (60.0, 300.0), (
        FitParameter("nip_a1_n_per_m2", 1.0e6, 1.0e8),
        FitParameter("bearing_stiffening_factor", 0.8, 2.0, log=False),
    ), "both rollers in contact: contact stiffness a1 (tangent) and bearing stiffening"),
    "contact_infeeds": StepSpec("contact", "x", (60.0, 300.0), (
        FitParameter("nip_a1_n_per_m2", 1.0e6, 1.0e8),
        FitParameter("nip_a2_n_per_m3", -1.0e11, 4.0e11, log=False),
        FitParameter("nip_a3_n_per_m4", -2.0e15, 6.0e15, log=False),
    ), "in contact at several infeeds: contact law a1, a2, a3 (bearing stiffening held)"),
}
"""The identification steps. ``contact_infeeds`` takes a sequence of measurements, one per infeed."""

HYPOTHESES: dict[str, float] = {"A": 1.5, "B": 1.0}
"""Coupled-mode hypotheses of the colour-unit study: bearing stiffening factor held, a1 fitted.
A: the 138 Hz peak is the in-phase mode of a stiff contact on bearings stiffened x 1.5 (seed 000);
B: it is the anti-phase mode of a soft contact, no stiffening."""

PROCEDURE = ("free", "installed", "installed_z", "contact", "contact_infeeds")
"""Order of :func:`identify_all`; each step starts from the previous step's identified set."""


def _split(key: str) -> tuple[str, str]:
    prefix, _, rest = key.partition(".")
    if rest and prefix in ("press", "anilox"):
        return prefix, rest
    if rest:
        raise ParameterError(f"parameter '{key}': prefix '{prefix}' is not allowed; use press.KEY, anilox.KEY or a colour-unit KEY")
    return "unit", key


def with_values(params: ColourUnitParams, values: dict[str, float], source: str) -> ColourUnitParams:
    """A copy of ``params`` with ``values`` (``press.KEY``, ``anilox.KEY``, KEY) replaced, source recorded."""
    split: dict[str, dict[str, float]] = {"press": {}, "anilox": {}, "unit": {}}
    for k, v in values.items():
        which, key = _split(k)
        split[which][key] = v
    sets = {w: getattr(params, w) for w in split}
    for w, vals in split.items():
        if vals:
            sets[w] = sets[w].with_values(source=source, **vals)
    return ColourUnitParams(sets["press"], sets["anilox"], sets["unit"])


def _value(params: ColourUnitParams, key: str) -> float:
    which, k = _split(key)
    return float(getattr(params, which)[k])


def parse_fit(items: Sequence[str], params: ColourUnitParams) -> list[FitParameter]:
    """Parse ``NAME=LO:HI`` (log-scaled) or ``NAME=LO:HI:lin``; names are checked against ``params``."""
    out = []
    for item in items:
        name, sep, rng = item.partition("=")
        parts = rng.split(":")
        if not sep or len(parts) not in (2, 3):
            raise IdentifyError(f"--fit '{item}': expected NAME=LOWER:UPPER[:lin]")
        try:
            lo, hi = float(parts[0]), float(parts[1])
        except ValueError:
            raise IdentifyError(f"--fit '{item}': bounds are not numbers") from None
        if len(parts) == 3 and parts[2] not in ("lin", "log"):
            raise IdentifyError(f"--fit '{item}': scale '{parts[2]}'; allowed: lin, log")
        out.append(FitParameter(name.strip(), lo, hi, log=not (len(parts) == 3 and parts[2] == "lin")))
    _check_fit(out, params)
    return out


def _check_fit(fit: Sequence[FitParameter], params: ColourUnitParams) -> None:
    if not fit:
        raise IdentifyError("no parameters to fit")
    names = [p.name for p in fit]
    if len(set(names)) != len(names):
        raise IdentifyError(f"a fit parameter appears twice: {names}")
    for p in fit:
        which, key = _split(p.name)
        getattr(params, which).param(key)  # unknown -> ParameterError with the closest names
        p.check()


# ----------------------------------------------------------------------------
# the objective
# ----------------------------------------------------------------------------


@dataclass
class Problem:
    """Everything one objective evaluation needs (picklable, sent once to each worker)."""

    params: ColourUnitParams
    fit: tuple[FitParameter, ...]
    configuration: str
    direction: str
    drive_sensor: str
    sign: float
    freq_hz: np.ndarray
    measured: np.ndarray
    weights: tuple[float, float] = (1.0, 1.0)
    n_segments: int = 4

    def physical(self, u: np.ndarray) -> dict[str, float]:
        return {p.name: p.to_phys(float(np.clip(ui, 0.0, 1.0))) for p, ui in zip(self.fit, u)}

    def simulate(self, values: dict[str, float], outputs: str | Sequence[str] | None = None) -> tuple[np.ndarray, list[str]]:
        """Model FRFs (accelerance, input at the press centre) at the measured frequencies."""
        return model_frf(with_values(self.params, values, "identification trial"), self.configuration,
                         self.n_segments, self.freq_hz, self.direction)

    def objective(self, u: np.ndarray) -> float:
        from flexmbs.app.linear import LinearError
        from flexmbs.models.base import ModelError

        try:
            vals, names = self.simulate(self.physical(u))
        except (ModelError, LinearError, ParameterError, np.linalg.LinAlgError):
            return PENALTY
        h = self.sign * vals[names.index(self.drive_sensor)]
        return frf_error(h, self.measured, self.weights)


@dataclass
class MultiProblem:
    """The sum of several drive-point objectives with shared fit parameters (one per infeed).

    ``J = mean_k J_k``; the attributes of a single :class:`Problem` (sensor, band,
    measured FRF) are those of the first part, for files and plots.
    """

    parts: tuple[Problem, ...]
    labels: tuple[str, ...]

    def __getattr__(self, name: str) -> Any:
        if name in ("parts", "labels") or name.startswith("__"):
            raise AttributeError(name)
        return getattr(self.parts[0], name)

    def physical(self, u: np.ndarray) -> dict[str, float]:
        return self.parts[0].physical(u)

    def objective(self, u: np.ndarray) -> float:
        return float(np.mean([p.objective(u) for p in self.parts]))


def model_frf(params: ColourUnitParams, configuration: str, n_segments: int, freq_hz: np.ndarray,
              direction: str = "x") -> tuple[np.ndarray, list[str]]:
    """Accelerance from a unit force at the press centre to every sensor point (outputs ``{roller}_{i}_{dir}``).

    As :func:`flexmbs.app.colour_unit.unit_frf`, but falls back to the direct solve when the modal
    one refuses (free-free with stiffness-proportional damping: the rigid-body modes make the
    state-space eigenvectors near-defective).
    """
    from flexmbs.app import linear as lin_
    from flexmbs.app.colour_unit import unit_linear, unit_model

    model = unit_model(params, configuration, "press", n_segments)
    lin = unit_linear(model)
    chains = model.handles["rollers"]
    b = chains["press"].point_vector(model.mbs, 0.0, direction)
    outs, names = [], []
    for r, ch in chains.items():
        for i, y in enumerate(model.handles["sensor_y_m"]):
            outs.append(ch.point_vector(model.mbs, y, direction))
            names.append(f"{r}_{i}_{direction}")
    c = np.array(outs)
    try:
        res = lin_.frf(lin, b, c, freq_hz, kind="accelerance")
    except lin_.LinearError as err:
        if "defective" not in str(err):
            raise
        res = lin_.frf(lin, b, c, freq_hz, kind="accelerance", method="direct")
    return res.values, names


def frf_error(model: np.ndarray, measured: np.ndarray, weights: tuple[float, float] = (1.0, 1.0)) -> float:
    """``w_mag * mean(ln|r|^2) + w_phase * mean(arg(r)^2)`` with ``r = model / measured``."""
    with np.errstate(divide="ignore", invalid="ignore"):
        r = np.asarray(model) / np.asarray(measured)
    if not np.all(np.isfinite(r)) or np.any(r == 0):
        return PENALTY
    lr = np.log(r)
    return float(weights[0] * np.mean(lr.real ** 2) + weights[1] * np.mean(lr.imag ** 2))


def _eval_chunk(problem: Problem | MultiProblem, units: list[np.ndarray]) -> list[float]:
    """Objective of each trial vector (runs in a worker of the sweep executor)."""
    return [problem.objective(u) for u in units]


@contextlib.contextmanager
def evaluation_executor(workers: int = 1, executor: Any = None) -> Iterator[Executor | None]:
    """Where the GA evaluations run: None (this process) or a ``concurrent.futures.Executor``.

    ``executor`` as for :func:`flexmbs.app.sweep.run_sweep` (``"process"``, ``"dask-local"``,
    ``tcp://...``, an Executor, a Dask client, or what :func:`~flexmbs.app.sweep.sweep_executor`
    yields); None with ``workers > 1``: a local spawn process pool of ``workers`` processes,
    BLAS pinned to one thread (:func:`~flexmbs.app.sweep.sweep_executor`). Started once and
    reused by every step of :func:`identify_all`.
    """
    if executor is None and int(workers) <= 1:
        yield None
        return
    if isinstance(executor, Executor):
        yield executor
        return
    from flexmbs.app.sweep import sweep_executor

    with sweep_executor(executor if executor is not None else "process", workers=int(workers) if workers else None) as shared:
        backend = getattr(shared, "backend", None)
        yield backend.executor if backend is not None else shared


def _evaluate(problem: Problem | MultiProblem, units: np.ndarray, executor: Executor | None) -> np.ndarray:
    """Objectives of ``units`` in order (identical serial or parallel: each is a pure function of u)."""
    if len(units) == 0:
        return np.zeros(0)
    if executor is None:
        return np.array([problem.objective(u) for u in units])
    n_chunks = max(1, min(len(units), 2 * max(int(getattr(executor, "_max_workers", 2) or 2), 1)))
    chunks = [list(c) for c in np.array_split(np.asarray(units), n_chunks) if len(c)]
    futures = [executor.submit(_eval_chunk, problem, c) for c in chunks]
    return np.array([v for f in futures for v in f.result()], dtype=float)


def measurement_infeed_m(measured: MeasurementSet) -> float:
    """The infeed of a contact measurement: ``metadata["infeed_m"]`` (sidecar) or ``..._infeed_<X>um...`` in its name."""
    import re

    v = measured.metadata.get("infeed_m")
    if v is not None:
        return float(v)
    m = re.search(r"infeed[_-]?([0-9]+(?:\.[0-9]*)?)\s*um", str(measured.source))
    if m:
        return float(m.group(1)) * 1e-6
    raise IdentifyError(f"{measured.source}: infeed unknown; name the file ..._infeed_<X>um.uff or give infeed_m in its sidecar")


def make_multi_problem(measured: Sequence[MeasurementSet], step: str, params: ColourUnitParams, **kw: Any
                       ) -> tuple[MultiProblem, MeasuredFRF]:
    """One :class:`Problem` per measurement (each at its own infeed, ``nip_infeed_m``), averaged."""
    if len(measured) < 2:
        raise IdentifyError(f"step {step}: needs drive-point FRFs at >= 2 infeeds, got {len(measured)}")
    parts, labels, drive = [], [], None
    infeeds = [measurement_infeed_m(ms) for ms in measured]
    if len(set(infeeds)) != len(infeeds):
        raise IdentifyError(f"step {step}: two measurements at the same infeed ({infeeds})")
    n_fit = len(kw.get("fit") or STEPS[step].parameters)
    if len(measured) < n_fit:
        raise IdentifyError(f"step {step}: {n_fit} contact-law coefficients need FRFs at >= {n_fit} infeeds, got {len(measured)}")
    for ms, d in zip(measured, infeeds):
        q = with_values(params, {"nip_infeed_m": d}, f"test condition of {ms.source}")
        prob, dr = make_problem(ms, step, q, **kw)
        parts.append(prob)
        labels.append(f"infeed {1e6 * d:g} um")
        drive = drive or dr
    assert drive is not None
    return MultiProblem(tuple(parts), tuple(labels)), drive


def make_problem(measured: MeasurementSet, step: str, params: ColourUnitParams, *,
                 fit: Sequence[FitParameter] | None = None, band_hz: tuple[float, float] | None = None,
                 weights: tuple[float, float] = (1.0, 1.0), n_segments: int = 4, layout: Layout | None = None,
                 drive_node: int | None = None) -> tuple[Problem, MeasuredFRF]:
    """The objective of a step from a measurement: drive point FRF in the band, mapped to its model sensor."""
    from flexmbs.app.colour_unit import unit_model

    if step not in STEPS:
        raise IdentifyError(f"step '{step}'; allowed: {', '.join(STEPS)}")
    spec = STEPS[step]
    fit = tuple(fit or spec.parameters)
    _check_fit(fit, params)
    if any(not (w >= 0 and math.isfinite(w)) for w in weights) or sum(weights) <= 0:
        raise IdentifyError(f"weights {weights}: need two finite values >= 0, not both 0")
    if layout is None:
        layout = seed_layout(unit_model(params, "installed", "press", 4).handles["sensor_y_m"])
    drives = measured.drive_points()
    if drive_node is not None:
        drives = [h for h in drives if h.response_node == drive_node]
    drives = [h for h in drives if h.response_direction[1:] == spec.direction]
    if not drives:
        raise MeasurementError(f"{measured.source}: no drive-point FRF in direction {spec.direction}"
                               f"{'' if drive_node is None else f' at node {drive_node}'} (reference = response)")
    drive = drives[0]
    point = layout.point(drive.response_node, drive.response_direction)
    if point.roller != "press" or abs(point.y_m) > 1e-9:
        raise IdentifyError(f"drive point node {drive.response_node} is {point.roller} at y = {point.y_m:g} m; "
                            "this version excites the press centre (y = 0)")
    sign = layout.sign(drive.response_node, drive.response_direction) * layout.sign(drive.reference_node, drive.reference_direction)
    acc = drive.converted("accelerance") if drive.kind != "accelerance" else drive
    lo, hi = band_hz or spec.band_hz
    inband = band(acc, lo, hi)
    prob = Problem(params, fit, spec.configuration, spec.direction, point.sensor, sign, inband.freq_hz, inband.values,
                   tuple(float(w) for w in weights), int(n_segments))
    return prob, drive


# ----------------------------------------------------------------------------
# the genetic algorithm, checkpointed
# ----------------------------------------------------------------------------


@dataclass
class IdentificationResult:
    """Outcome of one step."""

    run_id: str
    step: str
    values: dict[str, float]
    objective: float
    ga_values: dict[str, float]
    ga_objective: float
    params: ColourUnitParams
    history: list[dict[str, Any]]
    n_evaluations: int
    n_evaluated_this_run: int
    wall_time_s: dict[str, float]
    verification: dict[str, Any] = field(default_factory=dict)
    truth: dict[str, float] | None = None
    info: dict[str, Any] = field(default_factory=dict)
    drive_frf: dict[str, np.ndarray] = field(default_factory=dict)
    """``freq_hz``, ``measured``, ``fitted`` (complex accelerance at the drive point, in the band)."""
    drive_frfs: list[dict[str, Any]] = field(default_factory=list)
    """One ``drive_frf`` per fitted measurement (several for ``contact_infeeds``), with ``label`` and ``objective``."""

    def recovered_vs_true(self) -> list[dict[str, Any]]:
        rows = []
        for k, v in self.values.items():
            t = (self.truth or {}).get(k)
            rows.append({"parameter": k, "identified": v, "true": t,
                         "error_pct": None if t in (None, 0) else 100.0 * (v - t) / t})
        return rows

    def to_dict(self) -> dict[str, Any]:
        return {"run_id": self.run_id, "step": self.step, "identified": self.values, "objective": self.objective,
                "ga_best": self.ga_values, "ga_objective": self.ga_objective, "recovered_vs_true": self.recovered_vs_true(),
                "n_evaluations": self.n_evaluations, "n_evaluated_this_run": self.n_evaluated_this_run,
                "wall_time_s": self.wall_time_s, "history": self.history, "verification": self.verification,
                "info": self.info}


def _config_hash(problem: Problem, seed: int, population: int, generations: int, n_elite: int) -> str:
    h = hashlib.sha256()
    h.update(json.dumps({"fit": [asdict(p) for p in problem.fit], "cfg": problem.configuration, "dir": problem.direction,
                         "sensor": problem.drive_sensor, "sign": problem.sign, "w": problem.weights,
                         "n": problem.n_segments, "seed": seed, "pop": population, "gen": generations, "elite": n_elite,
                         "params": problem.params.to_dict()}, sort_keys=True, default=str).encode())
    h.update(np.ascontiguousarray(problem.freq_hz).tobytes())
    h.update(np.ascontiguousarray(problem.measured).tobytes())
    return h.hexdigest()


def _lhs(rng: np.random.Generator, n: int, d: int) -> np.ndarray:
    u = (np.argsort(rng.random((d, n)), axis=1).T + rng.random((n, d))) / n
    return u


def _breed(rng: np.random.Generator, pop: np.ndarray, fit: np.ndarray, n_elite: int, gen: int, generations: int) -> np.ndarray:
    n, d = pop.shape
    order = np.argsort(fit, kind="stable")
    children = [pop[i].copy() for i in order[:n_elite]]

    def tournament() -> np.ndarray:
        idx = rng.integers(0, n, size=3)
        return pop[idx[np.argmin(fit[idx])]]

    sigma = 0.15 * (1.0 - gen / max(generations, 1)) + 0.02
    while len(children) < n:
        a, b = tournament(), tournament()
        if rng.random() < 0.9:
            lo, hi = np.minimum(a, b), np.maximum(a, b)
            span = hi - lo
            c = rng.uniform(lo - 0.3 * span, hi + 0.3 * span)
        else:
            c = a.copy()
        mutate = rng.random(d) < max(1.0 / d, 0.3)
        c = c + mutate * rng.normal(0.0, sigma, d)
        children.append(np.clip(c, 0.0, 1.0))
    return np.array(children)


_EVAL_FIELDS = ("phase", "generation", "index", "objective")


def _eval_rows(problem: Problem, phase: str, gen: int, units: np.ndarray, f: np.ndarray, start: int = 0) -> str:
    buf = io.StringIO()
    w = csv.writer(buf)
    for i, (u, fv) in enumerate(zip(units, f)):
        phys = problem.physical(u)
        w.writerow([phase, gen, start + i, repr(float(fv))] + [repr(float(x)) for x in u] + [repr(v) for v in phys.values()])
    return buf.getvalue()


def _eval_header(problem: Problem) -> str:
    return ",".join(list(_EVAL_FIELDS) + [f"u_{p.name}" for p in problem.fit] + [p.name for p in problem.fit]) + "\n"


def _truncate_evaluations(path: Path, problem: Problem, last_generation: int) -> int:
    """Keep only GA rows of generations <= ``last_generation`` (a killed run may have appended more)."""
    from flexmbs.app.simulate import atomic_write_text

    if not path.exists():
        atomic_write_text(path, _eval_header(problem))
        return 0
    lines = path.read_text(encoding="utf-8").splitlines(keepends=True)
    keep = [lines[0]] if lines else [_eval_header(problem)]
    for ln in lines[1:]:
        parts = ln.split(",", 2)
        if len(parts) >= 2 and parts[0] == "ga" and int(parts[1]) <= last_generation:
            keep.append(ln)
    atomic_write_text(path, "".join(keep))
    return len(keep) - 1


def _append(path: Path, text: str) -> None:
    with open(path, "a", encoding="utf-8") as fh:
        fh.write(text)
        fh.flush()


def identify_step(measured: MeasurementSet | Sequence[MeasurementSet], step: str, params: ColourUnitParams,
                  run_dir: str | Path, *,
                  seed: int = 0, population: int = 24, generations: int = 12, n_elite: int = 2,
                  fit: Sequence[FitParameter] | None = None, band_hz: tuple[float, float] | None = None,
                  weights: tuple[float, float] = (1.0, 1.0), n_segments: int = 4, layout: Layout | None = None,
                  polish: bool = True, polish_maxfev: int = 300, workers: int = 1, executor: Any = None,
                  callback: Callable[[int, float], None] | None = None) -> IdentificationResult:
    """Identify one step's parameters from the drive-point FRF of ``measured`` (module docstring).

    Parameters
    ----------
    measured
        The measurement (its drive point in the step's direction is fitted); for
        ``contact_infeeds`` a sequence of contact measurements, one per infeed
        (:func:`measurement_infeed_m`).
    step
        ``free``, ``installed``, ``installed_z``, ``contact`` or ``contact_infeeds`` (:data:`STEPS`).
    params
        Starting parameters (earlier steps' results); the fitted ones are replaced.
    run_dir
        Run folder: ``run.json``, ``evaluations.csv``, ``checkpoint.json``; an
        unfinished run of the same configuration there is resumed.
    seed, population, generations, n_elite
        Genetic algorithm.
    fit
        Parameters and bounds (default: the step's).
    band_hz
        Fitting band (default: the step's); error if the FRF has no overlap.
    weights
        ``(w_mag, w_phase)`` of the objective.
    polish, polish_maxfev
        Nelder-Mead after the GA, and its evaluation budget.
    workers, executor
        Where the GA evaluations run (:func:`evaluation_executor`; default: this process).
        Results do not depend on it.
    callback
        ``callback(generation, best_objective)`` after each checkpoint.
    """
    from scipy.optimize import minimize

    from flexmbs.app.simulate import atomic_write_text

    if int(population) < 4 or int(generations) < 1 or not 0 <= int(n_elite) < int(population):
        raise IdentifyError(f"population {population} (>= 4), generations {generations} (>= 1), elites {n_elite} (< population)")
    t_start = time.perf_counter()
    if step not in STEPS:
        raise IdentifyError(f"step '{step}'; allowed: {', '.join(STEPS)}")
    multi = step == "contact_infeeds"
    if multi != (not isinstance(measured, MeasurementSet)):
        raise IdentifyError(f"step {step}: " + ("give one measurement per infeed (a list)" if multi else "give one measurement"))
    kw = dict(fit=fit, band_hz=band_hz, weights=weights, n_segments=n_segments, layout=layout)
    measured_list: list[MeasurementSet] = list(measured) if multi else [measured]  # type: ignore[arg-type]
    if multi:
        problem, drive = make_multi_problem(measured_list, step, params, **kw)
    else:
        problem, drive = make_problem(measured_list[0], step, params, **kw)
    cfg_hash = _config_hash(problem, seed, population, generations, n_elite)
    run_id = f"identify-{step}-seed{seed}-{cfg_hash[:10]}"
    run = Path(run_dir)
    run.mkdir(parents=True, exist_ok=True)
    run_json = run / "run.json"
    if run_json.exists():
        old = json.loads(run_json.read_text(encoding="utf-8"))
        if old.get("config_hash") != cfg_hash:
            raise IdentifyError(f"{run}: holds another identification run ({old.get('run_id')}); choose another folder")
    elif any(p for p in run.iterdir()):
        raise IdentifyError(f"{run}: not empty and not an identification run folder; choose another")
    from flexmbs.app.outputs import MARKER

    (run / MARKER).unlink(missing_ok=True)  # until this run finishes, the folder must not look complete
    atomic_write_text(run_json, json.dumps({"run_id": run_id, "config_hash": cfg_hash, "step": step, "seed": seed,
                                            "population": population, "generations": generations, "n_elite": n_elite,
                                            "fit": [asdict(p) for p in problem.fit], "band_hz": [float(problem.freq_hz[0]), float(problem.freq_hz[-1])],
                                            "weights": list(problem.weights), "n_segments": n_segments,
                                            "measured": [m.source for m in measured_list] if multi else measured_list[0].source,
                                            "drive_sensor": problem.drive_sensor,
                                            "input_params_sha256": params_digest(params)}, indent=2))
    ckpt_path = run / "checkpoint.json"
    evals_path = run / "evaluations.csv"
    d = len(problem.fit)
    rng = np.random.default_rng(seed)
    history: list[dict[str, Any]] = []
    gen0 = 0
    pop = fitness = None
    if ckpt_path.exists():
        ck = json.loads(ckpt_path.read_text(encoding="utf-8"))
        if ck.get("config_hash") != cfg_hash:
            raise IdentifyError(f"{ckpt_path}: checkpoint of another configuration")
        rng.bit_generator.state = ck["rng_state"]
        pop = np.array(ck["population"], dtype=float)
        fitness = np.array(ck["fitness"], dtype=float)
        history = ck["history"]
        gen0 = int(ck["generation"]) + 1
        n_rows = _truncate_evaluations(evals_path, problem, int(ck["generation"]))
    else:
        from flexmbs.app.simulate import atomic_write_text as _w

        _w(evals_path, _eval_header(problem))
        n_rows = 0
    n_new = 0
    t_ga = time.perf_counter()
    scope = evaluation_executor(workers, executor) if gen0 < generations else contextlib.nullcontext(None)
    with scope as ex:
        for gen in range(gen0, generations):
            if gen == 0:
                new = _lhs(rng, population, d)
                f_new = _evaluate(problem, new, ex)
                pop, fitness = new, f_new
                evaluated, f_eval, start = new, f_new, 0
            else:
                assert pop is not None and fitness is not None
                children = _breed(rng, pop, fitness, n_elite, gen, generations)
                order = np.argsort(fitness, kind="stable")[:n_elite]
                f_children = _evaluate(problem, children[n_elite:], ex)
                fitness = np.concatenate([fitness[order], f_children])
                pop = children
                evaluated, f_eval, start = children[n_elite:], f_children, n_elite
            n_new += len(evaluated)
            n_rows += len(evaluated)
            _append(evals_path, _eval_rows(problem, "ga", gen, evaluated, f_eval, start))
            ib = int(np.argmin(fitness))
            history.append({"generation": gen, "best_objective": float(fitness[ib]), "median_objective": float(np.median(fitness)),
                            "best": problem.physical(pop[ib])})
            atomic_write_text(ckpt_path, json.dumps({"config_hash": cfg_hash, "run_id": run_id, "generation": gen,
                                                     "population": pop.tolist(), "fitness": fitness.tolist(),
                                                     "rng_state": rng.bit_generator.state, "history": history,
                                                     "n_evaluations": n_rows}))
            if callback is not None:
                callback(gen, float(fitness[ib]))
    assert pop is not None and fitness is not None
    t_ga = time.perf_counter() - t_ga
    ib = int(np.argmin(fitness))
    u_ga, f_ga = pop[ib].copy(), float(fitness[ib])
    u_best, f_best = u_ga, f_ga
    t_pol = time.perf_counter()
    n_polish = 0
    if polish:
        rows: list[tuple[np.ndarray, float]] = []

        def fun(u: np.ndarray) -> float:
            v = problem.objective(np.clip(u, 0.0, 1.0))
            rows.append((np.clip(u, 0.0, 1.0), v))
            return v

        res = minimize(fun, u_ga, method="Nelder-Mead", bounds=[(0.0, 1.0)] * d,
                       options={"maxfev": int(polish_maxfev), "xatol": 1e-7, "fatol": 1e-14,
                                "initial_simplex": _simplex(u_ga, 0.05)})
        n_polish = len(rows)
        if rows:
            _append(evals_path, _eval_rows(problem, "polish", -1, np.array([r[0] for r in rows]), np.array([r[1] for r in rows])))
        if float(res.fun) < f_best:
            u_best, f_best = np.clip(res.x, 0.0, 1.0), float(res.fun)
    t_pol = time.perf_counter() - t_pol
    values = problem.physical(u_best)
    identified = with_values(params, values, f"identified: {run_id}")
    m0 = measured_list[0]
    truth = None
    if m0.synthetic and isinstance(m0.metadata.get("truth"), dict):
        truth = {k: float(v) for k, v in m0.metadata["truth"].items() if k in values}
    n_eval_total = n_rows + n_polish
    parts = problem.parts if isinstance(problem, MultiProblem) else (problem,)
    labels = problem.labels if isinstance(problem, MultiProblem) else ("",)
    verification = [verify(pp, mm, values, layout) for pp, mm in zip(parts, measured_list)]
    result = IdentificationResult(
        run_id, step, values, f_best, problem.physical(u_ga), f_ga, identified, history, n_eval_total,
        n_new + n_polish,
        {"ga": t_ga, "polish": t_pol, "total": time.perf_counter() - t_start,
         "per_evaluation": (t_ga + t_pol) / max(n_new + n_polish, 1)},
        verification=verification[0] if not multi else {"infeeds": [v | {"label": lb} for v, lb in zip(verification, labels)],
                                                        "frac_min_verification": min((v["frac_min_verification"] for v in verification
                                                                                      if v["frac_min_verification"] is not None), default=None)},
        truth=truth,
        info={"configuration": problem.configuration, "direction": problem.direction, "drive_sensor": problem.drive_sensor,
              "band_hz": [float(problem.freq_hz[0]), float(problem.freq_hz[-1])], "n_freq": int(problem.freq_hz.size),
              "resumed_from_generation": gen0, "synthetic_measurement": m0.synthetic,
              "truth_model": m0.metadata.get("truth_model"), "note": STEPS[step].note,
              "input_params_sha256": params_digest(params), "output_params_sha256": params_digest(identified),
              "fit": [p.name for p in problem.fit]},
    )
    for pp, lb in zip(parts, labels):
        vals, names = pp.simulate(values)
        d = {"freq_hz": pp.freq_hz.copy(), "measured": pp.measured.copy(),
             "fitted": pp.sign * vals[names.index(pp.drive_sensor)], "label": lb,
             "objective": frf_error(pp.sign * vals[names.index(pp.drive_sensor)], pp.measured, pp.weights)}
        result.drive_frfs.append(d)
    result.drive_frf = result.drive_frfs[0]
    if multi:
        result.info["infeeds_m"] = [float(with_values(pp.params, {}, "").unit["nip_infeed_m"]) for pp in parts]
    return result


def params_digest(params: ColourUnitParams) -> str:
    """SHA-256 of a colour unit's parameter values and sources (to show which set fed which step)."""
    return hashlib.sha256(json.dumps(params.to_dict(), sort_keys=True, default=str).encode()).hexdigest()


def write_identification(result: IdentificationResult, out_dir: str | Path) -> dict[str, str]:
    """Identified parameter set(s), ``identified_{step}.json`` (recovered vs true, errors, timing) and the drive FRFs as CSV."""
    from flexmbs.app.simulate import atomic_write_text

    out = Path(out_dir)
    files = write_parameter_set(result, out)
    name = f"identified_{result.step}.json"
    payload = result.to_dict() | {"parameter_files": files}
    atomic_write_text(out / name, json.dumps(payload, indent=2, default=_json_default))
    buf = io.StringIO()
    buf.write("label,freq_hz,measured_real,measured_imag,fitted_real,fitted_imag\n")
    for d in result.drive_frfs or [result.drive_frf]:
        for f, a, b in zip(d["freq_hz"], d["measured"], d["fitted"]):
            buf.write(f"{d.get('label', '')},{f!r},{a.real!r},{a.imag!r},{b.real!r},{b.imag!r}\n")
    atomic_write_text(out / f"drive_frf_{result.step}.csv", buf.getvalue())
    return {"parameters": files, "json": name, "drive_frf": f"drive_frf_{result.step}.csv"}


def _json_default(o: Any) -> Any:
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    return str(o)


def _simplex(u0: np.ndarray, step: float) -> np.ndarray:
    d = u0.size
    s = [u0.copy()]
    for i in range(d):
        e = u0.copy()
        e[i] = e[i] + step if e[i] + step <= 1.0 else e[i] - step
        s.append(e)
    return np.array(s)


def verify(problem: Problem, measured: MeasurementSet, values: dict[str, float], layout: Layout | None) -> dict[str, Any]:
    """Fitted vs measured at every measured point of the step's direction: FRAC, log-magnitude RMS, peak frequency."""
    from flexmbs.app.colour_unit import unit_model

    if layout is None:
        layout = seed_layout(unit_model(problem.params, "installed", "press", 4).handles["sensor_y_m"])
    vals, names = problem.simulate(values)
    lo, hi = float(problem.freq_hz[0]), float(problem.freq_hz[-1])
    out: dict[str, Any] = {"points": []}
    for h in measured.frfs:
        if h.response_direction[1:] != problem.direction:
            continue
        try:
            pt = layout.point(h.response_node, h.response_direction)
            hb = band(h.converted("accelerance") if h.kind != "accelerance" else h, lo, hi)
        except MeasurementError:
            continue
        if pt.sensor not in names or hb.freq_hz.size != problem.freq_hz.size or not np.allclose(hb.freq_hz, problem.freq_hz):
            continue
        sgn = layout.sign(h.response_node, h.response_direction) * layout.sign(h.reference_node, h.reference_direction)
        hm = sgn * vals[names.index(pt.sensor)]
        hx = hb.values
        frac = float(abs(np.vdot(hx, hm)) ** 2 / (np.vdot(hx, hx).real * np.vdot(hm, hm).real))
        lm = float(np.sqrt(np.mean(np.log(np.abs(hm) / np.abs(hx)) ** 2)))
        fp_m, fp_x = float(problem.freq_hz[np.argmax(np.abs(hm))]), float(problem.freq_hz[np.argmax(np.abs(hx))])
        out["points"].append({"node": h.response_node, "sensor": pt.sensor, "drive_point": h.is_drive_point, "frac": frac,
                              "log_magnitude_rms": lm, "peak_hz_model": fp_m, "peak_hz_measured": fp_x,
                              "peak_error_pct": 100.0 * (fp_m - fp_x) / fp_x})
    pts = [p for p in out["points"] if not p["drive_point"]]
    out["frac_min_verification"] = min((p["frac"] for p in pts), default=None)
    return out


# ----------------------------------------------------------------------------
# writing results
# ----------------------------------------------------------------------------

_SCHEMA = {"press": "roller_press_cylinder", "anilox": "roller_press_cylinder", "unit": "colour_unit"}


def _toml_value(v: Any) -> str:
    if isinstance(v, tuple):
        return "[" + ", ".join(repr(float(x)) for x in v) + "]"
    return repr(float(v))


def parameter_set_toml(pset: ParameterSet, schema: str, description: str) -> str:
    """TOML text of a full parameter set (loadable with ``load_parameter_set``; ``meta.base = schema``)."""
    lines = ["# written by flexmbs identify", "[meta]", f"name = {json.dumps(pset.name + '_identified')}",
             f"description = {json.dumps(description)}", f"base = {json.dumps(schema)}", "", "[params]"]
    for k in pset.keys():
        p = pset.param(k)
        lines.append(f"{k} = {{ value = {_toml_value(p.value)}, unit = {json.dumps(p.unit)}, source = {json.dumps(p.source)} }}")
    return "\n".join(lines) + "\n"


def write_parameter_set(result: IdentificationResult, out_dir: str | Path) -> dict[str, str]:
    """Write each parameter set touched by the step as ``identified_{step}_{set}.toml``; returns {set: file}."""
    from flexmbs.app.simulate import atomic_write_text

    touched = sorted({_split(k)[0] for k in result.values})
    files = {}
    for which in touched:
        name = f"identified_{result.step}_{which}.toml"
        atomic_write_text(Path(out_dir) / name, parameter_set_toml(getattr(result.params, which), _SCHEMA[which],
                                                                    f"{result.step} step, {result.run_id}"))
        files[which] = name
    return files

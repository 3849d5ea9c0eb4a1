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
chain damping beta and Young's modulus as the chain's stiffness scaling; every
body's mass and inertia come exactly from the roller geometry; the optional step
``free_inertia`` also fits ``outer_body_inertia_scale``, the seed's ~15 %
correction of the outer bodies' rotary inertia: +15 % moves the free-free modes
by only 0.44 % / 0.11 % (E moves both alike), yet on same-family data with 2 %
noise it comes back within 1 %),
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
    "MultiProblem",
    "HYPOTHESES",
    "PROCEDURE",
    "IdentificationResult",
    "ProcedureResult",
    "identify_all",
    "write_procedure",
    "step_problem",
    "sensitivity",
    "evaluation_executor",
    "measurement_infeed_m",
    "params_digest",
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
    "free_inertia": StepSpec("free", "x", (100.0, 500.0), (
        FitParameter("press.chain_damping_beta_s", 1.0e-6, 1.0e-4),
        FitParameter("press.youngs_modulus_pa", 1.5e11, 2.7e11, log=False),
        FitParameter("press.outer_body_inertia_scale", 0.6, 1.6, log=False),
    ), "free-free press cylinder: beta, E and the outer body segments' rotary inertia (seed 000 moved it by "
       "about 15 %); optional, not in the default procedure"),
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
        return self.objective_values(self.physical(u))

    def objective_values(self, values: dict[str, float]) -> float:
        """The objective at physical values (any, also outside the bounds)."""
        from flexmbs.app.linear import LinearError
        from flexmbs.models.base import ModelError
        from flexmbs.models.solver import SolveError

        try:
            vals, names = self.simulate(values)
        except (ModelError, LinearError, ParameterError, SolveError, np.linalg.LinAlgError):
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

    def objective_values(self, values: dict[str, float]) -> float:
        return float(np.mean([p.objective_values(values) for p in self.parts]))


def model_frf(params: ColourUnitParams, configuration: str, n_segments: int, freq_hz: np.ndarray,
              direction: str = "x") -> tuple[np.ndarray, list[str]]:
    """Accelerance from a unit force at the press centre to every sensor point (outputs ``{roller}_{i}_{dir}``).

    As :func:`flexmbs.app.colour_unit.unit_frf`, but falls back to the direct solve when the modal
    one refuses (free-free with stiffness-proportional damping: the rigid-body modes make the
    state-space eigenvectors near-defective). Free and installed: the bearing stiffening factor
    is not applied (it is the stiffening *under the nip preload*, a contact-step parameter;
    an installed test has no preload).
    """
    from flexmbs.app import linear as lin_
    from flexmbs.app.colour_unit import unit_linear, unit_model

    if configuration != "contact" and float(params.unit["bearing_stiffening_factor"]) != 1.0:
        params = ColourUnitParams(params.press, params.anilox,
                                  params.unit.with_values(source="no nip preload", bearing_stiffening_factor=1.0))

    model = unit_model(params, configuration, "press", n_segments)
    if configuration == "contact":
        import exudyn

        # a trial whose static preload fails is a penalty, not news: keep Exudyn's banner off the console
        was = exudyn.config.printToConsole
        exudyn.config.printToConsole = False
        try:
            lin = unit_linear(model)
        finally:
            exudyn.config.printToConsole = was
    else:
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
        return _direct_accelerance(lin, b, c, np.asarray(freq_hz, dtype=float)), names
    return res.values, names


def _direct_accelerance(lin: Any, b: np.ndarray, c: np.ndarray, freq_hz: np.ndarray, chunk: int = 64) -> np.ndarray:
    """``C (K + s D + s^2 M)^-1 b s^2`` at ``s = i w``: the direct FRF, batched (as ``linear.frf(method="direct")``)."""
    from flexmbs.app.linear import LinearError

    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import connected_components

    s = 2j * math.pi * freq_hz
    m, k, d = lin.mass, lin.stiffness, lin.damping
    # only the coordinates coupled to the force respond (exactly: no coupling = zero entries)
    a = (np.abs(m) + np.abs(k) + np.abs(d)) > 0.0
    _, comp = connected_components(csr_matrix(a), directed=False)
    idx = np.flatnonzero(np.isin(comp, np.unique(comp[np.asarray(b) != 0.0])))
    m, k, d = m[np.ix_(idx, idx)], k[np.ix_(idx, idx)], d[np.ix_(idx, idx)]
    c = np.asarray(c)[:, idx]
    out = np.empty((c.shape[0], s.size), dtype=complex)
    bb = np.asarray(b, dtype=complex)[idx]
    for j0 in range(0, s.size, chunk):
        sj = s[j0:j0 + chunk]
        z = k[None] + sj[:, None, None] * d[None] + (sj * sj)[:, None, None] * m[None]
        try:
            x = np.linalg.solve(z, np.broadcast_to(bb, (sj.size, bb.size))[..., None])[..., 0]
        except np.linalg.LinAlgError:
            raise LinearError(f"direct FRF: dynamic stiffness is singular near {freq_hz[j0]:g} Hz") from None
        out[:, j0:j0 + chunk] = (x @ c.T).T * (sj * sj)[None, :]
    return out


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


def _config_hash(problem: Problem | MultiProblem, seed: int, population: int, generations: int, n_elite: int) -> str:
    h = hashlib.sha256()
    h.update(json.dumps({"seed": seed, "pop": population, "gen": generations, "elite": n_elite}, sort_keys=True).encode())
    for part in (problem.parts if isinstance(problem, MultiProblem) else (problem,)):
        h.update(json.dumps({"fit": [asdict(p) for p in part.fit], "cfg": part.configuration, "dir": part.direction,
                             "sensor": part.drive_sensor, "sign": part.sign, "w": part.weights,
                             "n": part.n_segments, "params": part.params.to_dict()}, sort_keys=True, default=str).encode())
        h.update(np.ascontiguousarray(part.freq_hz).tobytes())
        h.update(np.ascontiguousarray(part.measured).tobytes())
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
        result.info["infeeds_m"] = [float(pp.params.unit["nip_infeed_m"]) for pp in parts]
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


# ----------------------------------------------------------------------------
# the three steps as one procedure
# ----------------------------------------------------------------------------


def step_problem(measured: MeasurementSet | Sequence[MeasurementSet], step: str, params: ColourUnitParams,
                 **kw: Any) -> Problem | MultiProblem:
    """The objective of a step (as :func:`identify_step` builds it), e.g. for :func:`sensitivity`."""
    if step == "contact_infeeds":
        return make_multi_problem(list(measured), step, params, **kw)[0]  # type: ignore[arg-type]
    return make_problem(measured, step, params, **kw)[0]  # type: ignore[arg-type]


def sensitivity(problem: Problem | MultiProblem, values: dict[str, float], rel: float = 0.05,
                profile_maxfev: int = 40, weak_below: float = 0.1) -> list[dict[str, Any]]:
    """Objective sensitivity of each fitted parameter at ``values`` (normally the identified optimum).

    For each parameter ``p``: ``J`` at ``p (1 - rel)`` and ``p (1 + rel)``, others held
    (``one_at_a_time``), and with the others re-fitted (``profile``: Nelder-Mead over the other
    parameters' unit coordinates, ``profile_maxfev`` evaluations per side). Reported as the
    relative increase ``(J - J*) / J*`` (mean of both sides). ``weak`` when the profile increase
    is below ``weak_below``: a ``rel`` error of that parameter hides in the misfit the noise and
    model-form error already leave (``J*``), or is compensated by the other parameters.
    """
    from scipy.optimize import minimize

    j0 = problem.objective_values(values)
    ref = max(j0, 1e-300)
    fit = list(problem.fit)
    rows = []
    for i, p in enumerate(fit):
        sides_oat, sides_prof = [], []
        for sgn in (-1.0, 1.0):
            v = dict(values)
            v[p.name] = values[p.name] * (1.0 + sgn * rel) if values[p.name] != 0 else sgn * rel * (p.upper - p.lower)
            j_oat = problem.objective_values(v)
            sides_oat.append(j_oat)
            others = [q for q in fit if q.name != p.name]
            j_prof = j_oat
            if others and profile_maxfev > 0:
                u0 = np.array([min(max(q.to_unit(values[q.name]), 0.0), 1.0) for q in others])

                def fun(u: np.ndarray, v=v, others=others) -> float:
                    w = dict(v)
                    w.update({q.name: q.to_phys(float(np.clip(ui, 0.0, 1.0))) for q, ui in zip(others, u)})
                    return problem.objective_values(w)

                res = minimize(fun, u0, method="Nelder-Mead", bounds=[(0.0, 1.0)] * len(others),
                               options={"maxfev": int(profile_maxfev), "xatol": 1e-6, "fatol": 1e-14,
                                        "initial_simplex": _simplex(u0, 0.02)})
                j_prof = min(float(res.fun), j_oat)
            sides_prof.append(j_prof)
        inc_oat = float(np.mean([(j - j0) / ref for j in sides_oat]))
        inc_prof = float(np.mean([(j - j0) / ref for j in sides_prof]))
        rows.append({"parameter": p.name, "value": values[p.name], "objective": j0,
                     "objective_minus": sides_oat[0], "objective_plus": sides_oat[1],
                     "one_at_a_time": inc_oat, "profile": inc_prof, "weak": bool(inc_prof < weak_below)})
    return rows


@dataclass
class ProcedureResult:
    """Outcome of :func:`identify_all`: the chained steps, the hypothesis test, the final set."""

    run_id: str
    steps: dict[str, IdentificationResult]
    hypotheses: dict[str, IdentificationResult]
    params: ColourUnitParams
    chain: list[dict[str, Any]]
    skipped: dict[str, str]
    wall_time_s: dict[str, float]

    def recovered_vs_true(self) -> list[dict[str, Any]]:
        """One row per identified parameter and step (``true`` None on measured data)."""
        return [{"step": s} | r for s, res in self.steps.items() for r in res.recovered_vs_true()]

    def final_vs_true(self) -> list[dict[str, Any]]:
        """Each parameter's final value (the last step that fitted it) against the truth."""
        last: dict[str, dict[str, Any]] = {}
        for row in self.recovered_vs_true():
            last[row["parameter"]] = row
        return list(last.values())

    def hypothesis_table(self) -> list[dict[str, Any]]:
        """Contact objective with the bearing stiffening free (the ``contact`` step) and held (A, B)."""
        rows = []
        c = self.steps.get("contact")
        if c is not None:
            rows.append({"hypothesis": "free fit", "bearing_stiffening_factor": c.values.get("bearing_stiffening_factor"),
                         "nip_a1_n_per_m2": c.values.get("nip_a1_n_per_m2"), "objective": c.objective, "run_id": c.run_id})
        for h, res in self.hypotheses.items():
            rows.append({"hypothesis": h, "bearing_stiffening_factor": HYPOTHESES[h],
                         "nip_a1_n_per_m2": res.values["nip_a1_n_per_m2"], "objective": res.objective, "run_id": res.run_id})
        return rows

    @property
    def better_hypothesis(self) -> str | None:
        """``A`` or ``B``: the lower contact objective (None if not tested)."""
        if len(self.hypotheses) < 2:
            return None
        return min(self.hypotheses, key=lambda h: self.hypotheses[h].objective)

    def to_dict(self) -> dict[str, Any]:
        return {"run_id": self.run_id, "chain": self.chain, "skipped": self.skipped,
                "recovered_vs_true": self.recovered_vs_true(), "final_vs_true": self.final_vs_true(),
                "hypotheses": self.hypothesis_table(),
                "better_hypothesis": self.better_hypothesis, "wall_time_s": self.wall_time_s,
                "steps": {s: r.to_dict() for s, r in self.steps.items()},
                "hypothesis_runs": {h: r.to_dict() for h, r in self.hypotheses.items()}}


def _has_drive(ms: MeasurementSet, direction: str) -> bool:
    return any(h.response_direction[1:] == direction for h in ms.drive_points())


def identify_all(measured: Mapping[str, MeasurementSet | Sequence[MeasurementSet]], params: ColourUnitParams,
                 out_dir: str | Path, *, seed: int = 0, population: int = 24, generations: int = 12,
                 n_segments: int = 4, layout: Layout | None = None, weights: tuple[float, float] = (1.0, 1.0),
                 polish_maxfev: int = 300, workers: int = 1, executor: Any = None, hypotheses: bool = True,
                 steps: Sequence[str] | None = None,
                 callback: Callable[[str, int, float], None] | None = None) -> ProcedureResult:
    """Seed 000's three steps in order, each starting from the previous step's identified set.

    Parameters
    ----------
    measured
        ``{"free": set, "installed": set, "contact": set, "contact_infeeds": [set, ...]}``; a
        missing configuration skips its step(s). ``installed`` is fitted in x and, when the set
        has a z drive point, in z (``installed_z``). ``contact_infeeds`` (>= 2 sets at different
        infeeds, :func:`measurement_infeed_m`) fits a1, a2 (and a3 from 3 infeeds) with the
        bearing stiffening of the ``contact`` step.
    params
        Starting parameters (packaged or a user's set).
    out_dir
        Each step runs in ``OUT/<step>`` (resumable, :func:`identify_step`), the hypotheses in
        ``OUT/hypothesis_A``, ``OUT/hypothesis_B``.
    hypotheses
        Also fit the contact data under the two coupled-mode hypotheses (:data:`HYPOTHESES`):
        bearing stiffening held at 1.5 (A) or 1.0 (B), a1 fitted; their objectives say which
        explains the data better. They do not feed the chain.
    steps
        Subset of :data:`PROCEDURE` to run (default: every step with data).
    workers, executor
        One evaluation pool for every step (:func:`evaluation_executor`).
    callback
        ``callback(step, generation, best_objective)``.
    """
    t0 = time.perf_counter()
    out = Path(out_dir)
    wanted = list(steps or PROCEDURE)
    for s in wanted:
        if s not in PROCEDURE:
            raise IdentifyError(f"step '{s}' is not part of the procedure; allowed: {', '.join(PROCEDURE)}")
    data: dict[str, Any] = {}
    skipped: dict[str, str] = {}
    if "free" in measured:
        data["free"] = measured["free"]
    if "installed" in measured:
        ms = measured["installed"]
        assert isinstance(ms, MeasurementSet)
        data["installed"] = ms
        if _has_drive(ms, "z"):
            data["installed_z"] = ms
        else:
            skipped["installed_z"] = "the installed measurement has no z drive point"
    if "installed_z" in measured:
        data["installed_z"] = measured["installed_z"]
    if "contact" in measured:
        data["contact"] = measured["contact"]
    inf = measured.get("contact_infeeds")
    if inf:
        data["contact_infeeds"] = list(inf)  # type: ignore[arg-type]
    else:
        skipped["contact_infeeds"] = "no contact FRFs at several infeeds: a2, a3 not identified (one preload sees only the tangent stiffness)"
    for s in PROCEDURE:
        if s not in data and s not in skipped:
            skipped[s] = "no measurement"
    if not any(s in data for s in wanted):
        raise IdentifyError(f"identify --step all: no measurement for any of {', '.join(wanted)}")
    results: dict[str, IdentificationResult] = {}
    hyp: dict[str, IdentificationResult] = {}
    chain: list[dict[str, Any]] = []
    current = params
    timings: dict[str, float] = {}
    common = dict(seed=seed, population=population, generations=generations, n_segments=n_segments, layout=layout,
                  weights=weights, polish_maxfev=polish_maxfev)
    with evaluation_executor(workers, executor) as ex:
        for s in PROCEDURE:
            if s not in wanted or s not in data:
                continue
            fit = None
            if s == "contact_infeeds" and len(data[s]) < 3:
                fit = STEPS[s].parameters[:2]
            cb = (lambda g, f, s=s: callback(s, g, f)) if callback else None
            res = identify_step(data[s], s, current, out / s, fit=fit, executor=ex, callback=cb, **common)
            results[s] = res
            chain.append({"step": s, "run_id": res.run_id, "input_from": chain[-1]["step"] if chain else "start",
                          "input_params_sha256": res.info["input_params_sha256"],
                          "output_params_sha256": res.info["output_params_sha256"], "fitted": list(res.values)})
            timings[s] = res.wall_time_s["total"]
            if s == "contact" and hypotheses:
                start = current  # the contact step's input: installed result
                for h, fac in HYPOTHESES.items():
                    q = with_values(start, {"bearing_stiffening_factor": fac}, f"hypothesis {h} of the colour-unit study")
                    cbh = (lambda g, f, h=h: callback(f"hypothesis_{h}", g, f)) if callback else None
                    hyp[h] = identify_step(data[s], "contact", q, out / f"hypothesis_{h}", fit=STEPS["contact"].parameters[:1],
                                           executor=ex, callback=cbh, **common)
                    timings[f"hypothesis_{h}"] = hyp[h].wall_time_s["total"]
            current = res.params
    digest = hashlib.sha256("|".join(c["run_id"] for c in chain).encode()).hexdigest()[:10]
    timings["total"] = time.perf_counter() - t0
    return ProcedureResult(f"identify-all-seed{seed}-{digest}", results, hyp, current, chain, skipped, timings)


def write_procedure(result: ProcedureResult, out_dir: str | Path) -> dict[str, Any]:
    """Each step's files in ``OUT/<step>``; ``OUT/identified_all_{set}.toml`` (the final set) and ``OUT/identification.json``."""
    from flexmbs.app.simulate import atomic_write_text

    out = Path(out_dir)
    files: dict[str, Any] = {"steps": {}}
    for s, res in list(result.steps.items()) + [(f"hypothesis_{h}", r) for h, r in result.hypotheses.items()]:
        files["steps"][s] = write_identification(res, out / s)
    touched = sorted({_split(k)[0] for res in result.steps.values() for k in res.values})
    files["parameters"] = {}
    for which in touched:
        name = f"identified_all_{which}.toml"
        atomic_write_text(out / name, parameter_set_toml(getattr(result.params, which), _SCHEMA[which],
                                                         f"three-step identification, {result.run_id}"))
        files["parameters"][which] = name
    atomic_write_text(out / "identification.json", json.dumps(result.to_dict() | {"files": files}, indent=2,
                                                              default=_json_default))
    files["json"] = "identification.json"
    return files

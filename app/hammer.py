"""Simulated impact-hammer test: time integration, then the H1 accelerance.

The split of DESIGN.md: a *builder* (models side) builds a fresh Exudyn model
with the hammer load and the accelerometers; this module solves it (static
preload, then the time integration) and estimates the FRF from the simulated
force and acceleration records with :func:`flexmbs.app.linear.h1_estimate`.

Builder contract
----------------
``model_builder(excitation, points) -> Model`` where

* ``excitation`` is a :class:`HammerExcitation` (where, which direction, the
  pulse), to be added with :func:`flexmbs.models.linearize.hammer_load`
  (returns a :class:`~flexmbs.models.linearize.HammerLoad`, stored as
  ``model.handles["hammer"]``, with its force sensor);
* ``points`` are the :class:`MeasurementPoint` s; ``model.sensors[p.name]``
  must be a triaxial acceleration sensor at ``p`` (e.g.
  ``RollerChain.sensor_at(mbs, p.y_m, output="Acceleration")``); the
  measured component is the projection on ``p.direction_xyz``.

A fresh model per test (EXUDYN_NOTES: repeated solves of one model can drift).
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass
from typing import Callable, Sequence

import numpy as np

from flexmbs.app.linear import FRF, LinearError, h1_estimate
from flexmbs.models.base import Model
from flexmbs.models.linearize import HammerLoad, solve_static
from flexmbs.models.solver import SolverSettings, SolveError, solve_dynamic, solver_settings

__all__ = ["HammerExcitation", "MeasurementPoint", "simulate_hammer_test", "hammer_records"]


def _unit(v: Sequence[float], what: str) -> tuple[float, float, float]:
    a = np.asarray(v, dtype=float)
    if a.shape != (3,) or not np.isfinite(a).all() or np.linalg.norm(a) == 0:
        raise LinearError(f"{what} {tuple(v)} must be a non-zero 3-vector")
    a = a / np.linalg.norm(a)
    return (float(a[0]), float(a[1]), float(a[2]))


@dataclass(frozen=True)
class HammerExcitation:
    """One impact: position on the roller axis, direction and half-sine pulse.

    Parameters
    ----------
    y_m
        Axial position of the impact.
    peak_force_n, duration_s
        Half-sine pulse (peak force, contact time).
    direction_xyz
        Force direction (normalised), default +x (the line of centres).
    t0_s
        Start of the pulse (> 0: the record starts at rest).
    roller
        Name of the roller, for builders with several.
    """

    y_m: float
    peak_force_n: float
    duration_s: float
    direction_xyz: tuple[float, float, float] = (1.0, 0.0, 0.0)
    t0_s: float = 1.0e-3
    roller: str = "press"

    def __post_init__(self) -> None:
        object.__setattr__(self, "direction_xyz", _unit(self.direction_xyz, "hammer direction"))
        for name in ("peak_force_n", "duration_s"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise LinearError(f"hammer {name} = {v} must be > 0")
        if not (math.isfinite(self.t0_s) and self.t0_s >= 0):
            raise LinearError(f"hammer t0_s = {self.t0_s} must be >= 0")


@dataclass(frozen=True)
class MeasurementPoint:
    """A virtual accelerometer: a named point on the roller axis and the measured direction."""

    name: str
    y_m: float
    direction_xyz: tuple[float, float, float] = (1.0, 0.0, 0.0)
    roller: str = "press"

    def __post_init__(self) -> None:
        object.__setattr__(self, "direction_xyz", _unit(self.direction_xyz, f"direction of '{self.name}'"))


def hammer_records(model: Model, excitation: HammerExcitation, points: Sequence[MeasurementPoint]) -> dict[str, np.ndarray]:
    """Force and acceleration records of a solved hammer model.

    Returns
    -------
    dict
        ``time_s`` (n,), ``force_n`` (n,) along the hammer direction and
        ``acceleration_m_per_s2`` (n, n_points) along each point's direction,
        ``triaxial_m_per_s2`` (n, n_points, 3) the full sensor vectors.
    """
    hammer = model.handles.get("hammer")
    if not isinstance(hammer, HammerLoad) or hammer.force_sensor is None:
        raise LinearError(f"model '{model.kind}' has no hammer load with a force sensor in handles['hammer']")
    fdata = np.asarray(model.mbs.GetSensorStoredData(hammer.force_sensor))
    t = fdata[:, 0]
    force = fdata[:, 1:4] @ np.asarray(hammer.direction)
    tri = np.empty((t.size, len(points), 3))
    for j, p in enumerate(points):
        data = model.sensor_data(p.name)
        if data.shape[0] != t.size or data.shape[1] != 4:
            raise LinearError(f"sensor '{p.name}' has shape {data.shape}; expected ({t.size}, 4) (time + triaxial)")
        tri[:, j, :] = data[:, 1:4]
    acc = np.einsum("njk,jk->nj", tri, np.asarray([p.direction_xyz for p in points]))
    return {"time_s": t, "force_n": force, "acceleration_m_per_s2": acc, "triaxial_m_per_s2": tri}


def simulate_hammer_test(
    model_builder: Callable[[HammerExcitation, Sequence[MeasurementPoint]], Model],
    excitation: HammerExcitation,
    sensors: Sequence[MeasurementPoint],
    end_time_s: float,
    settings: SolverSettings | None = None,
    *,
    freq_hz: np.ndarray | None = None,
    n_fft: int | None = None,
    max_freq_hz: float | None = None,
    exponential_window_tau_s: float | None = None,
    static_preload: bool = True,
    keep_records: bool = False,
) -> FRF:
    """Simulate an impact-hammer test and estimate the H1 accelerance.

    Parameters
    ----------
    model_builder
        ``model_builder(excitation, sensors) -> Model`` (module docstring).
    excitation
        The impact.
    sensors
        The accelerometers (outputs, in this order).
    end_time_s
        Record length. The response should have decayed by then (check
        ``info["end_to_peak_ratio"]``); otherwise use
        ``exponential_window_tau_s``.
    settings
        Solver settings (default :func:`~flexmbs.models.solver.solver_settings`);
        the sensors record every step.
    freq_hz, n_fft, max_freq_hz, exponential_window_tau_s
        Passed to :func:`~flexmbs.app.linear.h1_estimate`.
    static_preload
        Solve the static equilibrium first (gravity, nip preload); the pulse
        is off during it.
    keep_records
        Keep the time records in ``info["records"]``.

    Returns
    -------
    FRF
        Accelerance (m/(s^2*N)) at ``sensors`` (rows); ``info`` holds the
        excitation, sensors, solver settings, steps, wall times,
        ``end_to_peak_ratio`` (largest |a| over the last 5 % of the record
        relative to the peak |a|, per sensor).

    Raises
    ------
    flexmbs.models.solver.SolveError
        When the static or the dynamic solve fails.
    """
    if not sensors:
        raise LinearError("simulate_hammer_test needs at least one measurement point")
    names = [p.name for p in sensors]
    if len(set(names)) != len(names):
        raise LinearError(f"measurement point names must be unique, got {names}")
    if not (math.isfinite(end_time_s) and end_time_s > excitation.t0_s + excitation.duration_s):
        raise LinearError(f"end_time_s = {end_time_s} must exceed the end of the pulse ({excitation.t0_s + excitation.duration_s:g} s)")
    settings = settings or solver_settings()
    t_build = time.perf_counter()
    model = model_builder(excitation, sensors)
    if not isinstance(model, Model):
        raise LinearError(f"model_builder returned {type(model).__name__}, not a Model")
    for p in sensors:
        if p.name not in model.sensors:
            raise LinearError(f"model '{model.kind}' has no sensor '{p.name}'; has: {', '.join(model.sensors)}")
    t_static = time.perf_counter()
    if static_preload:
        solve_static(model, settings)
    t_dyn = time.perf_counter()
    stats = solve_dynamic(model, settings, end_time_s)
    t_done = time.perf_counter()
    rec = hammer_records(model, excitation, sensors)
    dt = np.diff(rec["time_s"])
    if dt.size and np.max(np.abs(dt - settings.step_s)) > 1e-3 * settings.step_s:
        raise SolveError(
            f"{model.kind}: the integrator reduced its step (Newton missed newton_absolute_tolerance = "
            f"{settings.newton_absolute_tolerance:g}); the FFT needs a uniform record: raise it (about 1e-4 for stiff "
            "roller joints) or lower the step"
        )
    acc = rec["acceleration_m_per_s2"]
    if not np.isfinite(acc).all():
        raise SolveError(f"{model.kind}: hammer response is not finite; try a smaller step")
    result = h1_estimate(rec["time_s"], rec["force_n"], acc, kind="accelerance", freq_hz=freq_hz, n_fft=n_fft,
                         max_freq_hz=max_freq_hz, exponential_window_tau_s=exponential_window_tau_s,
                         window_start_s=excitation.t0_s if exponential_window_tau_s is not None else None)
    n_tail = max(1, acc.shape[0] // 20)
    peak = np.max(np.abs(acc), axis=0)
    tail = np.max(np.abs(acc[-n_tail:]), axis=0)
    info = dict(result.info)
    info.update({
        "method": "simulated_hammer_h1",
        "excitation": asdict(excitation),
        "sensors": [asdict(p) for p in sensors],
        "solver": settings.to_dict(),
        "solver_stats": stats,
        "model_kind": model.kind,
        "end_to_peak_ratio": (tail / np.where(peak > 0, peak, 1.0)).tolist(),
        "wall_time_s": {"build": t_static - t_build, "static": t_dyn - t_static, "dynamic": t_done - t_dyn,
                        "h1": time.perf_counter() - t_done},
    })
    if keep_records:
        info["records"] = rec
    return FRF(result.freq_hz, result.values, result.kind, result.unit, info)

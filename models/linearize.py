"""Exudyn side of the linear analysis: static preload, M K D, hammer load, accelerometers.

* :func:`solve_static` solves the static equilibrium (preload) with
  ``SolveStatic(updateInitialValues=True)``, so that the linearisation and any
  later dynamic run start from it.
* :func:`linearized_matrices` returns dense ``(M, K, D)`` of
  ``M q'' + D q' + K q = f`` at the model's *initial* state via
  ``mbs.ComputeLinearizedSystem`` (Exudyn 1.13.6 signature
  ``(simulationSettings=None, projectIntoConstraintNullspace=False, ...,
  autoAssemble=True) -> [M, K, D]``): call :func:`solve_static` first when the
  system is preloaded. The numpy side is :mod:`flexmbs.app.linear`.
* :func:`hammer_load` adds a half-sine impulse ``F(t) = F0 sin(pi (t - t0)/T)``
  on ``[t0, t0 + T]``, zero elsewhere, as a ``LoadForceVector`` with a symbolic
  (C++) load user function, plus a ``SensorLoad`` (the virtual force
  transducer, every step).
* :func:`add_accelerometers` adds the virtual triaxial accelerometers of a
  measurement grid along a roller.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np

from flexmbs.models.base import Model, ModelError
from flexmbs.models.solver import SolverSettings, SolveError, solver_settings

__all__ = [
    "solve_static",
    "linearized_matrices",
    "static_settings",
    "HammerLoad",
    "hammer_load",
    "half_sine_force_n",
    "add_accelerometers",
]


STATIC_PSEUDO_TIME_S = 1.0e-9
"""End of the static solver's pseudo-time (see :func:`static_settings`)."""


def _mbs_of(model: Any) -> tuple[Any, str]:
    if isinstance(model, Model):
        return model.mbs, model.kind
    if hasattr(model, "SolveStatic"):
        return model, "mbs"
    raise ModelError(f"expected a Model or an Exudyn MainSystem, got {type(model).__name__}")


def static_settings(settings: SolverSettings | None = None):
    """Exudyn ``SimulationSettings`` for one static solve (no files, quiet).

    The Newton tolerances come from ``settings`` (default
    :func:`flexmbs.models.solver.solver_settings`); full Newton, one load step
    (the preloads of the colour unit are moderate; a failure says so).
    """
    import exudyn as exu

    s = settings or solver_settings()
    ss = exu.SimulationSettings()
    st = ss.staticSolver
    st.numberOfLoadSteps = 1
    # Exudyn's static pseudo-time runs over [0, loadStepDuration] (default 1 s) and time-dependent loads are
    # evaluated there; a 1 ns "duration" puts the preload at the dynamic start time t = 0 (hammer pulses at
    # t0 >= 0 are off, the image coverage is that at t = 0). Load factors and Newton do not depend on it.
    st.loadStepDuration = STATIC_PSEUDO_TIME_S
    st.minimumStepSize = 1e-8 * STATIC_PSEUDO_TIME_S
    st.verboseMode = 0
    st.newton.relativeTolerance = s.newton_relative_tolerance
    st.newton.absoluteTolerance = s.newton_absolute_tolerance
    st.newton.useModifiedNewton = False
    st.newton.maxIterations = 50
    ss.solution.file.write = False
    ss.show.computationTime = False
    ss.show.statistics = False
    return ss


def solve_static(model: Any, settings: SolverSettings | None = None) -> dict[str, Any]:
    """Solve the static equilibrium and make it the initial state.

    Parameters
    ----------
    model
        A :class:`~flexmbs.models.base.Model` (or a ``MainSystem``); assembled
        if needed.
    settings
        Newton tolerances (see :func:`static_settings`).

    Returns
    -------
    dict
        ``max_displacement`` (largest |q - q_before| over the ODE2
        coordinates, their SI units).

    Raises
    ------
    SolveError
        When the static solver fails (singular system: a free coordinate, e.g.
        a roller without axial or torsional restraint; no convergence).
    """
    mbs, kind = _mbs_of(model)
    if not mbs.systemIsConsistent:
        mbs.Assemble()
    q0 = np.asarray(mbs.systemData.GetODE2Coordinates(), dtype=float)
    ss = static_settings(settings)
    try:
        ok = mbs.SolveStatic(ss, updateInitialValues=True)
    except Exception as err:  # Exudyn raises a generic error for a singular Jacobian
        first = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
        raise SolveError(f"{kind}: static solve failed ({first}); is a coordinate free (no spring, no support)?") from None
    if ok is False:
        raise SolveError(f"{kind}: static solve did not converge; is a coordinate free or the preload too large for one load step?")
    q = np.asarray(mbs.systemData.GetODE2Coordinates(), dtype=float)
    if not np.isfinite(q).all():
        raise SolveError(f"{kind}: static solution is not finite")
    return {"max_displacement": float(np.max(np.abs(q - q0))) if q.size else 0.0}


def linearized_matrices(model: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Dense ``(M, K, D)`` at the initial state of the (assembled) model.

    ``K = -d(f_ODE2)/dq`` and ``D = -d(f_ODE2)/dq_t`` of Exudyn's right-hand
    side, so ``M q'' + D q' + K q = f``. Solve the static preload first
    (:func:`solve_static`); constraints (algebraic equations) are not
    projected out: the roller models are pure ODE2 systems.

    Raises
    ------
    ModelError
        When the system has algebraic or ODE1 coordinates (not supported here).
    """
    mbs, kind = _mbs_of(model)
    if not mbs.systemIsConsistent:
        mbs.Assemble()
    sd = mbs.systemData
    n_ode1, n_ae = sd.ODE1Size(), sd.AEsize()
    if n_ode1 or n_ae:
        raise ModelError(f"{kind}: linearized_matrices supports pure ODE2 systems; has {n_ode1} ODE1 and {n_ae} AE coordinates")
    m, k, d = mbs.ComputeLinearizedSystem(autoAssemble=False)[:3]
    return np.array(m, dtype=float), np.array(k, dtype=float), np.array(d, dtype=float)


# ----------------------------------------------------------------------------
# hammer load
# ----------------------------------------------------------------------------


def half_sine_force_n(t_s: float | np.ndarray, peak_force_n: float, duration_s: float, t0_s: float = 0.0):
    """The hammer pulse in plain Python: ``F0 sin(pi (t - t0)/T)`` on ``[t0, t0 + T]``, else 0."""
    t = np.asarray(t_s, dtype=float)
    tau = (t - t0_s) / duration_s
    f = np.where((tau >= 0.0) & (tau <= 1.0), peak_force_n * np.sin(math.pi * np.clip(tau, 0.0, 1.0)), 0.0)
    return float(f) if f.ndim == 0 else f


@dataclass
class HammerLoad:
    """Handle of a hammer impulse in a model.

    Attributes
    ----------
    load
        ``LoadForceVector`` number.
    force_sensor
        ``SensorLoad`` number (3 components: the force vector, N) or None.
    direction
        Unit vector of the force (global frame).
    peak_force_n, duration_s, t0_s
        The pulse.
    user_function
        The symbolic user function (kept alive with the handle).
    """

    load: int
    force_sensor: int | None
    direction: tuple[float, float, float]
    peak_force_n: float
    duration_s: float
    t0_s: float
    user_function: Any = field(default=None, repr=False)

    def force_n(self, t_s: float | np.ndarray):
        """The applied force magnitude along ``direction`` (plain-Python law)."""
        return half_sine_force_n(t_s, self.peak_force_n, self.duration_s, self.t0_s)


def hammer_load(
    mbs: Any,
    marker: int,
    direction_xyz: Sequence[float],
    peak_force_n: float,
    duration_s: float,
    t0_s: float = 1.0e-3,
    add_sensor: bool = True,
) -> HammerLoad:
    """Add a half-sine hammer impulse at ``marker`` (a position or rigid marker).

    Parameters
    ----------
    mbs
        Exudyn ``MainSystem``.
    marker
        Marker at the impact point (e.g. ``RollerChain.marker_at``).
    direction_xyz
        Direction of the force (normalised here), global frame.
    peak_force_n
        Peak force F0, N.
    duration_s
        Contact time T, s (its spectrum is flat to within 10 % up to about
        0.35/T and has its first zero at 1.5/T).
    t0_s
        Start of the impulse (> 0 keeps the first sample at rest).
    add_sensor
        Add a ``SensorLoad`` (stored every step) as the force transducer.

    Notes
    -----
    The static solver runs its own pseudo-time 0..1 and evaluates load user
    functions there: a pulse inside [0, 1] s would load the static solution.
    Build the hammer after solving the preload, or keep ``t0_s > 1`` s, or
    (as :func:`flexmbs.app.hammer.simulate_hammer_test` does) solve the static
    preload with the hammer switched off by ``mbs.SetLoadParameter``.
    """
    import exudyn as exu
    import exudyn.itemInterface as eii
    from exudyn.advancedUtilities import CreateSymbolicUserFunction

    d = np.asarray(direction_xyz, dtype=float)
    if d.shape != (3,) or not np.isfinite(d).all() or np.linalg.norm(d) == 0.0:
        raise ModelError(f"hammer direction {tuple(direction_xyz)} must be a non-zero 3-vector")
    d = d / np.linalg.norm(d)
    for name, v in (("peak_force_n", peak_force_n), ("duration_s", duration_s)):
        if not (math.isfinite(v) and v > 0):
            raise ModelError(f"hammer {name} = {v} must be > 0")
    if not (math.isfinite(t0_s) and t0_s >= 0):
        raise ModelError(f"hammer t0_s = {t0_s} must be >= 0")
    esym = exu.symbolic
    f0, tdur, ts = float(peak_force_n), float(duration_s), float(t0_s)
    dx, dy, dz = (float(v) for v in d)
    zero = esym.Real(0.0)

    def law(mbs, t, loadVector):  # noqa: N803 (Exudyn's interface)
        tau = (t - ts) / tdur
        f = esym.IfThenElse(tau < 0.0, zero, esym.IfThenElse(tau > 1.0, zero, f0 * esym.sin(math.pi * tau)))
        return [dx * f, dy * f, dz * f]

    load = mbs.AddLoad(eii.LoadForceVector(markerNumber=marker, loadVector=[0.0, 0.0, 0.0]))
    sf = CreateSymbolicUserFunction(mbs, law, "loadVectorUserFunction", load)
    mbs.SetLoadParameter(load, "loadVectorUserFunction", sf)
    sensor = mbs.AddSensor(eii.SensorLoad(loadNumber=load, storeInternal=True, writeToFile=False)) if add_sensor else None
    return HammerLoad(int(load), None if sensor is None else int(sensor), (dx, dy, dz), f0, tdur, ts, sf)


# ----------------------------------------------------------------------------
# virtual accelerometers
# ----------------------------------------------------------------------------


def add_accelerometers(mbs: Any, chain: Any, y_m: Sequence[float], prefix: str) -> dict[str, int]:
    """Triaxial accelerometers on the roller axis at ``y_m``: ``{f"{prefix}_{i}": sensor}``.

    Each sensor stores the global acceleration vector (x, y, z; m/s^2) of the
    axis point every step (``chain.sensor_at(mbs, y, output="Acceleration")``).
    Their linear counterparts are ``chain.point_vector(mbs, y, e)`` for
    ``e`` = x, y, z.
    """
    if not hasattr(chain, "sensor_at"):
        raise ModelError(f"{type(chain).__name__} has no sensor_at(mbs, y_m, output)")
    return {f"{prefix}_{i}": int(chain.sensor_at(mbs, float(y), output="Acceleration")) for i, y in enumerate(y_m)}

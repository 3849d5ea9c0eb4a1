"""Solver settings (one factory) and the dynamic solve of a :class:`Model`.

Exudyn integrates with a fixed step; the seed's variable-step ode15s
tolerances map to the Newton tolerance, and convergence is checked by halving
the step (studies).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, replace

import numpy as np

from flexmbs.models.base import Model, ModelError

__all__ = ["SolverSettings", "solver_settings", "exudyn_settings", "solve_dynamic", "SolveError", "LINEAR_SOLVERS"]

LINEAR_SOLVERS = {"dense": "EXUdense", "sparse": "EigenSparse"}
"""``SolverSettings.linear_solver`` -> Exudyn ``LinearSolverType`` (``simulationSettings.linearSolver.solverType``)."""


class SolveError(RuntimeError):
    """The time integration failed (diverged, did not converge); one-line message."""


@dataclass(frozen=True)
class SolverSettings:
    """Choices of the time integration.

    Parameters
    ----------
    step_s
        Fixed step size.
    end_time_s
        End time (None: the scenario's end time).
    method
        ``"generalized_alpha"`` (implicit, default) or ``"rk44"`` (explicit).
    spectral_radius
        Generalized-alpha numerical damping (1 = none).
    newton_relative_tolerance, newton_absolute_tolerance
        Newton tolerances. The absolute one (residual norm per coordinate, N or
        N*m) is a floor for residuals that start at zero: the beam reference's
        axial stiffness leaves a residual noise of about 1e-7 N, so 1e-8 stalls.
    modified_newton
        Keep the Jacobian over steps (fast); ``max_modified_newton_iterations`` caps it.
    linear_solver
        ``"dense"`` (Exudyn's ``EXUdense``, default) or ``"sparse"`` (``EigenSparse``:
        pays off for large banded systems, e.g. long roller chains).
    """

    step_s: float = 2.0e-4
    end_time_s: float | None = None
    method: str = "generalized_alpha"
    spectral_radius: float = 0.9
    newton_relative_tolerance: float = 1.0e-6
    newton_absolute_tolerance: float = 1.0e-6
    modified_newton: bool = True
    max_modified_newton_iterations: int = 2
    linear_solver: str = "dense"

    def to_dict(self) -> dict:
        return asdict(self)


def solver_settings(**changes: object) -> SolverSettings:
    """The one settings factory: defaults of :class:`SolverSettings`, with changes.

    Raises
    ------
    ModelError
        For an unknown setting or an invalid value.
    """
    names = set(SolverSettings.__dataclass_fields__)
    for k in changes:
        if k not in names:
            import difflib

            close = difflib.get_close_matches(k, sorted(names), n=3)
            raise ModelError(f"unknown solver setting '{k}'" + (f"; closest: {', '.join(close)}" if close else ""))
    s = replace(SolverSettings(), **changes)  # type: ignore[arg-type]
    if not (s.step_s > 0 and math.isfinite(s.step_s)):
        raise ModelError(f"solver setting step_s = {s.step_s} must be > 0")
    if s.method not in ("generalized_alpha", "rk44"):
        raise ModelError(f"solver setting method = '{s.method}'; allowed: generalized_alpha, rk44")
    if s.linear_solver not in LINEAR_SOLVERS:
        raise ModelError(f"solver setting linear_solver = '{s.linear_solver}'; allowed: {', '.join(LINEAR_SOLVERS)}")
    if not (0.0 <= s.spectral_radius <= 1.0):
        raise ModelError(f"solver setting spectral_radius = {s.spectral_radius} must be in [0, 1]")
    return s


def exudyn_settings(settings: SolverSettings, end_time_s: float):
    """Exudyn ``SimulationSettings`` for the settings (no files, sensors in memory every step)."""
    import exudyn as exu

    n_steps = int(round(end_time_s / settings.step_s))
    if n_steps < 1:
        raise ModelError(f"end time {end_time_s} s is shorter than the step {settings.step_s} s")
    ss = exu.SimulationSettings()
    ti = ss.timeIntegration
    ti.numberOfSteps = n_steps
    ti.endTime = n_steps * settings.step_s
    ti.verboseMode = 0
    ti.newton.relativeTolerance = settings.newton_relative_tolerance
    ti.newton.absoluteTolerance = settings.newton_absolute_tolerance
    ti.newton.useModifiedNewton = settings.modified_newton
    ti.newton.maxModifiedNewtonIterations = settings.max_modified_newton_iterations
    ti.generalizedAlpha.spectralRadius = settings.spectral_radius
    ti.generalizedAlpha.computeInitialAccelerations = True
    ss.linearSolver.solverType = getattr(exu.LinearSolverType, LINEAR_SOLVERS[settings.linear_solver])
    ss.solution.file.write = False
    ss.solution.sensors.writePeriod = settings.step_s
    ss.show.computationTime = False
    ss.show.statistics = False
    return ss


def solve_dynamic(model: Model, settings: SolverSettings, end_time_s: float) -> dict:
    """Assemble (if needed) and integrate ``model``; return solver statistics.

    Raises
    ------
    SolveError
        When Exudyn reports failure or the solution is not finite.
    """
    import exudyn as exu

    mbs = model.mbs
    if not mbs.systemIsConsistent:
        mbs.Assemble()
    ss = exudyn_settings(settings, end_time_s)
    solver_type = (
        exu.DynamicSolverType.GeneralizedAlpha if settings.method == "generalized_alpha" else exu.DynamicSolverType.RK44
    )
    try:
        ok = mbs.SolveDynamic(ss, solverType=solver_type)
    except Exception as err:  # Exudyn raises a generic error on divergence
        raise SolveError(f"{model.kind}: time integration failed ({str(err).splitlines()[0] if str(err) else type(err).__name__}); try a smaller step") from None
    if ok is False:
        raise SolveError(f"{model.kind}: time integration did not converge at step {settings.step_s} s; try a smaller step")
    q = np.asarray(mbs.systemData.GetODE2Coordinates())
    if not np.all(np.isfinite(q)):
        raise SolveError(f"{model.kind}: solution is not finite (NaN/inf) at step {settings.step_s} s; try a smaller step")
    return {"steps": ss.timeIntegration.numberOfSteps, "end_time_s": ss.timeIntegration.endTime}

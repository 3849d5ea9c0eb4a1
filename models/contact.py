"""The nip contact law between plate (press) cylinder and anilox roll, written once.

DESIGN.md, "Physics decisions": the nip is ``n`` spring-dampers between the
roller axes across the print width. Spring ``i`` stands for the width share
``dy_i`` (:func:`nip_spring_positions_m`), so results do not change with ``n``.
With the overlap ``d`` of the rollers (positive when they are pressed into each
other) and its rate ``d_dot`` the compressive force pushing the rollers apart is

    F_i = dy_i * c_i(t) * (a1*d + a2*d**2 + a3*d**3 + d_c*d_dot)   for d > 0,
    F_i = 0                                                         for d <= 0,

and never pulling: ``F_i = max(F_i, 0)`` (no adhesion, so the damper cannot pull
the rollers together while they separate). ``a1`` is in N/m² per unit width,
``a2`` in N/m³, ``a3`` in N/m⁴, ``d_c`` in N·s/m²; ``c_i(t)`` in [0, 1] is the
print-image coverage under spring ``i`` at time ``t``
(:mod:`flexmbs.models.print_image`).

Exudyn realisation (:func:`nip_spring_user_function`): an
``ObjectConnectorSpringDamper`` between the two roller-axis markers with
``referenceLength = R_p + R_a`` (the distance at which the undeformed rollers
touch). Exudyn passes ``deltaL = distance - referenceLength``, so ``d = -deltaL``
and ``d_dot = -deltaL_t``, and it expects the *tension*: the function returns
``-F_i``.

**How the coverage reaches the C++ law.** The law is an Exudyn symbolic user
function (an expression tree evaluated in C++, no Python per call). The
time-varying coverage ``c_i(t)`` is carried by the connector's own ``stiffness``
parameter, which Exudyn hands to the user function as its ``stiffness``
argument: the law multiplies by it. A Python *pre-step* function
(:func:`coverage_prestep`) writes ``c_i(t)`` into every nip connector once per
time step with ``mbs.SetObjectParameter(obj, "stiffness", c_i)``. So the
connector's ``stiffness`` is **not** a stiffness here: it is the dimensionless
coverage, and the connector's ``damping`` and ``force`` parameters are unused
(keep them 0). The coverage is therefore piecewise constant over a step (taken
at the step's start time), and a static solve sees the value last written:
call :func:`set_coverage` with ``c(t0)`` before the static preload.
"""

from __future__ import annotations

import math
from typing import Callable, Sequence

import numpy as np

from flexmbs.models.base import ModelError

__all__ = [
    "nip_force_n",
    "nip_spring_user_function",
    "nip_spring_positions_m",
    "coverage_prestep",
    "set_coverage",
    "USER_FUNCTIONS",
]

USER_FUNCTIONS = ("symbolic", "python")


def nip_force_n(overlap_m, overlap_rate_m_s, coverage, width_share_m, a1, a2, a3, damping):
    """Compressive nip force of one spring (or of many: numpy broadcasting).

    Parameters
    ----------
    overlap_m
        Overlap ``d`` of the rollers [m], positive when pressed together.
    overlap_rate_m_s
        ``d_dot`` [m/s], positive while the rollers approach each other.
    coverage
        Image coverage ``c`` under the spring, in [0, 1].
    width_share_m
        Width share ``dy`` the spring stands for [m].
    a1, a2, a3
        Polynomial coefficients per unit width [N/m², N/m³, N/m⁴].
    damping
        Contact damping per unit width ``d_c`` [N·s/m²].

    Returns
    -------
    numpy.ndarray or float
        ``F >= 0`` [N], pushing the rollers apart; exactly ``0.0`` where
        ``d <= 0`` and where the law would pull.
    """
    d = np.asarray(overlap_m, dtype=float)
    dd = np.asarray(overlap_rate_m_s, dtype=float)
    f = (np.asarray(width_share_m, dtype=float) * np.asarray(coverage, dtype=float)) * (
        d * (a1 + d * (a2 + d * a3)) + damping * dd
    )
    # "+ 0.0" turns a -0.0 into +0.0, so "exactly zero" is also sign-exact.
    out = np.where(d > 0.0, np.maximum(f, 0.0), 0.0) + 0.0
    return out[()] if out.ndim == 0 else out


def _check_law_constants(a1, a2, a3, damping, width_share_m):
    vals = {"a1": a1, "a2": a2, "a3": a3, "damping": damping, "width_share_m": width_share_m}
    for name, v in vals.items():
        if not isinstance(v, (int, float, np.floating, np.integer)) or not math.isfinite(float(v)):
            raise ModelError(f"nip contact law: {name} must be a finite number, got {v!r}")
    if a1 < 0:
        raise ModelError(f"nip contact law: negative stiffness a1 = {a1} N/m² is not allowed")
    if damping < 0:
        raise ModelError(f"nip contact law: negative damping d_c = {damping} N·s/m² is not allowed")
    if width_share_m <= 0:
        raise ModelError(f"nip contact law: width share must be > 0 m, got {width_share_m}")
    return float(a1), float(a2), float(a3), float(damping), float(width_share_m)


def nip_spring_user_function(mbs, a1, a2, a3, damping, width_share_m, mode: str = "symbolic"):
    """``springForceUserFunction`` of one nip ``ObjectConnectorSpringDamper``.

    Signature (Exudyn): ``(mbs, t, itemNumber, deltaL, deltaL_t, stiffness,
    damping, force) -> tension``. With ``referenceLength = R_p + R_a`` the
    overlap is ``d = -deltaL``; the return value is ``-F`` of
    :func:`nip_force_n`, with the coverage taken from the connector's
    ``stiffness`` argument (see the module docstring: the pre-step function
    :func:`coverage_prestep` keeps it equal to ``c_i(t)``). The connector's own
    ``damping`` and ``force`` arguments are ignored: ``damping`` of this function
    is the law's ``d_c``.

    Parameters
    ----------
    mbs
        The MainSystem (needed to record the symbolic function).
    a1, a2, a3, damping
        The law's constants per unit width (N/m², N/m³, N/m⁴, N·s/m²).
    width_share_m
        The width share ``dy_i`` of this spring [m].
    mode
        ``"symbolic"`` (default): recorded once as an Exudyn symbolic user
        function, evaluated in C++ (``.Evaluate(mbs, t, 0, deltaL, deltaL_t,
        stiffness, damping, force)`` reproduces :func:`nip_force_n`; keep the
        returned object alive while the system exists). ``"python"``: a plain
        Python callable with the same law (for checks; slower).
    """
    a1, a2, a3, dc, share = _check_law_constants(a1, a2, a3, damping, width_share_m)
    if mode == "python":

        def user_function(mbs, t, itemNumber, deltaL, deltaL_t, stiffness, damping, force):  # noqa: N803
            d = -deltaL
            if d <= 0.0:
                return 0.0
            f = (share * stiffness) * (d * (a1 + d * (a2 + d * a3)) + dc * (-deltaL_t))
            return min(-f, 0.0) + 0.0

        return user_function
    if mode != "symbolic":
        raise ModelError(f"user_functions='{mode}' is not allowed; allowed: {', '.join(USER_FUNCTIONS)}")
    if mbs is None:
        raise ModelError("a symbolic nip user function needs the MainSystem (mbs)")
    import exudyn as exu
    from exudyn.advancedUtilities import CreateSymbolicUserFunction

    esym = exu.symbolic
    zero = esym.Real(0.0)

    def symbolic_law(mbs, t, itemNumber, deltaL, deltaL_t, stiffness, damping, force):  # noqa: N803
        d = -deltaL
        f = (share * stiffness) * (d * (a1 + d * (a2 + d * a3)) + dc * (-deltaL_t))  # Horner form
        # tension = -F; min(-F, 0) forbids pulling; the branch gives an exact 0 while separated
        return esym.IfThenElse(d > 0.0, esym.min(-f, zero), zero)

    return CreateSymbolicUserFunction(mbs, symbolic_law, "springForceUserFunction",
                                      itemTypeName="ObjectConnectorSpringDamper")


def nip_spring_positions_m(print_width_m: float, n_springs: int) -> tuple[np.ndarray, np.ndarray]:
    """Centres ``y_i`` and width shares ``dy_i`` of ``n`` nip springs.

    The print width is split into ``n`` equal shares; ``y`` is measured from the
    centre of the print width (``-W/2 <= y <= W/2``), which is centred on the
    roller body (REFERENCE.md). ``sum(dy_i) == print_width_m``.
    """
    w = float(print_width_m)
    if not math.isfinite(w) or w <= 0:
        raise ModelError(f"print width must be a positive length in m, got {print_width_m!r}")
    if isinstance(n_springs, bool) or not isinstance(n_springs, (int, np.integer)) or n_springs < 1:
        raise ModelError(f"number of nip springs must be an integer >= 1, got {n_springs!r}")
    share = w / int(n_springs)
    edges = -0.5 * w + share * np.arange(int(n_springs) + 1)
    centres = 0.5 * (edges[:-1] + edges[1:])
    return centres, np.full(int(n_springs), share)


def set_coverage(mbs, spring_objects: Sequence[int], coverage) -> None:
    """Write coverages ``c_i`` into the nip connectors' ``stiffness`` parameter (e.g. before a static solve)."""
    c = np.asarray(coverage, dtype=float).reshape(-1)
    if c.size != len(spring_objects):
        raise ModelError(f"coverage has {c.size} values for {len(spring_objects)} nip springs")
    if not np.all(np.isfinite(c)) or np.any(c < 0) or np.any(c > 1):
        raise ModelError("coverage values must be finite and in [0, 1]")
    for obj, ci in zip(spring_objects, c):
        mbs.SetObjectParameter(obj, "stiffness", float(ci))


def coverage_prestep(mbs, spring_objects: Sequence[int], coverage_fn: Callable[[float], np.ndarray]):
    """A ``PreStepUserFunction`` that keeps the nip connectors' coverage equal to ``coverage_fn(t)``.

    Once per step (Exudyn calls it with the step's start time) it evaluates
    ``coverage_fn(t) -> array(n_springs)`` and writes the values that changed
    since the last call into the connectors' ``stiffness`` parameter (the
    coverage channel of :func:`nip_spring_user_function`). Register it with
    ``mbs.SetPreStepUserFunction(f)``; it returns ``True`` (continue).
    If ``coverage_fn`` has a ``row_index(t)`` method (the table of
    :func:`flexmbs.models.print_image.coverage_function`), nothing is written
    while the nip stays in the same image row. The change detection assumes that
    nothing else writes these parameters during a run; when the time goes back
    (a new run), everything is written again.
    """
    objs = [int(o) for o in spring_objects]
    n = len(objs)
    if n == 0:
        raise ModelError("coverage_prestep needs at least one nip spring")
    last = [None] * n
    state = {"row": None, "t": -math.inf}
    row_index = getattr(coverage_fn, "row_index", None)
    set_param = mbs.SetObjectParameter

    def prestep(mbs_, t):
        if t < state["t"]:  # a new run started: forget what was written
            last[:] = [None] * n
            state["row"] = None
        state["t"] = t
        if row_index is not None:
            row = row_index(t)
            if row == state["row"]:
                return True
            state["row"] = row
        c = coverage_fn(t)
        if len(c) != n:
            raise ModelError(f"coverage function gave {len(c)} values for {n} nip springs")
        for i in range(n):
            ci = float(c[i])
            if ci != last[i]:
                set_param(objs[i], "stiffness", ci)
                last[i] = ci
        return True

    return prestep

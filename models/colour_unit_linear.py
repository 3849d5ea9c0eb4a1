"""Linearised colour unit: the two roller chains as one constant-matrix superelement, the nip stays nonlinear.

Why. The rollers vibrate at µm amplitude in a non-rotating frame: the rigid-body
chain (:func:`flexmbs.models.colour_unit.build_colour_unit`) pays for a
geometric nonlinearity that is not there (EXUDYN_NOTES, "Where the time
goes"). The nonlinearity is in the nip (contact opens and closes); it is kept
exact here. Validated against the chain in ``tests/models/test_colour_unit_linear.py``.

Formulation
-----------
1. Build the unit *without contact* (both chains on their bearings) and take
   its ``M, K, D`` at rest (:func:`flexmbs.models.linearize.linearized_matrices`;
   the chain is linear to first order about the undeformed state: ``M`` is
   diagonal, ``K`` and ``D`` banded).
2. Nip ``i`` at ``y_i``: the separation of the roller axes along the line of
   centres, to first order, is ``s_i = g_i . q`` with
   ``g_i = point_vector(anilox, y_i, x) - point_vector(press, y_i, x)``; the
   overlap is ``d_i = infeed - s_i`` (``d_i = infeed`` at ``q = 0``).
3. ``coupled_only=True`` (default) keeps only the chain coordinates coupled
   (through nonzero entries of ``M, K, D``) to the nip and to the excitation:
   for a straight roller at rest these are the x translations and z rotations
   (bending in the nip plane) of both rollers, 24 of 72 coordinates at
   ``N = 4``. The others carry no load and start at rest, so they stay exactly
   zero (their accelerations are zero in the outputs, where the chain shows
   second-order crosstalk).
4. New coordinates ``p = T q``: the first ``n_springs`` are the separations
   ``s_i``, the others are the chain coordinates left when one *pivot*
   coordinate per nip is taken out (the anilox segment's x translation or z
   rotation, chosen by column-pivoted QR of ``G``). ``q = S p`` with
   ``S = T^-1`` stays sparse; so do ``M' = S^T M S``, ``K' = S^T K S``,
   ``D' = S^T D S`` (symmetric).
5. One ``ObjectGenericODE2`` (sparse matrices) on one ``NodeGenericODE2``
   carries ``M', K', D'``; each nip law is an
   ``ObjectConnectorCoordinateSpringDamper`` between a ground coordinate and
   ``s_i`` with ``offset = infeed``: Exudyn passes ``displacement = s_i``, the
   law takes ``d = offset - displacement``, ``d_dot = -velocity`` and returns
   ``-F_i`` (the connector force ``f`` acts as ``-f`` on ``s_i``: the rollers
   are pushed apart by ``F_i``), the same law as
   :func:`flexmbs.models.contact.nip_force_n`.

Coverage channel
----------------
``coverage_channel="stiffness"``: as :mod:`flexmbs.models.contact`, the law
multiplies by the connector's ``stiffness`` parameter, written by
:func:`~flexmbs.models.contact.set_coverage` and, per step, by
:func:`~flexmbs.models.contact.coverage_prestep` (``mbs.SetObjectParameter``,
about 1.3 µs per changed value). ``"variable"`` (default): the law multiplies
by a named symbolic variable per spring (``esym.Real``), which the pre-step
function :func:`coverage_variable_prestep` sets with ``SetValue`` (about
0.3 µs); the connector's ``stiffness`` is then unused. Both take the coverage
the same way (the value of ``coverage_fn(t)`` at the time Exudyn passes to the
pre-step function, kept over the step), so the results are identical; use
``model.handles["set_coverage"](c)`` (what :func:`flexmbs.app.colour_unit.prepare`
calls) to set it by hand.

What differs from the chain
---------------------------
* Kinematics are linear: the nip is measured along x only (the chain's
  distance-based spring also sees y/z offsets, to second order: about 1e-11 m)
  and its force keeps the x direction (the chain's tilts with the line of
  centres: a geometric stiffness ``F/L`` of a few hundred N/m against bearings
  of 3e7 N/m). Accelerations are ``point_vector . q''`` (the chain's sensor
  also has centripetal terms).
* ``handles["rollers"]`` are :class:`LinearRoller` views, not
  :class:`~flexmbs.models.roller_chain.RollerChain` s: geometry (``name``,
  ``radius_m``, ``body_y_range_m``, ``print_y_range_m``, ``bearing_y_m``) and
  ``point_vector(mbs, y, direction)`` in the coordinates ``p`` (so the linear
  analysis of :mod:`flexmbs.app.colour_unit` runs on this model; with
  ``coupled_only`` only in the nip plane), but no ``marker_at`` / ``sensor_at``
  (there are no bodies). ``handles["chain_model"]`` is the contact-free chain
  the matrices came from, ``handles["transformation"]`` is ``S``
  (``q[kept] = S p``), ``handles["kept_coordinates"]`` the kept chain coordinates.
* Excitations: ``image``, and ``hammer``, ``pair`` and ``runout`` as
  generalised forces ``S^T b F(t)`` (``LoadCoordinate`` s with a symbolic time
  law). The hammer handle has no force sensor, so
  :func:`flexmbs.app.hammer.simulate_hammer_test` needs the chain.
* At most two nip springs may lie on one pair of rigid segments (the separation
  of a rigid pair is affine in ``y``): with the default 8 springs
  ``n_segments >= 4``; otherwise :class:`ModelError`.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field
from typing import Any, Callable, Sequence

import numpy as np
import scipy.linalg
import scipy.sparse as sp

from flexmbs.models.base import Model, ModelError
from flexmbs.models.parameters import ParameterSet

__all__ = [
    "build_colour_unit_linear",
    "LinearRoller",
    "nip_coordinate_user_function",
    "coverage_variable_prestep",
    "linear_unit_matrices",
    "COVERAGE_CHANNELS",
]

COVERAGE_CHANNELS = ("variable", "stiffness")
_DIRS = ("x", "y", "z")
_RANK_RTOL = 1e-8


@dataclass
class LinearRoller:
    """A roller of the linearised unit: geometry, and point vectors in the coordinates ``p``.

    ``point_vector(mbs, y, direction) @ p`` is the displacement of the axis
    point ``y`` (global) along ``direction`` to first order, as
    :meth:`RollerChain.point_vector` is for the chain's ``q``; components on
    chain coordinates that the model dropped (``coupled_only``) are left out
    (those coordinates are identically zero in the model).
    """

    name: str
    chain: Any = field(repr=False)
    chain_mbs: Any = field(repr=False)
    transformation: Any = field(repr=False)
    kept: np.ndarray = field(repr=False)

    def __post_init__(self) -> None:
        self.transformation_dense = np.asarray(self.transformation.toarray() if sp.issparse(self.transformation)
                                               else self.transformation, dtype=float)

    @property
    def radius_m(self) -> float:
        return float(self.chain.radius_m)

    @property
    def body_y_range_m(self) -> tuple[float, float]:
        return self.chain.body_y_range_m

    @property
    def print_y_range_m(self) -> tuple[float, float]:
        return self.chain.print_y_range_m

    @property
    def bearing_y_m(self) -> tuple[float, float]:
        return self.chain.bearing_y_m

    @property
    def mass_kg(self) -> float:
        return self.chain.mass_kg

    def chain_point_vector(self, y_m: float, direction: str) -> np.ndarray:
        """The point vector in the full chain coordinates ``q`` (:meth:`RollerChain.point_vector`)."""
        return self.chain.point_vector(self.chain_mbs, y_m, direction)

    def point_vectors(self, y_m: Sequence[float]) -> np.ndarray:
        """(len(y_m), 3, n_p): the point vectors of the axis points ``y_m`` in x, y, z, coordinates ``p``."""
        return _chain_point_vectors(self.chain, self.chain_mbs, y_m)[:, :, self.kept] @ self.transformation_dense

    def point_vector(self, mbs: Any, y_m: float, direction: str) -> np.ndarray:  # noqa: ARG002 - RollerChain signature
        """Linear map from the coordinates ``p`` of the linearised unit to the displacement of axis point ``y_m``."""
        return self.chain_point_vector(y_m, direction)[self.kept] @ self.transformation_dense


def _chain_point_vectors(chain: Any, chain_mbs: Any, y_m: Sequence[float]) -> np.ndarray:
    """(len(y_m), 3, n_q): ``RollerChain.point_vector`` in x, y, z for a chain *at rest*.

    The contact-free chain model is never solved, so its rotations stay zero, where
    the point vector reduces to ``[I, -skew(r)]`` on the node of the body
    containing the point; computed that way, without per-point Exudyn queries
    (equal to ``chain.point_vector``; see the tests).
    """
    n_q = int(chain_mbs.systemData.ODE2Size())
    out = np.zeros((len(y_m), 3, n_q))
    for j, y in enumerate(y_m):
        i, local = chain.local_position(float(y))
        start = int(chain_mbs.GetNodeODE2Index(chain.nodes[i]))
        r = np.asarray(local, dtype=float)
        out[j, :, start:start + 3] = np.eye(3)
        out[j, :, start + 3:start + 6] = -np.array([[0.0, -r[2], r[1]], [r[2], 0.0, -r[0]], [-r[1], r[0], 0.0]])
    return out


def _law_body(esym, share, a1, a2, a3, dc, coverage, d, d_dot):
    f = (share * coverage) * (d * (a1 + d * (a2 + d * a3)) + dc * d_dot)  # Horner form
    zero = esym.Real(0.0)
    # -F is the connector force; min(-F, 0) forbids pulling; the branch gives an exact 0 while separated
    return esym.IfThenElse(d > 0.0, esym.min(-f, zero), zero)


def nip_coordinate_user_function(mbs, a1, a2, a3, damping, width_share_m, mode: str = "symbolic", coverage=None):
    """``springForceUserFunction`` of one nip ``ObjectConnectorCoordinateSpringDamper`` (module docstring).

    Signature (Exudyn): ``(mbs, t, itemNumber, displacement, velocity,
    stiffness, damping, offset) -> force``; ``displacement`` is the separation
    ``s_i``, ``offset`` the infeed. Returns ``-F`` of
    :func:`flexmbs.models.contact.nip_force_n` with ``d = offset - displacement``,
    ``d_dot = -velocity`` and the coverage from ``stiffness`` (``coverage=None``)
    or from the named symbolic variable ``coverage`` (an ``esym.Real``; symbolic
    mode only; keep it alive).
    """
    from flexmbs.models.contact import USER_FUNCTIONS, _check_law_constants

    a1, a2, a3, dc, share = _check_law_constants(a1, a2, a3, damping, width_share_m)
    if mode == "python":
        if coverage is not None:
            raise ModelError("a coverage variable needs user_functions='symbolic'")

        def user_function(mbs, t, itemNumber, displacement, velocity, stiffness, damping, offset):  # noqa: N803
            d = offset - displacement
            if d <= 0.0:
                return 0.0
            f = (share * stiffness) * (d * (a1 + d * (a2 + d * a3)) + dc * (-velocity))
            return min(-f, 0.0) + 0.0

        return user_function
    if mode != "symbolic":
        raise ModelError(f"user_functions='{mode}' is not allowed; allowed: {', '.join(USER_FUNCTIONS)}")
    import exudyn as exu
    from exudyn.advancedUtilities import CreateSymbolicUserFunction

    esym = exu.symbolic

    def symbolic_law(mbs, t, itemNumber, displacement, velocity, stiffness, damping, offset):  # noqa: N803
        c = stiffness if coverage is None else coverage
        return _law_body(esym, share, a1, a2, a3, dc, c, offset - displacement, -velocity)

    return CreateSymbolicUserFunction(mbs, symbolic_law, "springForceUserFunction",
                                      itemTypeName="ObjectConnectorCoordinateSpringDamper")


def coverage_variable_prestep(variables: Sequence[Any], coverage_fn: Callable[[float], np.ndarray]):
    """A ``PreStepUserFunction`` keeping named symbolic variables equal to ``coverage_fn(t)``.

    Same timing as :func:`flexmbs.models.contact.coverage_prestep` (the value at
    the time Exudyn passes, written once per step, only when it changed; all
    again when the time goes back), but the channel is ``variable.SetValue``.
    For a :class:`flexmbs.models.print_image.CoverageFunction` the image row is
    computed inline with the same floating-point operations as its
    ``row_index`` (asserted by the tests), and nothing is done while the row stays.
    """
    from flexmbs.models.print_image import CoverageFunction

    setters = [v.SetValue for v in variables]
    n = len(setters)
    if n == 0:
        raise ModelError("coverage_variable_prestep needs at least one variable")
    last = [None] * n
    state = {"row": -1, "t": -math.inf}
    if isinstance(coverage_fn, CoverageFunction):
        rows = [[float(v) for v in r] for r in coverage_fn.table]
        if rows and len(rows[0]) != n:
            raise ModelError(f"coverage function gives {len(rows[0])} values for {n} nip springs")
        v_, t0_, u_, ds_, n_rows = (coverage_fn.speed_m_per_s, coverage_fn.t0_s, coverage_fn._u, coverage_fn._ds,
                                    coverage_fn._n_rows)
        last_row = n_rows - 1

        def prestep(mbs_, t):
            if t < state["t"]:
                last[:] = [None] * n
                state["row"] = -1
            state["t"] = t
            k = int(((v_ * (t - t0_)) % u_) / ds_)  # = CoverageFunction.row_index(t)
            if k > last_row:
                k = last_row
            if k == state["row"]:
                return True
            state["row"] = k
            row = rows[k]
            for i in range(n):
                ci = row[i]
                if ci != last[i]:
                    setters[i](ci)
                    last[i] = ci
            return True

        return prestep

    def prestep_generic(mbs_, t):
        if t < state["t"]:
            last[:] = [None] * n
        state["t"] = t
        c = coverage_fn(t)
        if len(c) != n:
            raise ModelError(f"coverage function gave {len(c)} values for {n} nip springs")
        for i in range(n):
            ci = float(c[i])
            if ci != last[i]:
                setters[i](ci)
                last[i] = ci
        return True

    return prestep_generic


def _pivots(g: np.ndarray, candidates: np.ndarray) -> np.ndarray | None:
    """``g.shape[0]`` columns of ``g`` among ``candidates`` that make a non-singular square block, or None."""
    n = g.shape[0]
    if candidates.size < n:
        return None
    _, r, perm = scipy.linalg.qr(g[:, candidates], mode="economic", pivoting=True)
    d = np.abs(np.diag(r))
    if d.size < n or d[n - 1] <= _RANK_RTOL * d[0]:
        return None
    return np.sort(candidates[perm[:n]])


def linear_unit_matrices(m, k, d, g: np.ndarray, preferred_pivots: np.ndarray | None = None):
    """Coordinates ``p = T q`` whose first entries are ``g @ q``; returns ``(S, M', K', D', pivots)``.

    ``S = T^-1`` (``q = S p``) and ``X' = S^T X S`` as scipy CSR matrices.
    ``preferred_pivots``: coordinates tried first as those replaced by the
    ``g`` rows (all coordinates if that fails).

    Raises
    ------
    ModelError
        When the rows of ``g`` are dependent (more nip springs on one rigid
        segment pair than it has independent separations).
    """
    n_s, n = g.shape
    piv = None
    if preferred_pivots is not None:
        piv = _pivots(g, np.asarray(preferred_pivots, dtype=int))
    if piv is None:
        piv = _pivots(g, np.arange(n))
    if piv is None:
        raise ModelError(f"linearised colour unit: the {n_s} nip separations are not independent "
                         "(more than two nip springs on one pair of rigid segments); use more segments or fewer nip springs")
    rest = np.setdiff1d(np.arange(n), piv)
    a_inv = np.linalg.inv(g[:, piv])
    s = np.zeros((n, n))
    s[rest, n_s + np.arange(rest.size)] = 1.0
    s[np.ix_(piv, np.arange(n_s))] = a_inv
    s[np.ix_(piv, n_s + np.arange(rest.size))] = -a_inv @ g[:, rest]
    out = []
    for x in (m, k, d):
        xs = s.T @ np.asarray(x) @ s  # small and dense: cheaper than sparse products at these sizes
        out.append(sp.csr_matrix(0.5 * (xs + xs.T)))
    return (sp.csr_matrix(s), *out, piv)


def _coupled_coordinates(m, k, d, seeds: np.ndarray) -> np.ndarray:
    """Coordinates reachable from ``seeds`` through nonzero entries of ``M, K, D`` (sorted)."""
    graph = sp.csr_matrix((np.abs(m) + np.abs(k) + np.abs(d)) > 0.0)
    seen = np.zeros(graph.shape[0], dtype=bool)
    todo = deque(int(i) for i in seeds)
    seen[list(todo)] = True
    while todo:
        i = todo.popleft()
        for j in graph.indices[graph.indptr[i]:graph.indptr[i + 1]]:
            if not seen[j]:
                seen[j] = True
                todo.append(int(j))
    return np.flatnonzero(seen)


def _time_law_load(mbs, node: int, coordinate: int, factor: float, law) -> tuple[int, Any]:
    """A ``LoadCoordinate`` on ``node``'s ``coordinate`` equal to ``factor * law(t)`` (symbolic)."""
    import exudyn.itemInterface as eii
    from exudyn.advancedUtilities import CreateSymbolicUserFunction

    marker = mbs.AddMarker(eii.MarkerNodeCoordinate(nodeNumber=node, coordinate=int(coordinate)))
    load = mbs.AddLoad(eii.LoadCoordinate(markerNumber=marker, load=0.0))
    f = float(factor)

    def user(mbs, t, load):  # noqa: ARG001 - Exudyn's interface
        return f * law(t)

    sf = CreateSymbolicUserFunction(mbs, user, "loadUserFunction", load)
    mbs.SetLoadParameter(load, "loadUserFunction", sf)
    return int(load), sf


def build_colour_unit_linear(
    press: ParameterSet,
    anilox: ParameterSet,
    unit: ParameterSet,
    n_segments: int = 4,
    excitation: Any = None,
    sensor_y_m: tuple[float, ...] | None = None,
    user_functions: str = "symbolic",
    *,
    coupled_only: bool = True,
    coverage_channel: str = "variable",
) -> Model:
    """Build the linearised colour unit (module docstring); same outputs as :func:`build_colour_unit`.

    Parameters
    ----------
    press, anilox, unit
        Parameter sets as for :func:`flexmbs.models.colour_unit.build_colour_unit`.
    n_segments
        Body segments per roller of the underlying chain (journal bodies on).
    excitation
        :class:`~flexmbs.models.colour_unit.Excitation`: ``none``, ``image``,
        ``hammer``, ``pair`` or ``runout``.
    sensor_y_m
        Accelerometer positions (default: 9 equally spaced over the body).
    user_functions
        ``"symbolic"`` (C++) or ``"python"`` for the nip law (``"python"``
        implies ``coverage_channel="stiffness"``).
    coupled_only
        Keep only the chain coordinates coupled to the nip and the excitation
        (module docstring, item 3); False keeps all (e.g. for z modes).
    coverage_channel
        ``"variable"`` (default) or ``"stiffness"`` (module docstring).

    Returns
    -------
    Model
        kind ``"colour_unit_linear"``; ``read_outputs`` gives ``time_s``,
        ``nip_force_n`` (n, n_springs; compressive, >= 0), ``nip_overlap_m``
        and ``acc_{roller}_m_s2`` (n, n_sensors, 3). Handles: ``nip_springs``,
        ``nip_y_m``, ``nip_width_share_m``, ``sensor_y_m``, ``rollers``
        ({name: :class:`LinearRoller`}), ``set_coverage`` (callable),
        ``node``, ``superelement``, ``transformation``, ``kept_coordinates``,
        ``chain_model``, ``nip_infeed_m``. Sensors ``nip_force_{i}``
        (connector force, tension positive), ``coordinates`` and
        ``accelerations`` (of ``p``).
    """
    import exudyn as exu
    import exudyn.itemInterface as eii

    from flexmbs.models.colour_unit import Excitation, build_colour_unit
    from flexmbs.models.contact import coverage_prestep, nip_spring_positions_m, set_coverage
    from flexmbs.models.linearize import linearized_matrices

    exc = excitation or Excitation()
    n_springs = int(round(float(unit["nip_spring_count"])))
    if n_springs < 1 or abs(n_springs - float(unit["nip_spring_count"])) > 1e-9:
        raise ModelError(f"{unit.origin}: nip_spring_count = {unit['nip_spring_count']} must be a whole number >= 1")
    if user_functions not in ("symbolic", "python"):
        raise ModelError(f"user_functions='{user_functions}' is not allowed; allowed: symbolic, python")
    if coverage_channel not in COVERAGE_CHANNELS:
        raise ModelError(f"coverage_channel='{coverage_channel}' is not allowed; allowed: {', '.join(COVERAGE_CHANNELS)}")
    if user_functions == "python":
        coverage_channel = "stiffness"

    # 1. the contact-free chain and its matrices
    chain_model = build_colour_unit(press, anilox, unit, n_segments=n_segments, contact=False, installed=True,
                                    sensor_y_m=(0.0,))
    cmbs = chain_model.mbs
    cmbs.Assemble()
    m, k, d = linearized_matrices(chain_model)
    chains = chain_model.handles["rollers"]
    infeed = float(unit["nip_infeed_m"])
    y_c, dy = nip_spring_positions_m(float(unit["print_width_m"]), n_springs)

    # 2. nip separations; the excitation's point vector
    g = _chain_point_vectors(chains["anilox"], cmbs, y_c)[:, 0, :] - _chain_point_vectors(chains["press"], cmbs, y_c)[:, 0, :]
    b_q = None
    if exc.kind == "hammer":
        if exc.roller not in chains:
            raise ModelError(f"hammer on '{exc.roller}', which is not built")
        dvec = np.asarray(exc.direction, dtype=float)
        if dvec.shape != (3,) or not np.isfinite(dvec).all() or np.linalg.norm(dvec) == 0.0:
            raise ModelError(f"hammer direction {tuple(exc.direction)} must be a non-zero 3-vector")
        dvec = dvec / np.linalg.norm(dvec)
        b_q = sum(dvec[j] * chains[exc.roller].point_vector(cmbs, exc.y_m, e) for j, e in enumerate(_DIRS))
    elif exc.kind in ("pair", "runout"):
        b_q = chains["anilox"].point_vector(cmbs, 0.0, "x") - chains["press"].point_vector(cmbs, 0.0, "x")

    # 3. the coupled coordinates
    n_full = m.shape[0]
    if coupled_only:
        seeds = np.flatnonzero(np.any(g != 0.0, axis=0) | (np.zeros(n_full, bool) if b_q is None else b_q != 0.0))
        kept = _coupled_coordinates(m, k, d, seeds)
    else:
        kept = np.arange(n_full)
    kk = np.ix_(kept, kept)
    anilox_coords = np.concatenate([int(cmbs.GetNodeODE2Index(nd)) + np.arange(6) for nd in chains["anilox"].nodes])
    preferred = np.flatnonzero(np.isin(kept, anilox_coords))

    # 4. the transformation
    s_mat, m_p, k_p, d_p, piv = linear_unit_matrices(m[kk], k[kk], d[kk], g[:, kept], preferred)
    n = kept.size

    # 5. the superelement and the nip springs
    sc = exu.SystemContainer()
    mbs = sc.AddSystem()
    ground = mbs.AddObject(eii.ObjectGround(visualization=eii.VObjectGround(show=False)))
    node = mbs.AddNode(eii.NodeGenericODE2(referenceCoordinates=[0.0] * n, initialCoordinates=[0.0] * n,
                                           initialCoordinates_t=[0.0] * n, numberOfODE2Coordinates=n))

    def container(x):
        mc = exu.MatrixContainer()
        mc.SetWithSparseMatrix(x, useDenseMatrix=False)
        return mc

    superelement = mbs.AddObject(eii.ObjectGenericODE2(nodeNumbers=[node], massMatrix=container(m_p),
                                                       stiffnessMatrix=container(k_p), dampingMatrix=container(d_p),
                                                       visualization=eii.VObjectGenericODE2(show=False)))
    ground_node = mbs.AddNode(eii.NodePointGround(visualization=eii.VNodePointGround(show=False)))
    m_ground = mbs.AddMarker(eii.MarkerNodeCoordinate(nodeNumber=ground_node, coordinate=0))
    a1, a2, a3 = (float(unit[f"nip_a{j}_n_per_m{j + 1}"]) for j in (1, 2, 3))
    dc = float(unit["nip_damping_n_s_per_m2"])
    keep_alive: list[Any] = []
    nip_objects: list[int] = []
    sensors: dict[str, int] = {}
    variables: list[Any] = []
    laws: dict[float, Any] = {}
    for i, share in enumerate(dy):
        if coverage_channel == "variable":
            var = exu.symbolic.Real(f"coverage_{i}", 1.0)
            variables.append(var)
            law = nip_coordinate_user_function(mbs, a1, a2, a3, dc, float(share), mode=user_functions, coverage=var)
        else:  # one recorded law per distinct width share (all equal by default)
            key = round(float(share), 15)
            if key not in laws:
                laws[key] = nip_coordinate_user_function(mbs, a1, a2, a3, dc, float(share), mode=user_functions)
            law = laws[key]
        keep_alive.append(law)
        m_s = mbs.AddMarker(eii.MarkerNodeCoordinate(nodeNumber=node, coordinate=i))
        obj = mbs.AddObject(eii.ObjectConnectorCoordinateSpringDamper(
            markerNumbers=[m_ground, m_s], stiffness=1.0, damping=0.0, offset=infeed,
            springForceUserFunction=law, visualization=eii.VObjectConnectorCoordinateSpringDamper(show=False)))
        nip_objects.append(int(obj))
        sensors[f"nip_force_{i}"] = mbs.AddSensor(eii.SensorObject(objectNumber=obj, storeInternal=True, writeToFile=False,
                                                                  outputVariableType=exu.OutputVariableType.Force))
    keep_alive.extend(variables)
    sensors["coordinates"] = mbs.AddSensor(eii.SensorNode(nodeNumber=node, storeInternal=True, writeToFile=False,
                                                          outputVariableType=exu.OutputVariableType.Coordinates))
    sensors["accelerations"] = mbs.AddSensor(eii.SensorNode(nodeNumber=node, storeInternal=True, writeToFile=False,
                                                            outputVariableType=exu.OutputVariableType.Coordinates_tt))

    if coverage_channel == "variable":
        def set_cov(c) -> None:
            cc = np.asarray(c, dtype=float).reshape(-1)
            if cc.size != n_springs:
                raise ModelError(f"coverage has {cc.size} values for {n_springs} nip springs")
            if not np.all(np.isfinite(cc)) or np.any(cc < 0) or np.any(cc > 1):
                raise ModelError("coverage values must be finite and in [0, 1]")
            for var, ci in zip(variables, cc):
                var.SetValue(float(ci))
    else:
        def set_cov(c) -> None:
            set_coverage(mbs, nip_objects, c)

    rollers = {r: LinearRoller(r, ch, cmbs, s_mat, kept) for r, ch in chains.items()}
    if sensor_y_m is None:
        y0, y1 = chains["press"].body_y_range_m
        sensor_y_m = tuple(float(v) for v in np.linspace(y0, y1, 9))
    sensor_maps = {r: lr.point_vectors(sensor_y_m).reshape(3 * len(sensor_y_m), n) for r, lr in rollers.items()}

    handles: dict[str, Any] = {
        "rollers": rollers, "ground": ground, "node": int(node), "superelement": int(superelement),
        "nip_springs": nip_objects, "nip_y_m": np.asarray(y_c), "nip_width_share_m": np.asarray(dy),
        "sensor_y_m": tuple(sensor_y_m), "set_coverage": set_cov, "coverage_channel": coverage_channel,
        "coverage_variables": variables, "transformation": s_mat, "kept_coordinates": kept,
        "pivot_coordinates": kept[piv], "chain_model": chain_model, "nip_infeed_m": infeed, "sensor_maps": sensor_maps,
        "contact_radius_press_m": chain_model.handles["contact_radius_press_m"],
        "radius_anilox_m": chain_model.handles["radius_anilox_m"], "x_anilox_m": chain_model.handles["x_anilox_m"],
    }

    # Excitation: generalised forces S^T b F(t) on the coordinates p.
    esym = exu.symbolic
    zero = esym.Real(0.0)

    def generalised(law) -> list[int]:
        f_p = b_q[kept] @ rollers["press"].transformation_dense
        scale = float(np.abs(f_p).max())
        loads = []
        for j in np.flatnonzero(np.abs(f_p) > 1e-14 * scale):
            ld, sf = _time_law_load(mbs, node, int(j), float(f_p[j]), law)
            keep_alive.append(sf)
            loads.append(ld)
        return loads

    def half_sine(f0: float, tdur: float, ts: float):
        def pulse(t):
            tau = (t - ts) / tdur
            return esym.IfThenElse(tau < 0.0, zero, esym.IfThenElse(tau > 1.0, zero, f0 * esym.sin(math.pi * tau)))
        return pulse

    if exc.kind in ("hammer", "pair"):
        handles[f"{exc.kind}_loads"] = generalised(half_sine(float(unit["hammer_peak_force_n"]),
                                                             float(unit["hammer_duration_s"]), float(exc.t0_s)))
    elif exc.kind == "runout":
        v = float(unit["print_speed_m_per_min"]) / 60.0
        w = 2.0 * math.pi * v / float(unit["plate_repeat_m"])
        amp = float(unit["nip_a1_n_per_m2"]) * float(unit["print_width_m"]) * float(unit["runout_amplitude_m"])
        handles["runout_loads"] = generalised(lambda t: amp * esym.sin(w * t))
    elif exc.kind == "image":
        if coverage_channel == "variable":
            mbs.SetPreStepUserFunction(coverage_variable_prestep(variables, exc.coverage))
        else:
            mbs.SetPreStepUserFunction(coverage_prestep(mbs, nip_objects, exc.coverage))
    handles["keep_alive"] = keep_alive

    info = {"n_segments": n_segments, "n_nip_springs": n_springs, "n_coordinates": n, "n_chain_coordinates": n_full,
            "nnz_mass": int(m_p.nnz), "nnz_stiffness": int(k_p.nnz), "nnz_damping": int(d_p.nnz), "excitation": exc.kind,
            "formulation": "linearised", "coverage_channel": coverage_channel, "coupled_only": coupled_only}
    return Model(
        kind="colour_unit_linear",
        params=unit,
        options={"n_segments": n_segments, "excitation": exc.kind, "user_functions": user_functions,
                 "formulation": "linearised", "coupled_only": coupled_only, "coverage_channel": coverage_channel},
        system_container=sc,
        mbs=mbs,
        sensors=sensors,
        handles=handles,
        read_outputs=_read_outputs,
        info=info,
    )


def _read_outputs(model: Model) -> dict[str, np.ndarray]:
    """time_s, nip_force_n (n, n_springs; compressive, >= 0), nip_overlap_m, acc_{roller}_m_s2 (n, n_sensors, 3)."""
    h = model.handles
    n_s = len(h["nip_springs"])
    coords = model.sensor_data("coordinates")
    out: dict[str, np.ndarray] = {"time_s": coords[:, 0]}
    forces = np.column_stack([model.sensor_data(f"nip_force_{i}")[:, 1] for i in range(n_s)])
    out["nip_force_n"] = np.maximum(-forces, 0.0) * (forces <= 0.0)
    out["nip_overlap_m"] = h["nip_infeed_m"] - coords[:, 1:1 + n_s]
    acc = model.sensor_data("accelerations")[:, 1:]
    n_y = len(h["sensor_y_m"])
    for r, a_map in h["sensor_maps"].items():
        out[f"acc_{r}_m_s2"] = (acc @ a_map.T).reshape(acc.shape[0], n_y, 3)
    return out

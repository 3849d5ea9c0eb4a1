"""A stepped roller as a discrete rigid-body chain (DMBS), seed 000.

Structure (``n_segments = N`` body segments, ``journal_bodies=True``)::

    journal body(s) | segment 1 | segment 2 | ... | segment N | journal body(s)
                    ^ shoulder                                ^ shoulder

* The **body** (tube plus both 40 mm solid end plugs) between the shoulders is
  cut into ``N`` segments of equal length; the first and last segment ends sit
  on the shoulders. The end plugs lie *inboard* of the shoulders (the body
  length includes them, REFERENCE.md), so each plug belongs whole to the end
  segment it lies in (a plug longer than a segment is shared by slicing: every
  body carries exactly the material between its bounds).
* Each **journal** (outboard of its shoulder) is ``journal_segments`` rigid
  bodies of equal length (``"auto"``: ``max(1, round(N l_journal / l_body))``,
  i.e. about the body segment length; one journal body at the default
  ``N = 4`` of the reference rollers, the seed's "smaller body in the bearing").
  The bearing lies on the journal, 40 mm outboard of the shoulder (reference
  geometry), so on the innermost journal body.
* ``journal_bodies=False``: no journal bodies; each journal is rigidly part of
  the end segment (mass and inertia lumped exactly), the bearings lie on the
  end segments.

Every body carries the exact mass, centre of mass and inertia of its slice of
the stepped roller (:meth:`RollerGeometry.slice_mass`); its
``NodeRigidBodyRxyz`` sits at the slice's centre of mass.

Joints. Neighbouring bodies ``a`` and ``b`` are joined by one
``ObjectConnectorRigidBodySpringDamper`` with a 6x6 stiffness representing the
beam *span* between the midpoints of the two slices (half of each body; for
the journal/body joint the span is half a journal plus half an end segment,
plug included), sections in series:

* ``compliance="series"`` (default): ``1/k_bend = sum l/EI``,
  ``1/k_shear = sum l/kGA``, ``1/k_torsion = sum l/GJ``, ``1/k_axial = sum l/EA``
  (a diagonal 6x6). The connector sits at the span's **elastic centre**
  ``y_e = (sum y l/EI) / (sum l/EI)``, the point where a force causes no
  rotation of the series span: there the bending/shear coupling vanishes,
  so a diagonal stiffness is right. For a uniform span ``y_e`` is the slice
  boundary; for the journal/body span it moves into the softer journal.
* ``compliance="series_boundary"``: the same diagonal stiffness at the slice
  boundary, i.e. the coupling of the asymmetric journal/body span ignored
  (kept for comparison: press cylinder N = 4 gives f1 -2.2 %, f2 -8.4 %; with
  one journal body at every N it converges to a roller 3 % / 10 % too soft).
* ``compliance="exact"``: the exact static compliance of the span
  (:meth:`RollerGeometry.span_compliance`, which adds the bending part
  ``integral (y - y_j)^2 / EI`` to the translational terms and the coupling),
  connector at the slice boundary: the chain's stiffness is then the exact
  stiffness of the beam between the slice midpoints, and the only error is the
  rigid-slice mass. It converges at the same rate (2) but from further below
  (press cylinder N = 4: f2 -4.5 % against -0.2 % for ``"series"``).

With ``journal_segments="auto"`` both converge to the Timoshenko beam of the
stepped roller (:mod:`flexmbs.models.timoshenko_fe`) at rate 2 as N grows;
with one journal body at every N the limit keeps the error of a rigid journal
(press: +0.6 % f1 and f2 free-free, -1.1 % / -2.2 % installed on 3e7 N/m
bearings).

Damping: ``D = beta K`` per connector (stiffness-proportional, the parameter
``chain_damping_beta_s`` or per connector), or explicit 6x6 matrices.

Small-motion kinematics of an axis point at distance ``r`` from a node
(Tait–Bryan angles, linearised at the initial state; at zero rotation the
angle rates are the angular velocity): ``u = u_node + theta x r``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np
import scipy.linalg

from flexmbs.models.base import Model, ModelError
from flexmbs.models.parameters import ParameterSet
from flexmbs.models.roller_geometry import RollerGeometry, SliceMass

__all__ = [
    "RollerChain",
    "ChainModes",
    "COMPLIANCE_MODELS",
    "SENSOR_OUTPUTS",
    "chain_layout",
    "connector_stiffness",
    "add_roller_chain",
    "build_roller_free",
    "roller_chain_modes",
    "roller_frequencies_hz",
    "plane_coordinates",
]

COMPLIANCE_MODELS = ("series", "exact", "series_boundary")
SENSOR_OUTPUTS = ("Acceleration", "Displacement", "Position", "Velocity")
_DIRECTIONS = {"x": 0, "y": 1, "z": 2}
_PLANES = {"x": (0, 5), "z": (2, 3)}  # (translation, rotation) coordinate of NodeRigidBodyRxyz per bending plane
_RIGID_MODES_PER_PLANE = 2  # translation and tilt
_Y_TOL_M = 1e-9


# ----------------------------------------------------------------------------
# layout and stiffness (pure numpy; no Exudyn)
# ----------------------------------------------------------------------------


def _resolve_journal_segments(geometry: RollerGeometry, n_segments: int, journal_segments: int | str) -> int:
    if journal_segments == "auto":
        body_length = geometry.shoulder_y_m[1] - geometry.shoulder_y_m[0]
        journal_length = geometry.shoulder_y_m[0] - geometry.y_min_m
        return max(1, int(round(n_segments * journal_length / body_length)))
    if isinstance(journal_segments, bool) or not isinstance(journal_segments, (int, np.integer)) or journal_segments < 1:
        raise ModelError(f"journal_segments = {journal_segments!r}; must be an integer >= 1 or 'auto'")
    return int(journal_segments)


def chain_layout(geometry: RollerGeometry, n_segments: int = 4, journal_bodies: bool = True,
                 journal_segments: int | str = "auto") -> tuple[list[tuple[float, float]], list[tuple[float, float]]]:
    """Body bounds and joint spans along the roller axis (roller frame, ``y = 0`` at the centre).

    Returns
    -------
    bounds
        Per body ``(y0, y1)``, ascending, tiling the whole roller.
    spans
        Per joint ``(y_a, y_b)``: the beam span its stiffness represents, from
        the midpoint of the body-segment or journal part of body ``a`` to that
        of body ``b`` (a journal lumped into an end segment does not move the
        midpoint).
    """
    if isinstance(n_segments, bool) or not isinstance(n_segments, (int, np.integer)) or n_segments < 1:
        raise ModelError(f"n_segments = {n_segments!r}; must be an integer >= 1")
    n = int(n_segments)
    y_sh0, y_sh1 = geometry.shoulder_y_m
    body = np.linspace(y_sh0, y_sh1, n + 1)
    elastic = [(float(a), float(b)) for a, b in zip(body[:-1], body[1:])]  # parts whose midpoints end the spans
    if journal_bodies:
        nj = _resolve_journal_segments(geometry, n, journal_segments)
        left = np.linspace(geometry.y_min_m, y_sh0, nj + 1)
        right = np.linspace(y_sh1, geometry.y_max_m, nj + 1)
        elastic = ([(float(a), float(b)) for a, b in zip(left[:-1], left[1:])] + elastic
                   + [(float(a), float(b)) for a, b in zip(right[:-1], right[1:])])
        bounds = list(elastic)
    else:
        bounds = list(elastic)
        bounds[0] = (geometry.y_min_m, bounds[0][1])
        bounds[-1] = (bounds[-1][0], geometry.y_max_m)
    mids = [0.5 * (a + b) for a, b in elastic]
    spans = [(mids[i], mids[i + 1]) for i in range(len(mids) - 1)]
    return bounds, spans


def connector_stiffness(geometry: RollerGeometry, span: tuple[float, float], joint_y_m: float,
                        compliance: str = "series") -> tuple[np.ndarray, float]:
    """6x6 stiffness of the connector representing ``span`` and where it sits.

    Coordinates: relative displacement (x, y, z) and relative small rotation
    (x, y, z) of body ``b`` (+y side) with respect to body ``a``, global axes.

    Parameters
    ----------
    geometry
        The roller.
    span
        ``(y_a, y_b)`` from :func:`chain_layout`.
    joint_y_m
        The slice boundary between the two bodies (used by ``"exact"``).
    compliance
        ``"series"``, ``"exact"`` or ``"series_boundary"`` (module docstring).

    Returns
    -------
    stiffness, y_m
        The symmetric positive-definite 6x6 matrix and the axis position of the
        connector (elastic centre for ``"series"``, the boundary otherwise).
    """
    y_a, y_b = span
    if compliance == "exact":
        c = geometry.span_compliance(y_a, y_b, joint_y_m, include_bending_shear=True)
        k = np.linalg.inv(c)
        return 0.5 * (k + k.T), float(joint_y_m)
    if compliance not in ("series", "series_boundary"):
        raise ModelError(f"compliance = '{compliance}' is not allowed; allowed: {', '.join(COMPLIANCE_MODELS)}")
    pieces = geometry.pieces(y_a, y_b)
    c_bend = sum((b - a) / s.ei_n_m2 for s, a, b in pieces)
    y_e = sum((b - a) * 0.5 * (a + b) / s.ei_n_m2 for s, a, b in pieces) / c_bend
    c_shear = sum((b - a) / s.kga_n for s, a, b in pieces)
    c_axial = sum((b - a) / s.ea_n for s, a, b in pieces)
    c_tors = sum((b - a) / s.gj_n_m2 for s, a, b in pieces)
    k = np.diag([1.0 / c_shear, 1.0 / c_axial, 1.0 / c_shear, 1.0 / c_bend, 1.0 / c_tors, 1.0 / c_bend])
    return k, float(y_e if compliance == "series" else joint_y_m)


# ----------------------------------------------------------------------------
# the chain handle
# ----------------------------------------------------------------------------


def check_point_vector_request(mbs: Any, direction: str, name: str) -> int:
    """Index of ``direction`` (x, y, z) for a point vector of roller ``name``; the system must be assembled."""
    if direction not in _DIRECTIONS:
        raise ModelError(f"direction '{direction}' is not allowed; allowed: x, y, z")
    if not mbs.systemIsConsistent:
        raise ModelError(f"{name}.point_vector: assemble the system first (mbs.Assemble())")
    return _DIRECTIONS[direction]


def rigid_point_jacobian(mbs: Any, node: int, r_body_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rotation matrix and (3, 6) Jacobian of the global point ``p0 + A(theta) r`` w.r.t. an Rxyz node's coordinates.

    About the node's *initial* state (the state ``ComputeODE2Eigenvalues`` and
    ``ComputeLinearizedSystem`` linearise at): ``dp = dp0 - skew(A r) G(theta) dtheta``.
    """
    import exudyn as exu
    from exudyn.rigidBodyUtilities import RotXYZ2G, RotXYZ2RotationMatrix

    q0 = np.asarray(mbs.GetNodeOutput(node, exu.OutputVariableType.Coordinates,
                                      configuration=exu.ConfigurationType.Initial))
    rot = np.asarray(RotXYZ2RotationMatrix(q0[3:6]))
    g = np.asarray(RotXYZ2G(q0[3:6]))
    return rot, np.hstack([np.eye(3), -skew(rot @ np.asarray(r_body_m, dtype=float)) @ g])


def skew(v: np.ndarray) -> np.ndarray:
    """The cross-product matrix: ``skew(v) @ w == v x w``."""
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


@dataclass
class RollerChain:
    """Handle of a roller chain added to a system (:func:`add_roller_chain`).

    All ``y`` arguments and fields are *global* axis coordinates
    (``origin_m[1]`` + roller frame ``y``); the axis runs through
    ``(origin_m[0], y, origin_m[2])``.

    Attributes
    ----------
    name
        Roller name (``"press"``, ``"anilox"``).
    nodes, bodies
        ``NodeRigidBodyRxyz`` and ``ObjectRigidBody`` numbers, ordered along +y.
    y_bounds_m
        Per body ``(y0, y1)``.
    bearing_y_m
        The two bearing positions (``body_y_range_m``: the shoulders;
        ``print_y_range_m``: the print width).
    radius_m
        Body outer radius (the nip surface).
    connectors, connector_y_m, connector_stiffness, connector_damping
        The joints: object numbers, axis positions, 6x6 stiffness and damping.
    body_mass
        Per body :class:`~flexmbs.models.roller_geometry.SliceMass` (roller frame).
    geometry, origin_m, n_segments, journal_segments, journal_bodies, compliance
        How it was built.
    """

    name: str
    nodes: list[int]
    bodies: list[int]
    y_bounds_m: list[tuple[float, float]]
    bearing_y_m: tuple[float, float]
    radius_m: float
    connectors: list[int]
    connector_y_m: list[float]
    connector_stiffness: list[np.ndarray]
    connector_damping: list[np.ndarray]
    body_mass: list[SliceMass]
    geometry: RollerGeometry
    origin_m: np.ndarray
    n_segments: int
    journal_segments: int
    journal_bodies: bool
    compliance: str
    _markers: dict[float, int] = field(default_factory=dict, repr=False)

    @property
    def mass_kg(self) -> float:
        return float(sum(b.mass_kg for b in self.body_mass))

    @property
    def body_y_range_m(self) -> tuple[float, float]:
        """The body between the shoulders (tube and end plugs), global y."""
        y0 = self.origin_m[1]
        return (float(y0 + self.geometry.shoulder_y_m[0]), float(y0 + self.geometry.shoulder_y_m[1]))

    @property
    def print_y_range_m(self) -> tuple[float, float]:
        """The print width, centred on the body, global y."""
        y0 = self.origin_m[1]
        return (float(y0 + self.geometry.print_width_y_m[0]), float(y0 + self.geometry.print_width_y_m[1]))

    def _com_global(self, index: int) -> np.ndarray:
        return self.origin_m + np.array([0.0, self.body_mass[index].com_y_m, 0.0])

    def body_index_at(self, y_m: float) -> int:
        """Index (into ``bodies``) of the body whose slice contains ``y_m``.

        A point on an inner body boundary belongs to the body on its -y side;
        the roller ends belong to the end bodies.
        """
        y = float(y_m)
        lo, hi = self.y_bounds_m[0][0], self.y_bounds_m[-1][1]
        if not lo - _Y_TOL_M <= y <= hi + _Y_TOL_M:
            raise ModelError(f"{self.name}: y = {y:g} m lies outside the roller [{lo:g}, {hi:g}] m")
        for i, (_, y1) in enumerate(self.y_bounds_m):
            if y <= y1 + _Y_TOL_M:
                return i
        return len(self.y_bounds_m) - 1

    def local_position(self, y_m: float) -> tuple[int, list[float]]:
        """``(body index, local position)`` of the axis point ``y_m`` (body frame = global at reference)."""
        i = self.body_index_at(y_m)
        return i, [0.0, float(y_m) - float(self._com_global(i)[1]), 0.0]

    def marker_at(self, mbs: Any, y_m: float) -> int:
        """A ``MarkerBodyRigid`` at the axis point ``y_m`` on the body containing it (cached per position)."""
        import exudyn.itemInterface as eii

        key = round(float(y_m), 9)
        if key not in self._markers:
            i, local = self.local_position(y_m)
            self._markers[key] = int(mbs.AddMarker(eii.MarkerBodyRigid(bodyNumber=self.bodies[i], localPosition=local)))
        return self._markers[key]

    def position_marker_at(self, mbs: Any, y_m: float) -> int:
        """The marker of a point load or spring at the axis point ``y_m``: :meth:`marker_at` (a rigid body marker)."""
        return self.marker_at(mbs, y_m)

    def sensor_at(self, mbs: Any, y_m: float, output: str = "Acceleration") -> int:
        """A ``SensorBody`` (``storeInternal=True``, no file) at the axis point ``y_m``.

        Parameters
        ----------
        output
            ``"Acceleration"``, ``"Displacement"``, ``"Position"`` or ``"Velocity"``
            (global components x, y, z).
        """
        import exudyn as exu
        import exudyn.itemInterface as eii

        if output not in SENSOR_OUTPUTS:
            raise ModelError(f"sensor output '{output}' is not allowed; allowed: {', '.join(SENSOR_OUTPUTS)}")
        i, local = self.local_position(y_m)
        return int(mbs.AddSensor(eii.SensorBody(bodyNumber=self.bodies[i], localPosition=local,
                                            outputVariableType=getattr(exu.OutputVariableType, output),
                                            storeInternal=True, writeToFile=False)))

    def point_vector(self, mbs: Any, y_m: float, direction: str) -> np.ndarray:
        """Linear map from the ODE2 coordinates of the assembled system to the displacement of axis point ``y_m``.

        ``u_dir = v @ q`` to first order about the *initial* state (the state
        ``ComputeODE2Eigenvalues`` and ``ComputeLinearizedSystem`` linearise at):
        ``u = u_node + d(A r)/d(theta) dtheta`` (``= u_node + theta x r`` at zero rotation).

        Parameters
        ----------
        mbs
            The assembled system containing this chain.
        y_m
            Axis position (global).
        direction
            ``"x"``, ``"y"`` or ``"z"``.

        Returns
        -------
        numpy.ndarray
            Shape ``(mbs.systemData.ODE2Size(),)``.
        """
        d = check_point_vector_request(mbs, direction, self.name)
        i, local = self.local_position(y_m)
        node = self.nodes[i]
        _, jac = rigid_point_jacobian(mbs, node, np.asarray(local, dtype=float))
        out = np.zeros(int(mbs.systemData.ODE2Size()))
        start = int(mbs.GetNodeODE2Index(node))
        out[start:start + 6] = jac[d]
        return out


# ----------------------------------------------------------------------------
# builder
# ----------------------------------------------------------------------------


def _damping_matrices(params: ParameterSet, stiffness: list[np.ndarray], damping_beta_s: Any,
                      connector_damping: Sequence[Any] | None, name: str) -> list[np.ndarray]:
    n = len(stiffness)
    if connector_damping is not None:
        mats = [np.asarray(d, dtype=float) for d in connector_damping]
        if len(mats) != n or any(m.shape != (6, 6) for m in mats):
            raise ModelError(f"{name}: connector_damping needs {n} matrices of shape 6x6 (one per joint), "
                             f"got {len(mats)}")
        for j, m in enumerate(mats):
            if not np.all(np.isfinite(m)) or np.min(np.linalg.eigvalsh(0.5 * (m + m.T))) < -1e-12 * max(1.0, np.abs(m).max()):
                raise ModelError(f"{name}: connector_damping[{j}] must be finite and positive semi-definite")
        return mats
    beta: Any = params["chain_damping_beta_s"] if damping_beta_s is None else damping_beta_s
    betas = np.atleast_1d(np.asarray(beta, dtype=float))
    if betas.size == 1:
        betas = np.full(n, float(betas[0]))
    if betas.size != n:
        raise ModelError(f"{name}: damping_beta_s needs 1 or {n} values (one per joint), got {betas.size}")
    if not np.all(np.isfinite(betas)) or np.any(betas < 0):
        raise ModelError(f"{name}: damping_beta_s must be finite and >= 0, got {betas.tolist()}")
    return [b * k for b, k in zip(betas, stiffness)]


def add_roller_chain(
    mbs: Any,
    params: ParameterSet,
    n_segments: int = 4,
    journal_bodies: bool = True,
    origin_m: Sequence[float] = (0.0, 0.0, 0.0),
    name: str = "press",
    damping_beta_s: float | Sequence[float] | None = None,
    *,
    journal_segments: int | str = "auto",
    compliance: str = "series",
    connector_damping: Sequence[Any] | None = None,
    show_graphics: bool = False,
) -> RollerChain:
    """Add a roller as a rigid-body chain to an existing system (no loads, no supports, not assembled).

    Parameters
    ----------
    mbs
        Exudyn ``MainSystem``.
    params
        Roller parameter set (``roller_press_cylinder``, ``roller_anilox`` or a user file).
    n_segments
        Body segments between the shoulders (>= 1).
    journal_bodies
        One (or ``journal_segments``) rigid body per journal; False: journals
        lumped rigidly into the end segments.
    origin_m
        Global position of the roller centre; the axis is parallel to y.
    name
        Roller name, used in messages and item names.
    damping_beta_s
        Stiffness-proportional damping ``D = beta K``: one value or one per
        joint; None: the parameter ``chain_damping_beta_s``.
    journal_segments
        Bodies per journal (``"auto"``: about the body segment length; module docstring).
    compliance
        ``"series"`` (default), ``"exact"`` or ``"series_boundary"`` (module docstring).
    connector_damping
        Explicit 6x6 damping matrix per joint (overrides ``damping_beta_s``).
    show_graphics
        Attach cylinder graphics to the bodies (for the renderer only; costs about 2 ms per body to build).

    Returns
    -------
    RollerChain
    """
    import exudyn.graphics as graphics
    import exudyn.itemInterface as eii

    geometry = RollerGeometry.from_params(params)
    origin = np.asarray(origin_m, dtype=float).reshape(-1)
    if origin.size != 3 or not np.all(np.isfinite(origin)):
        raise ModelError(f"{name}: origin_m must be 3 finite numbers, got {origin_m!r}")
    if compliance not in COMPLIANCE_MODELS:
        raise ModelError(f"compliance = '{compliance}' is not allowed; allowed: {', '.join(COMPLIANCE_MODELS)}")
    bounds, spans = chain_layout(geometry, n_segments, journal_bodies, journal_segments)
    nj = _resolve_journal_segments(geometry, int(n_segments), journal_segments) if journal_bodies else 0
    masses = [geometry.slice_mass(a, b) for a, b in bounds]
    stiffness, joint_y = [], []
    for j, span in enumerate(spans):
        k, y_c = connector_stiffness(geometry, span, bounds[j][1], compliance)
        stiffness.append(k)
        joint_y.append(y_c)
    damping = _damping_matrices(params, stiffness, damping_beta_s, connector_damping, name)

    # The outer body segments (next to the journals) may carry a scaled transverse inertia
    # (outer_body_inertia_scale; seed 000 identified it).
    scale = float(params["outer_body_inertia_scale"]) if "outer_body_inertia_scale" in params.keys() else 1.0
    if not (math.isfinite(scale) and scale > 0.0):
        raise ModelError(f"{name}: outer_body_inertia_scale = {scale!r} must be > 0")
    outer = {nj, nj + int(n_segments) - 1}
    transverse = [sm.inertia_transverse_kg_m2 * (scale if i in outer else 1.0) for i, sm in enumerate(masses)]
    nodes, bodies = [], []
    for i, (sm, (y0, y1)) in enumerate(zip(masses, bounds)):
        com = origin + np.array([0.0, sm.com_y_m, 0.0])
        node = mbs.AddNode(eii.NodeRigidBodyRxyz(referenceCoordinates=[*com.tolist(), 0.0, 0.0, 0.0],
                                                 name=f"{name}_node{i}"))
        gfx = []
        if show_graphics:
            for sec, a, b in geometry.pieces(y0, y1):
                gfx.append(graphics.Cylinder(pAxis=[0.0, a - sm.com_y_m, 0.0], vAxis=[0.0, b - a, 0.0],
                                             radius=0.5 * sec.outer_diameter_m,
                                             radiusInner=(0.5 * sec.inner_diameter_m) or None,
                                             color=graphics.color.grey if sec.name == "tube" else graphics.color.lightgrey))
        body = mbs.AddObject(eii.ObjectRigidBody(
            nodeNumber=node, mass=sm.mass_kg,
            inertia=[transverse[i], sm.inertia_axial_kg_m2, transverse[i], 0.0, 0.0, 0.0],
            name=f"{name}_body{i}", visualization=eii.VObjectRigidBody(graphicsData=gfx)))
        nodes.append(int(node))
        bodies.append(int(body))

    chain = RollerChain(
        name=name, nodes=nodes, bodies=bodies,
        y_bounds_m=[(float(a + origin[1]), float(b + origin[1])) for a, b in bounds],
        bearing_y_m=(float(geometry.bearing_y_m[0] + origin[1]), float(geometry.bearing_y_m[1] + origin[1])),
        radius_m=geometry.body_outer_radius_m, connectors=[], connector_y_m=[float(y + origin[1]) for y in joint_y],
        connector_stiffness=stiffness, connector_damping=damping, body_mass=masses, geometry=geometry,
        origin_m=origin, n_segments=int(n_segments), journal_segments=nj, journal_bodies=bool(journal_bodies),
        compliance=compliance,
    )
    for j, (k, d, y_c) in enumerate(zip(stiffness, damping, chain.connector_y_m)):
        markers = []
        for b in (j, j + 1):
            local = [0.0, y_c - float(chain._com_global(b)[1]), 0.0]
            markers.append(int(mbs.AddMarker(eii.MarkerBodyRigid(bodyNumber=bodies[b], localPosition=local))))
        chain.connectors.append(int(mbs.AddObject(eii.ObjectConnectorRigidBodySpringDamper(
            markerNumbers=markers, stiffness=k.tolist(), damping=d.tolist(), name=f"{name}_joint{j}",
            visualization=eii.VObjectConnectorRigidBodySpringDamper(show=False)))))
    return chain


def build_roller_free(
    params: ParameterSet,
    n_segments: int = 4,
    journal_bodies: bool = True,
    suspension_stiffness_n_per_m: float = 0.0,
    *,
    journal_segments: int | str = "auto",
    compliance: str = "series",
    name: str = "roller",
) -> Model:
    """One roller, free-free (optionally on soft springs at the bearings), gravity off.

    Parameters
    ----------
    params
        Roller parameter set.
    n_segments, journal_bodies, journal_segments, compliance
        As :func:`add_roller_chain`.
    suspension_stiffness_n_per_m
        > 0: a Cartesian spring (x, y, z, this stiffness each, no damping) from
        the ground to each bearing point, like the seed's soft suspension;
        torsion about the axis stays free.
    name
        Roller name.

    Returns
    -------
    Model
        ``kind="roller_chain"``, assembled; ``handles["roller"]`` is the
        :class:`RollerChain`, ``handles["suspension"]`` the spring objects.
    """
    import exudyn as exu
    import exudyn.itemInterface as eii

    k_s = float(suspension_stiffness_n_per_m)
    if not (math.isfinite(k_s) and k_s >= 0.0):
        raise ModelError(f"suspension_stiffness_n_per_m = {suspension_stiffness_n_per_m!r}; must be >= 0")
    sc = exu.SystemContainer()
    mbs = sc.AddSystem()
    chain = add_roller_chain(mbs, params, n_segments, journal_bodies, name=name, journal_segments=journal_segments,
                             compliance=compliance)
    suspension = []
    if k_s > 0.0:
        ground = mbs.AddObject(eii.ObjectGround())
        for y in chain.bearing_y_m:
            m_ground = mbs.AddMarker(eii.MarkerBodyPosition(bodyNumber=ground, localPosition=[0.0, y, 0.0]))
            suspension.append(mbs.AddObject(eii.ObjectConnectorCartesianSpringDamper(
                markerNumbers=[m_ground, chain.marker_at(mbs, y)], stiffness=[k_s, k_s, k_s], damping=[0.0, 0.0, 0.0],
                visualization=eii.VObjectConnectorCartesianSpringDamper(show=False))))
    mbs.Assemble()
    info = {
        "n_ode2_coordinates": int(mbs.systemData.ODE2Size()),
        "n_bodies": len(chain.bodies),
        "journal_segments": chain.journal_segments,
        "mass_kg": chain.mass_kg,
        "body_mass_kg": [b.mass_kg for b in chain.body_mass],
        "y_bounds_m": chain.y_bounds_m,
        "connector_y_m": chain.connector_y_m,
        "bearing_y_m": list(chain.bearing_y_m),
    }
    options = {"n_segments": int(n_segments), "journal_bodies": bool(journal_bodies),
               "journal_segments": journal_segments, "compliance": compliance,
               "suspension_stiffness_n_per_m": k_s}
    return Model(kind="roller_chain", params=params, options=options, system_container=sc, mbs=mbs,
                 handles={"roller": chain, "suspension": suspension}, info=info)


# ----------------------------------------------------------------------------
# modes
# ----------------------------------------------------------------------------


@dataclass
class ChainModes:
    """Bending modes of a free roller chain in one plane.

    Attributes
    ----------
    frequencies_hz
        Elastic bending frequencies, ascending (the plane's 2 rigid modes dropped).
    plane
        ``"x"`` (deflection u_x, rotation theta_z) or ``"z"`` (u_z, theta_x).
    y_bounds_m
        Per body ``(y0, y1)``.
    deflection_bounds
        Deflection at each body's two ends, shape ``(n_bodies, 2, n_modes)``,
        scaled to ``max |w| = 1`` with ``w > 0`` at the first end (the rigid
        bodies' straight pieces: plot them as segments).
    model_info
        ``Model.info`` of the free model.
    """

    frequencies_hz: np.ndarray
    plane: str
    y_bounds_m: list[tuple[float, float]]
    deflection_bounds: np.ndarray
    model_info: dict[str, Any]


def plane_coordinates(mbs: Any, chain: RollerChain, plane: str) -> list[int]:
    """ODE2 indices of the bending coordinates of ``plane`` (translation, rotation per node)."""
    if plane not in _PLANES:
        raise ModelError(f"plane '{plane}' is not allowed; allowed: x, z")
    out: list[int] = []
    for node in chain.nodes:
        start = int(mbs.GetNodeODE2Index(node))
        out.extend(start + c for c in _PLANES[plane])
    return out


def roller_chain_modes(params: ParameterSet, n_segments: int = 4, n: int = 2, plane: str = "x", *,
                       journal_bodies: bool = True, journal_segments: int | str = "auto",
                       compliance: str = "series", suspension_stiffness_n_per_m: float = 0.0) -> ChainModes:
    """Free-free bending modes of the chain in one plane via ``mbs.ComputeODE2Eigenvalues``.

    The x- and z-plane bending modes are degenerate pairs (axisymmetric
    roller), so an eigenvector of a pair can mix both planes. The plane is
    therefore picked *before* solving: every ODE2 coordinate other than the
    plane's translation and rotation (``u_x, theta_z`` for ``"x"``;
    ``u_z, theta_x`` for ``"z"``) is passed as ``constrainedCoordinates``
    (exact for a straight axisymmetric chain: the planes, axial and torsion
    motions decouple at the reference state). The plane's two lowest modes
    (rigid translation and tilt, zero free-free) are dropped.

    Parameters
    ----------
    params
        Roller parameter set.
    n_segments, journal_bodies, journal_segments, compliance, suspension_stiffness_n_per_m
        As :func:`build_roller_free`.
    n
        Elastic modes returned.
    plane
        ``"x"`` or ``"z"``.
    """
    if int(n) != n or n < 1:
        raise ModelError(f"n = {n!r}; must be an integer >= 1")
    model = build_roller_free(params, n_segments, journal_bodies, suspension_stiffness_n_per_m,
                              journal_segments=journal_segments, compliance=compliance)
    mbs, chain = model.mbs, model.handles["roller"]
    keep = plane_coordinates(mbs, chain, plane)
    n_total = int(mbs.systemData.ODE2Size())
    kept = set(keep)
    constrained = [i for i in range(n_total) if i not in kept]
    freqs = np.sort(np.asarray(mbs.ComputeODE2Eigenvalues(constrainedCoordinates=constrained,
                                                          convert2Frequencies=True)[0]))
    n_el = len(keep) - _RIGID_MODES_PER_PLANE
    if n > n_el:
        raise ModelError(f"{n} modes requested; the chain has {n_el} elastic bending modes in a plane")
    freqs = freqs[_RIGID_MODES_PER_PLANE:_RIGID_MODES_PER_PLANE + n]
    # Exudyn returns no eigenvectors with constrainedCoordinates: shapes from the linearised M, K of the plane
    m_full, k_full = mbs.ComputeLinearizedSystem()[:2]
    kk = np.ix_(keep, keep)
    lam, vec = scipy.linalg.eigh(np.asarray(k_full)[kk], np.asarray(m_full)[kk])
    order = np.argsort(lam)[_RIGID_MODES_PER_PLANE:_RIGID_MODES_PER_PLANE + n]
    check_hz = np.sqrt(np.abs(lam[order])) / (2.0 * math.pi)
    if not np.allclose(check_hz, freqs, rtol=1e-6):
        raise ModelError(f"roller_chain_modes: eigenvalue check failed ({freqs} Hz vs {check_hz} Hz)")
    full = np.zeros((n_total, n))
    full[keep, :] = vec[:, order]
    direction = "x" if plane == "x" else "z"
    ends = np.zeros((len(chain.bodies), 2, n))
    for b, (y0, y1) in enumerate(chain.y_bounds_m):
        for e, y in enumerate((y0, y1)):
            i, local = chain.local_position(y)
            if i != b:  # an inner boundary belongs to the -y body: evaluate on body b itself
                local = [0.0, y - float(chain._com_global(b)[1]), 0.0]
            v = np.zeros(n_total)
            start = int(mbs.GetNodeODE2Index(chain.nodes[b]))
            r = np.asarray(local)
            jac = np.hstack([np.eye(3), -skew(r)])
            v[start:start + 6] = jac[_DIRECTIONS[direction]]
            ends[b, e, :] = v @ full
    for j in range(n):
        peak = np.abs(ends[:, :, j]).max()
        sign = 1.0 if ends[0, 0, j] >= 0 else -1.0
        ends[:, :, j] *= sign / peak
    return ChainModes(freqs, plane, list(chain.y_bounds_m), ends, model.info)


def roller_frequencies_hz(params: ParameterSet, n_segments: int = 4, n: int = 2, plane: str = "x",
                          **options: Any) -> np.ndarray:
    """Free-free bending frequencies (Hz) of the roller chain in one plane (:func:`roller_chain_modes`)."""
    return roller_chain_modes(params, n_segments, n, plane, **options).frequencies_hz

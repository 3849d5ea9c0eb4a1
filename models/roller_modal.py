"""A stepped roller as a modal (CMS / FFRF) body: netgen solid mesh, FE matrices, mode basis, FFRF body.

The same roller as :mod:`flexmbs.models.roller_chain` (:class:`RollerGeometry`:
journal | end plug | tube | end plug | journal, one connected solid), meshed in
3D and reduced to a few modes (the "FE-MBS coupling by Craig-Bampton" the seed
compares the chain with).

Mesh. ``netgen.occ``: the roller is glued from coaxial cylinders (solid
journals and plugs, hollow tube) cut at every *section* station ``y_k``; the
planar faces at each station (internal interfaces and, at a step, the
external shoulder annulus, which together make the full cross-section) are
named ``s000``, ``s001``, ... in ascending ``y``. Stations: the journal ends,
the bearing seats, the shoulders, the plug/tube interfaces, nine equally
spaced points over the body (the colour unit's default accelerometers,
including the centre) and any extra positions (the nip springs). Second-order
tetrahedra (EXUDYN_NOTES: first order is 3-4 % stiff). The FE matrices and the
node sets with their area weights come from ``FEMinterface.ImportMeshFromNGsolve``
and ``GetBoundaryNodeSetsAsLists`` (named faces, no geometric node queries).
Mesh size: netgen's preset (``mesh_preset``: ``very_coarse`` ... ``very_fine``;
the geometry, not ``maxh``, sets the element size on this roller) and ``maxh``
(``mesh_size_m``).

Sections and markers. A section's weighted node mean is its area centroid
(weights from the face areas), on the axis to mesh accuracy (measured 1e-5 to
1e-4 m); the small remainder is corrected with the marker's ``offset`` so that
the marker sits exactly on the axis at ``y``. A position between two stations
uses both sections with weights ``(1 - t) w_a`` and ``t w_b`` (linear
interpolation along the axis, beam-like; exact at the stations): every
``y`` on the roller has a marker, the stations are where it is a true section.

Mode bases (``mode_kind``):

``"craig_bampton"``
    Hurty-Craig-Bampton (Exudyn's ``ComputeHurtyCraigBamptonModes``, RBE2):
    the two bearing-seat sections are the boundaries; seat 0 (-y) is the
    reference (its rigid-body modes are excluded: the floating frame is the
    rigid motion of seat 0), seat 1 contributes its 6 static constraint modes,
    and ``n_modes`` fixed-interface eigenmodes (both seats fixed) follow.
    The RBE2 seats are rigid sections: the converged model is slightly stiffer
    than the 3D FE with springs on the weighted seat mean (measured: 2nd
    installed bending +0.6 %); :func:`fe_reference_modes` with
    ``seat="rigid"`` is the reference it converges to.
``"free"``
    The first ``n_modes`` free-free elastic eigenmodes (6 rigid-body modes
    excluded; scipy shift-invert Lanczos).

Eigenvector signs are fixed (largest component positive).

Body. ``ObjectFFRFreducedOrder`` (``ObjectFFRFreducedOrderInterface.AddObjectFFRFreducedOrder``)
with a ``NodeRigidBodyRxyz`` reference node (pure ODE2 system, exact
linearisation; the roller is non-rotating, EXUDYN_NOTES), gravity off. The
reference node is free: the bearings (:func:`flexmbs.models.bearings.add_bearing`,
with their weak axial and torsional restraints) hold it. Per-mode damping
through ``dampingMatrixReduced`` (``D = M Phi diag(2 zeta omega) Phi^T M`` of
the reduced body, :func:`flexmbs.models.arm_flexible.modal_damping_matrix`)
when ratios are given; by default the chain's own law, ``D = beta K`` of the
reduced body (``chain_damping_beta_s``, so ``zeta_k = beta omega_k / 2`` grows
with frequency as in the chain's ``beta K`` connectors), so that chain and
modal roller are damped alike.

Markers and sensors sit on *axis nodes* (:meth:`RollerModal.axis_node_at`):
virtual mesh nodes appended to the body's mode basis whose modal
displacement is the section's weighted mean translation (plus its rotation
times a lever arm). A marker on one such node moves, to first order, exactly
as one on the hundreds of section nodes (tested on the linearised colour
unit), and Exudyn no longer sums those nodes at every evaluation: a colour
unit transient with 16 nip springs ran about 60 times faster.

Cache. Mesh + matrices + sections (folder ``roller_mesh``) and mode bases
(``roller_modes``) are stored as plain ``.npz`` in ``$FLEXMBS_CACHE_DIR``
(:func:`flexmbs.models.fe.cache_dir`), named by the sha256 of all inputs
(geometry, material, stations, mesh size/preset/order; for modes also the
mesh key, kind and count; code and Exudyn/netgen versions), written
atomically with a content checksum; a corrupt or foreign file is rebuilt.

3D FE reference (:func:`fe_reference_modes`): the full FE eigenproblem of the
same mesh (scipy sparse shift-invert), free-free or with the bearing springs
acting on the seat sections exactly as the MBS bearing acts on the marker (on
the weighted mean translation and the weighted least-squares rotation of the
seat nodes, ``seat="average"``) or on a rigid seat (``seat="rigid"``).
"""

from __future__ import annotations

import hashlib
import json
import math
import time
from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np
import scipy.sparse as sp

from flexmbs.models.base import ModelError
from flexmbs.models.fe import cache_dir, cache_versions, read_npz_cache, write_npz_cache
from flexmbs.models.parameters import ParameterSet
from flexmbs.models.roller_chain import skew
from flexmbs.models.roller_geometry import GEOMETRY_KEYS, RollerGeometry

__all__ = [
    "CODE_VERSION",
    "MODE_KINDS",
    "MARKER_NODES",
    "MESH_PRESETS",
    "DEFAULT_N_MODES",
    "DEFAULT_MESH_SIZE_M",
    "DEFAULT_MESH_PRESET",
    "RollerMesh",
    "RollerModes",
    "RollerModal",
    "FEModes",
    "section_stations_m",
    "build_roller_mesh",
    "mesh_cache_key",
    "build_roller_modes",
    "add_roller_modal",
    "stiffness_proportional_damping",
    "ffrf_interface",
    "fe_reference_modes",
    "fe_reference_unit_modes",
    "FEUnitModes",
    "bending_frequencies_hz",
    "modal_roller_modes",
]

CODE_VERSION = "flexmbs-roller-modal-1"
MODE_KINDS = ("craig_bampton", "free")
MESH_PRESETS = ("very_coarse", "coarse", "moderate", "fine", "very_fine")
DEFAULT_N_MODES = 8
DEFAULT_MESH_SIZE_M = 0.06
DEFAULT_MESH_PRESET = "coarse"
SENSOR_OUTPUTS = ("Acceleration", "Displacement", "Position", "Velocity")
MARKER_NODES = ("axis", "mesh")
_DIRECTIONS = {"x": 0, "y": 1, "z": 2}
_MERGE_M = 1.0e-3
"""Stations closer than this are merged (a thinner slice would force tiny elements)."""
_Y_TOL_M = 1e-9
_N_BODY_STATIONS = 9


def _versions() -> dict[str, str]:
    return cache_versions(CODE_VERSION)


def _sha(payload: dict[str, Any]) -> str:
    return hashlib.sha256(json.dumps(payload, sort_keys=True).encode()).hexdigest()


# ----------------------------------------------------------------------------
# stations and mesh
# ----------------------------------------------------------------------------


def section_stations_m(geometry: RollerGeometry, extra_y_m: Sequence[float] = ()) -> np.ndarray:
    """Section stations (roller frame, ascending): ends, bearings, shoulders, plug/tube, 9 body points, extras.

    Extras outside the roller raise ``ModelError``; stations closer than 1 mm
    to an earlier one are merged into it (the structural stations come first).
    """
    lo, hi = geometry.y_min_m, geometry.y_max_m
    required = [float(v) for v in geometry.stations_m] + list(geometry.bearing_y_m)
    body = np.linspace(geometry.shoulder_y_m[0], geometry.shoulder_y_m[1], _N_BODY_STATIONS)
    out: list[float] = []
    for y in [*required, *body.tolist(), *(float(v) for v in extra_y_m)]:
        if not (math.isfinite(y) and lo - _Y_TOL_M <= y <= hi + _Y_TOL_M):
            raise ModelError(f"{geometry.name}: section y = {y!r} m lies outside the roller [{lo:g}, {hi:g}] m")
        y = min(max(y, lo), hi)
        if all(abs(y - s) >= _MERGE_M for s in out):
            out.append(y)
    return np.array(sorted(out))


@dataclass
class RollerMesh:
    """The meshed roller: nodes, FE matrices, named sections (roller frame, mesh units m, kg).

    Attributes
    ----------
    name
        Roller (parameter set) name.
    geometry
        The :class:`RollerGeometry`.
    nodes
        ``(n, 3)`` node positions.
    mass, stiffness
        ``(3n, 3n)`` scipy CSR, node-interleaved ``x, y, z``.
    trigs, trigs6
        Surface triangles (drawing).
    section_y_m
        ``(k,)`` stations, ascending.
    section_nodes, section_weights
        Per station: node numbers and normalised area weights.
    options
        ``mesh_size_m``, ``mesh_preset``, ``mesh_order``.
    key, cache_info, build_time_s
        Cache key, ``{"hit", "path", "key", "rebuilt_reason"}``, wall time.
    """

    name: str
    geometry: RollerGeometry
    nodes: np.ndarray
    mass: Any
    stiffness: Any
    trigs: np.ndarray
    trigs6: np.ndarray
    section_y_m: np.ndarray
    section_nodes: list[np.ndarray]
    section_weights: list[np.ndarray]
    options: dict[str, Any]
    key: str
    cache_info: dict[str, Any] = field(default_factory=dict)
    build_time_s: float = 0.0

    @property
    def n_nodes(self) -> int:
        return int(self.nodes.shape[0])

    @property
    def mass_kg(self) -> float:
        return float(self.mass.sum() / 3.0)

    def section_index(self, y_m: float) -> int | None:
        """Index of the station at roller-frame ``y_m`` (within 1e-9 m), else None."""
        i = int(np.argmin(np.abs(self.section_y_m - float(y_m))))
        return i if abs(self.section_y_m[i] - float(y_m)) <= _Y_TOL_M else None

    def section_centre(self, i: int) -> np.ndarray:
        """Weighted node mean of station ``i`` (its area centroid)."""
        return self.section_weights[i] @ self.nodes[self.section_nodes[i]]

    def weights_at(self, y_m: float) -> tuple[np.ndarray, np.ndarray]:
        """Node numbers and weights of the axis point at roller-frame ``y_m`` (module docstring)."""
        y = float(y_m)
        lo, hi = float(self.section_y_m[0]), float(self.section_y_m[-1])
        if not lo - _Y_TOL_M <= y <= hi + _Y_TOL_M:
            raise ModelError(f"{self.name}: y = {y:g} m lies outside the roller [{lo:g}, {hi:g}] m")
        i = self.section_index(y)
        if i is not None:
            return self.section_nodes[i], self.section_weights[i]
        b = int(np.searchsorted(self.section_y_m, y))
        a = b - 1
        t = (y - self.section_y_m[a]) / (self.section_y_m[b] - self.section_y_m[a])
        nodes = np.concatenate([self.section_nodes[a], self.section_nodes[b]])
        weights = np.concatenate([(1.0 - t) * self.section_weights[a], t * self.section_weights[b]])
        return nodes, weights

    def fem(self, mode_basis: np.ndarray | None = None):
        """An ``exudyn.FEM.FEMinterface`` with nodes, matrices, surface, seat node sets (and a mode basis)."""
        from exudyn.FEM import FEMinterface

        fem = FEMinterface()
        fem.nodes = {"Position": self.nodes}
        fem.elements = []
        fem.massMatrix = self.mass
        fem.stiffnessMatrix = self.stiffness
        surface: dict[str, Any] = {"Name": "meshSurface", "Trigs": self.trigs}
        if self.trigs6.shape[0]:
            surface["Trigs6"] = self.trigs6
        fem.surface = [surface]
        fem.nodeSets = []
        for j, y in enumerate(self.geometry.bearing_y_m):
            i = self.section_index(y)
            fem.nodeSets.append({"Name": f"seat{j}", "NodeNumbers": self.section_nodes[i],
                                 "NodeWeights": self.section_weights[i], "type": "boundary"})
        if mode_basis is not None:
            fem.modeBasis = {"matrix": np.asarray(mode_basis), "type": "flexmbs"}
        fem.metaData = {"source": "flexmbs roller_modal"}
        return fem

    def seat_indices(self) -> tuple[int, int]:
        """Station indices of the two bearing seats."""
        out = tuple(self.section_index(y) for y in self.geometry.bearing_y_m)
        if any(i is None for i in out):  # pragma: no cover - the bearings are always stations
            raise ModelError(f"{self.name}: bearing seats are not mesh sections")
        return out  # type: ignore[return-value]


def _mesh_roller(geometry: RollerGeometry, stations: np.ndarray, mesh_size_m: float, mesh_preset: str):
    """netgen/NGsolve mesh of the glued roller with the planar faces at ``stations`` named ``s000`` ..."""
    import ngsolve as ngs
    from netgen.meshing import meshsize
    from netgen.occ import Y, Cylinder, Glue, OCCGeometry, Pnt

    pieces = []
    for a, b in zip(stations[:-1], stations[1:]):
        sec = geometry.section_at(0.5 * (a + b))
        outer = Cylinder(Pnt(0.0, float(a), 0.0), Y, r=0.5 * sec.outer_diameter_m, h=float(b - a))
        if sec.inner_diameter_m > 0.0:
            outer = outer - Cylinder(Pnt(0.0, float(a), 0.0), Y, r=0.5 * sec.inner_diameter_m, h=float(b - a))
        pieces.append(outer)
    shape = Glue(pieces)
    tol = 1e-5
    for k, y in enumerate(stations):
        for f in shape.faces:
            bb = f.bounding_box
            if abs(bb[0].y - y) < tol and abs(bb[1].y - y) < tol:
                f.name = f"s{k:03d}"
    return ngs.Mesh(OCCGeometry(shape).GenerateMesh(getattr(meshsize, mesh_preset), maxh=float(mesh_size_m)))


_MESH_FIELDS = ("nodes", "m_data", "m_indices", "m_indptr", "k_data", "k_indices", "k_indptr", "trigs", "trigs6",
                "section_y", "section_offsets", "section_nodes", "section_weights")


def mesh_cache_key(params: ParameterSet, section_y_m: Sequence[float] = (), mesh_size_m: float = DEFAULT_MESH_SIZE_M,
                   mesh_preset: str = DEFAULT_MESH_PRESET, mesh_order: int = 2) -> str:
    """The sha256 cache key of :func:`build_roller_mesh` with these inputs (without building anything)."""
    geometry = RollerGeometry.from_params(params)
    stations = section_stations_m(geometry, section_y_m)
    values = {k: float(params[k]) for k in GEOMETRY_KEYS}
    return _sha({"geometry": values, "stations": [round(float(y), 9) for y in stations], "mesh_size_m": float(mesh_size_m),
                 "mesh_preset": mesh_preset, "mesh_order": int(mesh_order), "versions": _versions()})


def build_roller_mesh(params: ParameterSet, section_y_m: Sequence[float] = (), mesh_size_m: float = DEFAULT_MESH_SIZE_M,
                      mesh_preset: str = DEFAULT_MESH_PRESET, mesh_order: int = 2, use_cache: bool = True) -> RollerMesh:
    """Mesh the roller of ``params`` and assemble its FE matrices (cached on disk).

    Parameters
    ----------
    params
        Roller parameter set (``roller_press_cylinder`` schema).
    section_y_m
        Extra section stations (roller frame), e.g. the nip spring positions.
    mesh_size_m
        netgen ``maxh`` (> 0).
    mesh_preset
        One of :data:`MESH_PRESETS`.
    mesh_order
        1 or 2 (default; first order is stiff).
    use_cache
        Read/write the disk cache.
    """
    geometry = RollerGeometry.from_params(params)
    if not (isinstance(mesh_size_m, (int, float)) and math.isfinite(mesh_size_m) and mesh_size_m > 0):
        raise ModelError(f"mesh_size_m = {mesh_size_m!r}; must be a number > 0")
    if mesh_preset not in MESH_PRESETS:
        raise ModelError(f"mesh_preset '{mesh_preset}' is not allowed; allowed: {', '.join(MESH_PRESETS)}")
    if mesh_order not in (1, 2):
        raise ModelError(f"mesh_order = {mesh_order!r}; allowed: 1, 2")
    stations = section_stations_m(geometry, section_y_m)
    t0 = time.perf_counter()
    key = mesh_cache_key(params, section_y_m, mesh_size_m, mesh_preset, mesh_order)
    path = cache_dir() / "roller_mesh" / f"{key}.npz"
    arrays, reason = read_npz_cache(path, key, _MESH_FIELDS) if use_cache else (None, "cache disabled")
    if arrays is not None and not _mesh_arrays_consistent(arrays):
        arrays, reason = None, "inconsistent shapes"
    hit = arrays is not None
    if arrays is None:
        arrays = _build_mesh_arrays(geometry, stations, mesh_size_m, mesh_preset, mesh_order)
        if use_cache:
            write_npz_cache(path, key, arrays, _MESH_FIELDS)
    n3 = 3 * arrays["nodes"].shape[0]
    off = arrays["section_offsets"]
    mesh = RollerMesh(
        name=geometry.name, geometry=geometry, nodes=arrays["nodes"],
        mass=sp.csr_matrix((arrays["m_data"], arrays["m_indices"], arrays["m_indptr"]), shape=(n3, n3)),
        stiffness=sp.csr_matrix((arrays["k_data"], arrays["k_indices"], arrays["k_indptr"]), shape=(n3, n3)),
        trigs=arrays["trigs"], trigs6=arrays["trigs6"], section_y_m=arrays["section_y"],
        section_nodes=[arrays["section_nodes"][off[i]:off[i + 1]] for i in range(off.size - 1)],
        section_weights=[arrays["section_weights"][off[i]:off[i + 1]] for i in range(off.size - 1)],
        options={"mesh_size_m": float(mesh_size_m), "mesh_preset": mesh_preset, "mesh_order": int(mesh_order)},
        key=key, cache_info={"hit": hit, "path": str(path), "key": key, "rebuilt_reason": None if hit else reason},
    )
    mesh.build_time_s = time.perf_counter() - t0
    return mesh


def _mesh_arrays_consistent(a: dict[str, np.ndarray]) -> bool:
    n = a["nodes"].shape[0]
    off = a["section_offsets"]
    return (a["nodes"].ndim == 2 and a["nodes"].shape[1] == 3 and a["m_indptr"].size == 3 * n + 1
            and a["k_indptr"].size == 3 * n + 1 and off.size == a["section_y"].size + 1
            and int(off[-1]) == a["section_nodes"].size == a["section_weights"].size
            and (a["section_nodes"].size == 0 or int(a["section_nodes"].max()) < n))


def _build_mesh_arrays(geometry: RollerGeometry, stations: np.ndarray, mesh_size_m: float, mesh_preset: str,
                       mesh_order: int) -> dict[str, np.ndarray]:
    from exudyn.FEM import FEMinterface

    names = [f"s{k:03d}" for k in range(stations.size)]
    try:
        mesh = _mesh_roller(geometry, stations, mesh_size_m, mesh_preset)
    except Exception as err:  # netgen raises plain exceptions
        first = (str(err).strip().splitlines() or [type(err).__name__])[0]
        raise ModelError(f"{geometry.name}: netgen meshing failed ({first})") from None
    if mesh.ne == 0:
        raise ModelError(f"{geometry.name}: netgen produced no volume elements")
    sec = geometry.sections[0]
    fem = FEMinterface()
    fem.ImportMeshFromNGsolve(mesh, density=sec.density_kg_per_m3, youngsModulus=sec.youngs_modulus_pa,
                              poissonsRatio=float(sec.youngs_modulus_pa / (2.0 * sec.shear_modulus_pa) - 1.0),
                              meshOrder=int(mesh_order), boundaryNamesList=names)
    found = {s["Name"]: s for s in fem.nodeSets if s.get("type") == "boundary"}
    nodes_list, weights_list = [], []
    for name, y in zip(names, stations):
        s = found.get(name)
        if s is None or len(s["NodeNumbers"]) < 3:
            raise ModelError(f"{geometry.name}: mesh section at y = {y:g} m has no nodes (named face '{name}' lost)")
        n = np.asarray(s["NodeNumbers"], dtype=np.int64)
        w = np.asarray(s["NodeWeights"], dtype=float)
        order = np.argsort(n)
        nodes_list.append(n[order])
        weights_list.append(w[order] / w.sum())
    m = fem.GetMassMatrix(sparse=True).tocsr()
    k = fem.GetStiffnessMatrix(sparse=True).tocsr()
    m.sort_indices()
    k.sort_indices()
    surface = fem.surface[0]
    offsets = np.concatenate([[0], np.cumsum([n.size for n in nodes_list])]).astype(np.int64)
    return {
        "nodes": np.asarray(fem.GetNodePositionsAsArray(), dtype=float),
        "m_data": m.data, "m_indices": m.indices.astype(np.int64), "m_indptr": m.indptr.astype(np.int64),
        "k_data": k.data, "k_indices": k.indices.astype(np.int64), "k_indptr": k.indptr.astype(np.int64),
        "trigs": np.asarray(surface["Trigs"], dtype=np.int64).reshape(-1, 3),
        "trigs6": np.asarray(surface.get("Trigs6", np.zeros((0, 6))), dtype=np.int64).reshape(-1, 6),
        "section_y": np.asarray(stations, dtype=float),
        "section_offsets": offsets,
        "section_nodes": np.concatenate(nodes_list),
        "section_weights": np.concatenate(weights_list),
    }


# ----------------------------------------------------------------------------
# mode bases
# ----------------------------------------------------------------------------


@dataclass
class RollerModes:
    """A retained mode basis of a :class:`RollerMesh`.

    Attributes
    ----------
    kind, n_modes
        ``"craig_bampton"`` (6 static + ``n_modes`` fixed-interface columns) or ``"free"``.
    basis
        ``(3 n_nodes, n_columns)``.
    column_frequencies_hz
        Eigenfrequency of each eigenmode column (NaN for static modes).
    cache_info, build_time_s
        As :class:`RollerMesh`.
    """

    kind: str
    n_modes: int
    basis: np.ndarray
    column_frequencies_hz: np.ndarray
    cache_info: dict[str, Any] = field(default_factory=dict)
    build_time_s: float = 0.0

    @property
    def n_columns(self) -> int:
        return int(self.basis.shape[1])


def _fix_signs(modes: np.ndarray) -> np.ndarray:
    out = modes.copy()
    for j in range(out.shape[1]):
        i = int(np.argmax(np.abs(out[:, j])))
        if out[i, j] < 0:
            out[:, j] *= -1.0
    return out


def _shift_invert_eigs(k, m, n: int, sigma: float):
    from scipy.sparse.linalg import eigsh

    v0 = np.ones(k.shape[0])  # deterministic start vector
    lam, vec = eigsh(k.tocsc(), k=int(n), M=m.tocsc(), sigma=float(sigma), which="LM", v0=v0)
    order = np.argsort(lam)
    return lam[order], vec[:, order]


def _free_modes(mesh: RollerMesh, n_modes: int) -> tuple[np.ndarray, np.ndarray]:
    lam, vec = _shift_invert_eigs(mesh.stiffness, mesh.mass, n_modes + 6, -(2.0 * math.pi) ** 2)
    f = np.sqrt(np.abs(lam)) / (2.0 * math.pi)
    if f[5] > 1.0 or f[6] < 10.0:
        raise ModelError(f"{mesh.name}: expected 6 rigid-body modes below 1 Hz free-free, got {np.round(f[:8], 3).tolist()} Hz")
    return _fix_signs(vec[:, 6:]), f[6:]


def _craig_bampton_modes(mesh: RollerMesh, n_modes: int) -> tuple[np.ndarray, np.ndarray]:
    from exudyn.FEM import HCBstaticModeSelection

    fem = mesh.fem()
    seats = mesh.seat_indices()
    fem.ComputeHurtyCraigBamptonModes(
        boundaryNodesList=[mesh.section_nodes[i] for i in seats], nEigenModes=int(n_modes), useSparseSolver=True,
        computationMode=HCBstaticModeSelection.RBE2, boundaryNodesWeights=[mesh.section_weights[i] for i in seats],
        excludeRigidBodyMotion=True)
    full = np.asarray(fem.modeBasis["matrix"], dtype=float)
    if full.shape[1] != 6 + n_modes:
        raise ModelError(f"{mesh.name}: Craig-Bampton basis has {full.shape[1]} columns, expected {6 + n_modes}")
    eig = np.abs(np.asarray(fem.eigenValues, dtype=float)[:n_modes])
    order = np.argsort(eig)
    eig_modes = _fix_signs(full[:, 6:][:, order]) if n_modes else full[:, 6:]
    basis = np.column_stack([full[:, :6], eig_modes])
    return basis, np.concatenate([np.full(6, np.nan), np.sqrt(eig[order]) / (2.0 * math.pi)])


def build_roller_modes(mesh: RollerMesh, mode_kind: str = "craig_bampton", n_modes: int = DEFAULT_N_MODES,
                       use_cache: bool = True) -> RollerModes:
    """The mode basis of a meshed roller (cached on disk; module docstring).

    Raises
    ------
    ModelError
        Unknown kind, a count below the minimum (1 free-free, 0 Craig-Bampton)
        or more modes than the FE system can give.
    """
    if mode_kind not in MODE_KINDS:
        raise ModelError(f"mode_kind '{mode_kind}' is not allowed; allowed: {', '.join(MODE_KINDS)}")
    lowest = 1 if mode_kind == "free" else 0
    if isinstance(n_modes, bool) or not isinstance(n_modes, (int, np.integer)) or n_modes < lowest:
        raise ModelError(f"n_modes = {n_modes!r}; must be an integer >= {lowest} for mode_kind '{mode_kind}'")
    n_modes = int(n_modes)
    n_dof = 3 * mesh.n_nodes
    n_fixed = 3 * sum(mesh.section_nodes[i].size for i in mesh.seat_indices()) if mode_kind == "craig_bampton" else 6
    if n_modes > (n_dof - n_fixed) // 2:
        raise ModelError(f"{mesh.name}: n_modes = {n_modes} is too large for the FE system ({n_dof} DOFs, "
                         f"at most {(n_dof - n_fixed) // 2} modes)")
    t0 = time.perf_counter()
    key = _sha({"mesh": mesh.key, "kind": mode_kind, "n_modes": n_modes, "versions": _versions()})
    path = cache_dir() / "roller_modes" / f"{key}.npz"
    fields = ("basis", "column_frequencies_hz")
    arrays, reason = read_npz_cache(path, key, fields) if use_cache else (None, "cache disabled")
    if arrays is not None and (arrays["basis"].shape[0] != n_dof
                               or arrays["basis"].shape[1] != arrays["column_frequencies_hz"].size):
        arrays, reason = None, "inconsistent shapes"
    hit = arrays is not None
    if arrays is None:
        basis, freq = _free_modes(mesh, n_modes) if mode_kind == "free" else _craig_bampton_modes(mesh, n_modes)
        arrays = {"basis": np.ascontiguousarray(basis), "column_frequencies_hz": np.asarray(freq, dtype=float)}
        if use_cache:
            write_npz_cache(path, key, arrays, fields)
    modes = RollerModes(mode_kind, n_modes, arrays["basis"], arrays["column_frequencies_hz"],
                        {"hit": hit, "path": str(path), "key": key, "rebuilt_reason": None if hit else reason})
    modes.build_time_s = time.perf_counter() - t0
    return modes


# ----------------------------------------------------------------------------
# the modal roller in a system
# ----------------------------------------------------------------------------


@dataclass
class RollerModal:
    """Handle of a modal roller added to a system (:func:`add_roller_modal`); the :class:`RollerChain` contract.

    All ``y`` arguments and fields are *global* axis coordinates
    (``origin_m[1]`` + roller frame ``y``); the axis runs through
    ``(origin_m[0], y, origin_m[2])``.

    Attributes
    ----------
    name, geometry, origin_m
        As the chain.
    mesh, modes
        :class:`RollerMesh`, :class:`RollerModes`.
    body, rigid_node, modal_node
        ``ObjectFFRFreducedOrder``, its ``NodeRigidBodyRxyz`` and ``NodeGenericODE2``.
    bodies, nodes
        ``[body]`` and ``[rigid_node, modal_node]`` (chain-like lists).
    y_bounds_m
        ``[(y_min, y_max)]``: one body.
    bearing_y_m, radius_m
        Bearing positions (global) and body outer radius.
    damping
        ``{"frequencies_hz", "zeta"}`` of the reduced body's per-mode damping.
    info
        Build facts: nodes, DOFs, interface node counts, times, cache.
    """

    name: str
    geometry: RollerGeometry
    origin_m: np.ndarray
    mesh: RollerMesh
    modes: RollerModes
    body: int
    rigid_node: int
    modal_node: int
    bearing_y_m: tuple[float, float]
    radius_m: float
    damping: dict[str, Any]
    info: dict[str, Any]
    cms: Any = field(default=None, repr=False)
    marker_nodes: str = "axis"
    _markers: dict[float, int] = field(default_factory=dict, repr=False)
    _position_markers: dict[float, int] = field(default_factory=dict, repr=False)
    _axis_nodes: dict[tuple[float, ...], int] = field(default_factory=dict, repr=False)
    _accel_state: dict[str, Any] = field(default_factory=dict, repr=False)
    _keep: list[Any] = field(default_factory=list, repr=False)

    # ---------------------------------------------------------------- facts
    @property
    def bodies(self) -> list[int]:
        return [self.body]

    @property
    def nodes(self) -> list[int]:
        return [self.rigid_node, self.modal_node]

    @property
    def mass_kg(self) -> float:
        return self.mesh.mass_kg

    @property
    def y_bounds_m(self) -> list[tuple[float, float]]:
        y0 = float(self.origin_m[1])
        return [(y0 + self.geometry.y_min_m, y0 + self.geometry.y_max_m)]

    @property
    def body_y_range_m(self) -> tuple[float, float]:
        y0 = float(self.origin_m[1])
        return (y0 + self.geometry.shoulder_y_m[0], y0 + self.geometry.shoulder_y_m[1])

    @property
    def print_y_range_m(self) -> tuple[float, float]:
        y0 = float(self.origin_m[1])
        return (y0 + self.geometry.print_width_y_m[0], y0 + self.geometry.print_width_y_m[1])

    @property
    def section_y_m(self) -> np.ndarray:
        """The mesh stations (global y): a marker there is a true cross-section."""
        return self.mesh.section_y_m + float(self.origin_m[1])

    # ---------------------------------------------------------------- interface points
    def interface_at(self, y_m: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(mesh nodes, weights, offset)`` of the axis point ``y_m`` (global); offset in the body frame.

        ``weights @ nodes + offset`` is the axis point ``(0, y - origin_y, 0)`` of the body frame.
        """
        y_local = float(y_m) - float(self.origin_m[1])
        nodes, weights = self.mesh.weights_at(y_local)
        mean = weights @ self.mesh.nodes[nodes]
        return nodes, weights, np.array([0.0, y_local, 0.0]) - mean

    def modal_matrix_at(self, y_m: float) -> np.ndarray:
        """(3, n_columns): body-frame displacement of the axis point ``y_m`` per modal coordinate."""
        nodes, weights, _ = self.interface_at(y_m)
        phi = self.modes.basis
        return np.vstack([weights @ phi[3 * nodes + c, :] for c in range(3)])

    def rotation_matrix_at(self, y_m: float) -> np.ndarray:
        """(3, n_columns): body-frame small rotation of the cross-section at ``y_m`` per modal coordinate.

        The weighted least-squares rotation of the section nodes (the map the 3D FE
        reference uses for ``seat="average"``); between two stations both sections,
        interpolated linearly like :meth:`modal_matrix_at`.
        """
        y_local = float(y_m) - float(self.origin_m[1])
        self.mesh.weights_at(y_local)  # range check
        phi = self.modes.basis
        mesh = self.mesh

        def at_station(i: int) -> np.ndarray:
            _, r = _section_maps(mesh, i)
            return r @ phi[_dof_indices(mesh.section_nodes[i]), :]

        i = mesh.section_index(y_local)
        if i is not None:
            return at_station(i)
        b = int(np.searchsorted(mesh.section_y_m, y_local))
        t = (y_local - mesh.section_y_m[b - 1]) / (mesh.section_y_m[b] - mesh.section_y_m[b - 1])
        return (1.0 - t) * at_station(b - 1) + t * at_station(b)

    def axis_node_at(self, mbs: Any, y_m: float, arm_m: Sequence[float] = (0.0, 0.0, 0.0)) -> int:
        """Index of an *axis node*: a virtual mesh node at the body-frame point ``(0, y, 0) + arm_m``.

        The node is a row block appended to the body's ``modeBasis`` and
        ``referencePositions``: its modal displacement is the section's weighted
        mean translation plus its small rotation times ``arm_m``,
        ``T + skew(R) arm``, linear in the modal coordinates like every mesh
        node. A marker or sensor on it costs one node instead of the hundreds
        of the section (which the solver would otherwise sum at every
        evaluation); to first order it moves exactly as the weighted section.
        Add axis nodes before :meth:`Assemble`; cached per point.
        """
        arm = np.asarray(arm_m, dtype=float).reshape(3)
        key = (round(float(y_m), 9), *(round(float(v), 9) for v in arm))
        if key not in self._axis_nodes:
            rows = self.modal_matrix_at(y_m) - skew(arm) @ self.rotation_matrix_at(y_m)
            basis = np.asarray(mbs.GetObjectParameter(self.body, "modeBasis"))
            ref = np.asarray(mbs.GetObjectParameter(self.body, "referencePositions"), dtype=float)
            index = basis.shape[0] // 3
            point = np.array([0.0, float(y_m) - float(self.origin_m[1]), 0.0]) + arm
            mbs.SetObjectParameter(self.body, "modeBasis", np.vstack([basis, rows]))
            mbs.SetObjectParameter(self.body, "referencePositions", np.concatenate([ref, point]))
            self._axis_nodes[key] = int(index)
        return self._axis_nodes[key]

    def marker_at(self, mbs: Any, y_m: float) -> int:
        """A ``MarkerSuperElementRigid`` at the axis point ``y_m`` (cached per position).

        ``marker_nodes == "axis"`` (default): on six axis nodes at
        ``+-radius`` along x, y and z around the point (:meth:`axis_node_at`),
        whose mean is the point and whose rigid motion is the section's
        translation and rotation. ``"mesh"``: on the weighted section nodes
        themselves (plus the marker's offset). Both give the same linearised
        system (tested); the first costs 6 nodes instead of the section's.
        """
        import exudyn.itemInterface as eii

        key = round(float(y_m), 9)
        if key not in self._markers:
            nodes, weights, offset = self.interface_at(y_m)
            if self.marker_nodes == "axis":
                a = float(self.radius_m)
                arms = [s * a * e for e in np.eye(3) for s in (1.0, -1.0)]
                nodes = np.array([self.axis_node_at(mbs, y_m, arm) for arm in arms])
                weights = np.full(len(arms), 1.0 / len(arms))
                offset = np.zeros(3)
            self._markers[key] = int(mbs.AddMarker(eii.MarkerSuperElementRigid(
                bodyNumber=self.body, meshNodeNumbers=[int(n) for n in nodes],
                weightingFactors=[float(w) for w in weights], offset=[float(v) for v in offset],
                name=f"{self.name}_axis_{key:+.6f}")))
        return self._markers[key]

    def position_marker_at(self, mbs: Any, y_m: float) -> int:
        """A ``MarkerSuperElementPosition`` at the axis point ``y_m`` (point loads, the nip springs; cached).

        One axis node (:meth:`axis_node_at`) with ``marker_nodes == "axis"``, else
        the weighted section nodes (whose mean is on the axis to mesh accuracy,
        :meth:`interface_at`; a position marker has no offset).
        """
        import exudyn.itemInterface as eii

        key = round(float(y_m), 9)
        if key not in self._position_markers:
            if self.marker_nodes == "axis":
                nodes, weights = np.array([self.axis_node_at(mbs, y_m)]), np.ones(1)
            else:
                nodes, weights, _ = self.interface_at(y_m)
            self._position_markers[key] = int(mbs.AddMarker(eii.MarkerSuperElementPosition(
                bodyNumber=self.body, meshNodeNumbers=[int(n) for n in nodes],
                weightingFactors=[float(w) for w in weights], name=f"{self.name}_point_{key:+.6f}")))
        return self._position_markers[key]

    def reference_point_m(self, y_m: float) -> np.ndarray:
        """Global reference position of the axis point ``y_m``."""
        return self.origin_m + np.array([0.0, float(y_m) - float(self.origin_m[1]), 0.0])

    def sensor_at(self, mbs: Any, y_m: float, output: str = "Acceleration") -> int:
        """A sensor (``storeInternal=True``, no file) of the axis point ``y_m`` (global x, y, z components).

        ``marker_nodes == "axis"`` (default): a ``SensorSuperElement`` on the
        axis node of ``y_m`` (:meth:`axis_node_at`; evaluated in C++, every
        output). ``"mesh"``: ``"Position"``, ``"Displacement"``, ``"Velocity"``
        from a ``SensorMarker`` on :meth:`marker_at`; ``"Acceleration"``
        (markers give none in Exudyn 1.13.6) from a Python ``SensorUserFunction``
        evaluating the exact kinematics of the
        body-frame point ``r = x + Phi q`` from the reference node and the modal
        coordinates, ``a = a0 + alpha x A r + omega x (omega x A r)
        + 2 omega x A Phi q' + A Phi q''`` (one node read per roller and time).
        """
        import exudyn as exu
        import exudyn.itemInterface as eii

        if output not in SENSOR_OUTPUTS:
            raise ModelError(f"sensor output '{output}' is not allowed; allowed: {', '.join(SENSOR_OUTPUTS)}")
        if self.marker_nodes == "axis":
            return int(mbs.AddSensor(eii.SensorSuperElement(
                bodyNumber=self.body, meshNodeNumber=self.axis_node_at(mbs, y_m),
                outputVariableType=getattr(exu.OutputVariableType, output), storeInternal=True, writeToFile=False)))
        if output != "Acceleration":
            return int(mbs.AddSensor(eii.SensorMarker(markerNumber=self.marker_at(mbs, y_m),
                                                      outputVariableType=getattr(exu.OutputVariableType, output),
                                                      storeInternal=True, writeToFile=False)))
        _, _, _ = self.interface_at(y_m)  # range check
        r0 = np.array([0.0, float(y_m) - float(self.origin_m[1]), 0.0])
        phi = self.modal_matrix_at(y_m)
        state = self._accel_state
        rigid, modal = self.rigid_node, self.modal_node
        ovt = exu.OutputVariableType

        def node_state(mbs_, t, configuration):
            if state.get("t") != t or state.get("configuration") != configuration:
                state["t"], state["configuration"] = t, configuration
                state["a0"] = np.asarray(mbs_.GetNodeOutput(rigid, ovt.Acceleration, configuration))
                state["omega"] = np.asarray(mbs_.GetNodeOutput(rigid, ovt.AngularVelocity, configuration))
                state["alpha"] = np.asarray(mbs_.GetNodeOutput(rigid, ovt.AngularAcceleration, configuration))
                state["rot"] = np.asarray(mbs_.GetNodeOutput(rigid, ovt.RotationMatrix, configuration)).reshape(3, 3)
                state["q"] = np.asarray(mbs_.GetNodeOutput(modal, ovt.Coordinates, configuration))
                state["q_t"] = np.asarray(mbs_.GetNodeOutput(modal, ovt.Coordinates_t, configuration))
                state["q_tt"] = np.asarray(mbs_.GetNodeOutput(modal, ovt.Coordinates_tt, configuration))
            return state

        def acceleration(mbs_, t, sensorNumbers, factors, configuration):  # noqa: N803 - Exudyn's interface
            s = node_state(mbs_, t, configuration)
            rot, w = s["rot"], s["omega"]
            ar = rot @ (r0 + phi @ s["q"])
            return (s["a0"] + np.cross(s["alpha"], ar) + np.cross(w, np.cross(w, ar))
                    + 2.0 * np.cross(w, rot @ (phi @ s["q_t"])) + rot @ (phi @ s["q_tt"])).tolist()

        self._keep.append(acceleration)
        return int(mbs.AddSensor(eii.SensorUserFunction(sensorNumbers=[], factors=[], storeInternal=True,
                                                        writeToFile=False, sensorUserFunction=acceleration)))

    def point_vector(self, mbs: Any, y_m: float, direction: str) -> np.ndarray:
        """Linear map from the ODE2 coordinates of the assembled system to the displacement of axis point ``y_m``.

        ``u_dir = v @ q`` to first order about the *initial* state: the point is
        ``p = p0 + A(theta) (r + Phi_y q_f)`` with ``r + Phi_y q_f`` the
        body-frame weighted section mean (plus the marker's offset), so
        ``dp = dp0 - skew(A r_q) G(theta) dtheta + A Phi_y dq_f``.

        Parameters
        ----------
        mbs
            The assembled system containing this roller.
        y_m
            Axis position (global).
        direction
            ``"x"``, ``"y"`` or ``"z"``.

        Returns
        -------
        numpy.ndarray
            Shape ``(mbs.systemData.ODE2Size(),)``.
        """
        import exudyn as exu

        from flexmbs.models.roller_chain import check_point_vector_request, rigid_point_jacobian

        d = check_point_vector_request(mbs, direction, self.name)
        phi = self.modal_matrix_at(y_m)
        r0 = np.array([0.0, float(y_m) - float(self.origin_m[1]), 0.0])
        q_modal = np.asarray(mbs.GetNodeOutput(self.modal_node, exu.OutputVariableType.Coordinates,
                                               configuration=exu.ConfigurationType.Initial))
        rot, jac_rigid = rigid_point_jacobian(mbs, self.rigid_node, r0 + phi @ q_modal)
        out = np.zeros(int(mbs.systemData.ODE2Size()))
        i_r = int(mbs.GetNodeODE2Index(self.rigid_node))
        i_m = int(mbs.GetNodeODE2Index(self.modal_node))
        out[i_r:i_r + 6] = jac_rigid[d]
        out[i_m:i_m + phi.shape[1]] = (rot @ phi)[d]
        return out


_FFRF_FIELDS = ("massMatrixReduced", "stiffnessMatrixReduced", "infoList", "xRef", "inertiaLocal", "Mtt", "totalMass",
                "chiU", "chiUtilde", "mPsiTildePsi", "mPsiTildePsiTilde", "mPhitTPsi", "mPhitTPsiTilde",
                "mXRefTildePsi", "mXRefTildePsiTilde")


def ffrf_interface(mesh: RollerMesh, modes: RollerModes, fem: Any, use_cache: bool = True) -> tuple[Any, dict[str, Any]]:
    """Exudyn's ``ObjectFFRFreducedOrderInterface`` of a mode basis (Rxyz reference node), cached.

    Its constructor projects the FE mass matrix on the skew matrices of every
    node and mode column in Python (about 0.9 s per roller on the default
    mesh); the resulting invariants (``GetDictionary``, without the mode basis,
    which the mode cache holds) are stored with the mode basis' key and
    restored with ``SetWithDictionary``.

    Returns
    -------
    (interface, cache_info)
    """
    import exudyn as exu
    from exudyn.FEM import ObjectFFRFreducedOrderInterface

    key = _sha({"modes": modes.cache_info.get("key"), "n_columns": modes.n_columns, "node": "RotationRxyz",
                "versions": _versions()})
    path = cache_dir() / "roller_ffrf" / f"{key}.npz"
    arrays, reason = read_npz_cache(path, key, _FFRF_FIELDS) if use_cache and modes.cache_info.get("key") else (
        None, "cache disabled")
    if arrays is not None and (arrays["massMatrixReduced"].shape != (modes.n_columns, modes.n_columns)
                               or arrays["xRef"].size != 3 * mesh.n_nodes):
        arrays, reason = None, "inconsistent shapes"
    if arrays is not None:
        cms = ObjectFFRFreducedOrderInterface()
        data = {k: arrays[k] for k in _FFRF_FIELDS}
        data["infoList"] = [int(v) for v in arrays["infoList"]]
        data.update({"modeBasis": modes.basis, "trigList": fem.GetSurfaceTriangles6() or fem.GetSurfaceTriangles(),
                     "postProcessingModes": fem.postProcessingModes,
                     "rigidBodyNodeType": str(exu.NodeType.RotationRxyz), "totalMass": float(arrays["totalMass"])})
        cms.SetWithDictionary(data)
        return cms, {"hit": True, "path": str(path), "key": key, "rebuilt_reason": None}
    cms = ObjectFFRFreducedOrderInterface(fem, rigidBodyNodeType=exu.NodeType.RotationRxyz)
    if use_cache and modes.cache_info.get("key"):
        d = cms.GetDictionary()
        write_npz_cache(path, key, {k: np.asarray(d[k], dtype=np.int64 if k == "infoList" else float)
                                    for k in _FFRF_FIELDS}, _FFRF_FIELDS)
    return cms, {"hit": False, "path": str(path), "key": key, "rebuilt_reason": reason}


def stiffness_proportional_damping(mass: np.ndarray, stiffness: np.ndarray, beta_s: float
                                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``D = beta K`` of a reduced body (the chain's damping law), with its modal frequencies and ratios.

    Returns
    -------
    damping, frequencies_hz, zeta
        ``beta K``, the reduced body's modal frequencies and ``zeta_k = beta omega_k / 2``.
    """
    import scipy.linalg

    w2 = scipy.linalg.eigh(stiffness, mass, eigvals_only=True)
    omega = np.sqrt(np.abs(w2))
    k = np.asarray(stiffness, dtype=float)
    return float(beta_s) * 0.5 * (k + k.T), omega / (2.0 * math.pi), 0.5 * float(beta_s) * omega


def add_roller_modal(
    mbs: Any,
    params: ParameterSet,
    n_modes: int = DEFAULT_N_MODES,
    mode_kind: str = "craig_bampton",
    mesh_size_m: float | None = None,
    origin_m: Sequence[float] = (0.0, 0.0, 0.0),
    name: str = "press",
    *,
    section_y_m: Sequence[float] = (),
    mesh_preset: str | None = None,
    mesh_order: int = 2,
    damping_ratio: float | Sequence[float] | None = None,
    marker_nodes: str = "axis",
    use_cache: bool = True,
    show_graphics: bool = False,
) -> RollerModal:
    """Add a roller as a modal FFRF body to an existing system (no loads, no supports, not assembled).

    Parameters
    ----------
    mbs
        Exudyn ``MainSystem``.
    params
        Roller parameter set (``roller_press_cylinder``, ``roller_anilox`` or a user file).
    n_modes
        Retained eigenmodes (Craig-Bampton: fixed-interface modes on top of the 6 static modes; free: elastic modes).
    mode_kind
        ``"craig_bampton"`` (default) or ``"free"``.
    mesh_size_m, mesh_preset, mesh_order
        Mesh (:func:`build_roller_mesh`); None: the module's :data:`DEFAULT_MESH_SIZE_M`,
        :data:`DEFAULT_MESH_PRESET` at call time (0.06 m, ``"coarse"``: about 14 000 nodes
        on the press cylinder).
    origin_m
        Global position of the roller centre; the axis is parallel to y.
    name
        Roller name (item names, messages).
    section_y_m
        Extra section stations, *global* y (e.g. the nip spring positions).
    damping_ratio
        Per-mode damping ratio(s) of the reduced body, in its frequency order
        (last value repeated); None: the chain's law ``D = beta K`` on the reduced
        body (``chain_damping_beta_s``; ``zeta_k = beta omega_k / 2``, module docstring).
    marker_nodes
        ``"axis"`` (default): markers and sensors on virtual axis nodes
        (:meth:`RollerModal.axis_node_at`; one node per point, fast) or
        ``"mesh"``: on the weighted section nodes (the interface as meshed;
        same linearised system, tens of times slower in a transient with many
        interface points).
    use_cache
        Use the disk cache for mesh and modes.
    show_graphics
        Draw the mesh surface (the renderer only).

    Returns
    -------
    RollerModal
    """
    import exudyn as exu

    from flexmbs.models.arm_flexible import modal_damping_matrix

    t0 = time.perf_counter()
    origin = np.asarray(origin_m, dtype=float).reshape(-1)
    if origin.size != 3 or not np.all(np.isfinite(origin)):
        raise ModelError(f"{name}: origin_m must be 3 finite numbers, got {origin_m!r}")
    if marker_nodes not in MARKER_NODES:
        raise ModelError(f"{name}: marker_nodes = {marker_nodes!r} is not allowed; allowed: {', '.join(MARKER_NODES)}")
    extra = [float(y) - float(origin[1]) for y in section_y_m]
    mesh_size_m = DEFAULT_MESH_SIZE_M if mesh_size_m is None else mesh_size_m
    mesh_preset = DEFAULT_MESH_PRESET if mesh_preset is None else mesh_preset
    mesh = build_roller_mesh(params, extra, mesh_size_m, mesh_preset, mesh_order, use_cache)
    modes = build_roller_modes(mesh, mode_kind, n_modes, use_cache)
    t_fe = time.perf_counter()
    fem = mesh.fem(modes.basis)
    if not show_graphics:
        fem.surface = [{"Name": "meshSurface", "Trigs": np.zeros((0, 3), dtype=np.int64)}]
    cms, ffrf_cache = ffrf_interface(mesh, modes, fem, use_cache)
    item = cms.AddObjectFFRFreducedOrder(mbs, positionRef=[float(v) for v in origin], name=name,
                                         color=[0.6, 0.6, 0.65, 1.0])
    geometry = mesh.geometry
    if damping_ratio is None:
        damp, freq_hz, zeta = stiffness_proportional_damping(cms.massMatrixReduced, cms.stiffnessMatrixReduced,
                                                             float(params["chain_damping_beta_s"]))
    else:
        damp, freq_hz, zeta = modal_damping_matrix(cms.massMatrixReduced, cms.stiffnessMatrixReduced, damping_ratio)
    if np.any(zeta > 0):
        dmc = exu.MatrixContainer()
        dmc.SetWithDenseMatrix(damp, useDenseMatrix=True)
        mbs.SetObjectParameter(item["oFFRFreducedOrder"], "dampingMatrixReduced", dmc)
    seats = mesh.seat_indices()
    info = {
        "mesh_nodes": mesh.n_nodes,
        "fe_dofs": 3 * mesh.n_nodes,
        "mode_kind": mode_kind,
        "n_modes": int(n_modes),
        "n_modal_coordinates": modes.n_columns,
        "mesh": dict(mesh.options),
        "seat_interface_nodes": [int(mesh.section_nodes[i].size) for i in seats],
        "section_interface_nodes": [int(n.size) for n in mesh.section_nodes],
        "column_frequencies_hz": [None if not np.isfinite(f) else float(f) for f in modes.column_frequencies_hz],
        "mesh_cache": dict(mesh.cache_info),
        "modes_cache": dict(modes.cache_info),
        "ffrf_cache": ffrf_cache,
        "mesh_time_s": mesh.build_time_s,
        "modes_time_s": modes.build_time_s,
        "ffrf_time_s": time.perf_counter() - t_fe,
    }
    roller = RollerModal(
        name=name, geometry=geometry, origin_m=origin, mesh=mesh, modes=modes, body=int(item["oFFRFreducedOrder"]),
        rigid_node=int(item["nRigidBody"]), modal_node=int(item["nGenericODE2"]),
        bearing_y_m=(float(geometry.bearing_y_m[0] + origin[1]), float(geometry.bearing_y_m[1] + origin[1])),
        radius_m=geometry.body_outer_radius_m,
        damping={"frequencies_hz": freq_hz.tolist(), "zeta": zeta.tolist()}, info=info, cms=cms,
        marker_nodes=marker_nodes,
    )
    info["build_time_s"] = time.perf_counter() - t0
    return roller


# ----------------------------------------------------------------------------
# 3D FE reference and mode classification
# ----------------------------------------------------------------------------


def _section_maps(mesh: RollerMesh, i: int) -> tuple[np.ndarray, np.ndarray]:
    """(3, 3m) translation and (3, 3m) rotation maps of station ``i``'s m nodes (weighted mean, least squares)."""
    nodes, w = mesh.section_nodes[i], mesh.section_weights[i]
    pos = mesh.nodes[nodes]
    p = pos - w @ pos
    j = np.einsum("i,ij,ik->jk", w, p, p)
    inertia_inv = np.linalg.inv(np.trace(j) * np.eye(3) - j)
    m = nodes.size
    t = np.zeros((3, 3 * m))
    r = np.zeros((3, 3 * m))
    for a in range(m):
        t[:, 3 * a:3 * a + 3] = w[a] * np.eye(3)
        r[:, 3 * a:3 * a + 3] = w[a] * inertia_inv @ skew(p[a])
    return t, r


def _dof_indices(nodes: np.ndarray) -> np.ndarray:
    return (3 * nodes[:, None] + np.arange(3)[None, :]).reshape(-1)


@dataclass
class FEModes:
    """Eigenmodes of the full 3D FE model.

    Attributes
    ----------
    frequencies_hz
        Ascending (free-free: the 6 rigid-body modes removed).
    axis_displacement
        ``(n_stations, 3, n_modes)`` weighted section-mean displacement of each mode (M-normalised).
    info
        ``n_dof``, ``seat``, ``solve_time_s``.
    """

    frequencies_hz: np.ndarray
    axis_displacement: np.ndarray
    info: dict[str, Any]


def fe_reference_modes(mesh: RollerMesh, n: int = 12, bearing_stiffness: Sequence[np.ndarray] | None = None,
                       seat: str = "average") -> FEModes:
    """Full 3D FE eigenmodes of ``mesh``, free-free or on bearing springs at the two seats.

    Parameters
    ----------
    mesh
        The meshed roller.
    n
        Modes returned.
    bearing_stiffness
        None: free-free. Else two 6x6 stiffness matrices (global axes,
        ``[u_x, u_y, u_z, phi_x, phi_y, phi_z]``, e.g. from
        :func:`flexmbs.models.bearings.bearing_stiffness_matrices`), one per seat.
    seat
        ``"average"``: the spring acts on the seat's weighted mean translation
        and least-squares rotation (as the MBS bearing on the marker);
        ``"rigid"``: the seat section moves rigidly (RBE2) and the spring acts
        on that motion.
    """
    if seat not in ("average", "rigid"):
        raise ModelError(f"seat '{seat}' is not allowed; allowed: average, rigid")
    if int(n) != n or n < 1:
        raise ModelError(f"n = {n!r}; must be an integer >= 1")
    t0 = time.perf_counter()
    k, m = mesh.stiffness.tocsr(), mesh.mass.tocsr()
    n3 = k.shape[0]
    transform = None
    if bearing_stiffness is not None:
        mats = [np.asarray(b, dtype=float) for b in bearing_stiffness]
        if len(mats) != 2 or any(b.shape != (6, 6) for b in mats):
            raise ModelError("bearing_stiffness: need two 6x6 matrices (one per seat)")
        seats = mesh.seat_indices()
        if seat == "average":
            for i, kb in zip(seats, mats):
                k = k + _seat_spring(mesh, i, kb, 0, n3)
        else:
            seat_dofs = np.concatenate([_dof_indices(mesh.section_nodes[i]) for i in seats])
            free = np.setdiff1d(np.arange(n3), seat_dofs)
            n_red = free.size + 12
            rows = [int(f) for f in free]  # free DOFs keep their own column
            cols = list(range(free.size))
            vals = [1.0] * free.size
            for s_i, i in enumerate(seats):
                nodes, w = mesh.section_nodes[i], mesh.section_weights[i]
                centre = w @ mesh.nodes[nodes]
                for a, node in enumerate(nodes):
                    jac = np.hstack([np.eye(3), -skew(mesh.nodes[node] - centre)])  # u = u_c + theta x p
                    for c in range(3):
                        for col in range(6):
                            if jac[c, col] != 0.0:
                                rows.append(3 * int(node) + c)
                                cols.append(free.size + 6 * s_i + col)
                                vals.append(float(jac[c, col]))
            transform = sp.csr_matrix((vals, (rows, cols)), shape=(n3, n_red))
            k = (transform.T @ k @ transform).tocsr()
            m = (transform.T @ m @ transform).tocsr()
            kb_full = sp.lil_matrix((n_red, n_red))
            for s_i, kb in enumerate(mats):
                o = free.size + 6 * s_i
                kb_full[o:o + 6, o:o + 6] = kb
            k = k + kb_full.tocsr()
    free_free = bearing_stiffness is None
    n_rigid = 6 if free_free else 0
    lam, vec = _shift_invert_eigs(k, m, int(n) + n_rigid, -(2.0 * math.pi) ** 2)
    f = np.sqrt(np.abs(lam)) / (2.0 * math.pi)
    if free_free and (f[5] > 1.0 or f[6] < 10.0):
        raise ModelError(f"{mesh.name}: expected 6 rigid-body modes below 1 Hz free-free, got {np.round(f[:8], 3).tolist()}")
    vec = vec[:, n_rigid:]
    if transform is not None:
        vec = transform @ vec
    axis = np.zeros((mesh.section_y_m.size, 3, vec.shape[1]))
    for i in range(mesh.section_y_m.size):
        nodes, w = mesh.section_nodes[i], mesh.section_weights[i]
        for c in range(3):
            axis[i, c] = w @ vec[3 * nodes + c, :]
    return FEModes(f[n_rigid:], axis, {"n_dof": int(k.shape[0]), "seat": seat if not free_free else "free",
                                       "solve_time_s": time.perf_counter() - t0})


@dataclass
class FEUnitModes:
    """Eigenmodes of several rollers' full 3D FE models coupled by bearing and nip springs.

    Attributes
    ----------
    frequencies_hz
        Ascending.
    axis_displacement
        Per roller, ``(n_stations, 3, n_modes)`` weighted section-mean displacement
        (the rollers' own station lists, roller frame ``y``).
    info
        ``n_dof``, ``solve_time_s``, ``n_nip_springs``.
    """

    frequencies_hz: np.ndarray
    axis_displacement: list[np.ndarray]
    info: dict[str, Any]


def _seat_spring(mesh: RollerMesh, i: int, kb: np.ndarray, offset: int, n_total: int):
    """Sparse ``B^T K_b B`` of a 6x6 spring on station ``i``'s weighted mean translation and rotation."""
    tt, rr = _section_maps(mesh, i)
    dofs = offset + _dof_indices(mesh.section_nodes[i])
    b = np.vstack([tt, rr])
    rows, cols = np.meshgrid(dofs, dofs, indexing="ij")
    return sp.csr_matrix(((b.T @ kb @ b).ravel(), (rows.ravel(), cols.ravel())), shape=(n_total, n_total))


def fe_reference_unit_modes(meshes: Sequence[RollerMesh], bearing_stiffness: Sequence[Sequence[np.ndarray]],
                            nip_springs: Sequence[tuple[float, float, float]], n: int = 12,
                            direction: str = "x") -> FEUnitModes:
    """Full 3D FE eigenmodes of rollers on their bearings, coupled by linear nip springs (the in-contact reference).

    The rollers keep their own frames (they are parallel and only translated,
    so the global axes are the same). Each bearing spring acts on its seat's
    weighted mean translation and least-squares rotation (``seat="average"``
    of :func:`fe_reference_modes`); each nip spring of stiffness ``k`` acts on
    the ``direction`` component of the weighted section means of the two
    rollers, ``k (u_0 - u_1)^2 / 2``, as the multibody nip spring between the
    two axis markers does to first order (its geometric stiffness ``F/L``
    across the line, about 1e-4 of the bearings', is left out).

    Parameters
    ----------
    meshes
        Two (or more) meshed rollers; the nip positions must be mesh stations.
    bearing_stiffness
        Per roller, two 6x6 matrices (one per seat; :func:`fe_reference_modes`).
    nip_springs
        ``(y_0, y_1, k)``: station ``y`` (roller frame) on roller 0 and on roller 1, and the
        tangent stiffness [N/m] (e.g. the nip law's slope at the static overlap).
    n
        Modes returned.
    direction
        The nip line, ``"x"`` (default).
    """
    if len(meshes) != 2 or len(bearing_stiffness) != 2:
        raise ModelError("fe_reference_unit_modes: need two meshes and two pairs of bearing matrices")
    if direction not in _DIRECTIONS:
        raise ModelError(f"direction '{direction}' is not allowed; allowed: x, y, z")
    if int(n) != n or n < 1:
        raise ModelError(f"n = {n!r}; must be an integer >= 1")
    t0 = time.perf_counter()
    sizes = [3 * m.n_nodes for m in meshes]
    offsets = [0, sizes[0]]
    n_total = sum(sizes)
    k = sp.block_diag([m.stiffness for m in meshes], format="csr")
    mass = sp.block_diag([m.mass for m in meshes], format="csr")
    for mesh, mats, off in zip(meshes, bearing_stiffness, offsets):
        mats = [np.asarray(b, dtype=float) for b in mats]
        if len(mats) != 2 or any(b.shape != (6, 6) for b in mats):
            raise ModelError(f"{mesh.name}: bearing_stiffness needs two 6x6 matrices (one per seat)")
        for i, kb in zip(mesh.seat_indices(), mats):
            k = k + _seat_spring(mesh, i, kb, off, n_total)
    c = _DIRECTIONS[direction]
    for y0, y1, k_n in nip_springs:
        g = sp.lil_matrix((1, n_total))
        for sign, mesh, off, y in ((1.0, meshes[0], offsets[0], y0), (-1.0, meshes[1], offsets[1], y1)):
            i = mesh.section_index(float(y))
            if i is None:
                raise ModelError(f"{mesh.name}: nip spring at y = {y:g} m is not a mesh station")
            nodes, w = mesh.section_nodes[i], mesh.section_weights[i]
            for node, wi in zip(nodes, w):
                g[0, off + 3 * int(node) + c] += sign * wi
        g = g.tocsr()
        k = k + float(k_n) * (g.T @ g)
    lam, vec = _shift_invert_eigs(k.tocsr(), mass, int(n), -(2.0 * math.pi) ** 2)
    f = np.sqrt(np.abs(lam)) / (2.0 * math.pi)
    axes = []
    for mesh, off in zip(meshes, offsets):
        axis = np.zeros((mesh.section_y_m.size, 3, vec.shape[1]))
        for i in range(mesh.section_y_m.size):
            nodes, w = mesh.section_nodes[i], mesh.section_weights[i]
            for cc in range(3):
                axis[i, cc] = w @ vec[off + 3 * nodes + cc, :]
        axes.append(axis)
    return FEUnitModes(f, axes, {"n_dof": int(n_total), "solve_time_s": time.perf_counter() - t0,
                                 "n_nip_springs": len(nip_springs)})


def bending_frequencies_hz(frequencies_hz: np.ndarray, axis_displacement: np.ndarray, pair_tolerance: float = 0.01,
                           min_hz: float = 0.0) -> np.ndarray:
    """Bending frequencies, one per degenerate x/z pair.

    A mode is a bending mode when its axis points move mostly sideways
    (``sum u_x^2 + u_z^2 > sum u_y^2``) and noticeably (more than 1e-3 of the
    largest sideways motion of any mode: torsion leaves the section means at
    rest). Consecutive bending frequencies within ``pair_tolerance`` (relative)
    form one pair and are reported by their mean.

    Parameters
    ----------
    frequencies_hz
        ``(n,)`` ascending.
    axis_displacement
        ``(n_points, 3, n)`` axis-point displacements of mass-normalised modes.
    """
    f = np.asarray(frequencies_hz, dtype=float)
    a = np.asarray(axis_displacement, dtype=float)
    lateral = (a[:, 0, :] ** 2 + a[:, 2, :] ** 2).sum(axis=0)
    axial = (a[:, 1, :] ** 2).sum(axis=0)
    big = lateral.max() if lateral.size else 0.0
    chosen = [fj for fj, lj, yj in zip(f, lateral, axial) if lj > yj and lj > 1e-3 * big and fj >= min_hz]
    out: list[list[float]] = []
    for fj in chosen:
        if out and abs(fj - out[-1][0]) <= pair_tolerance * out[-1][0]:
            out[-1].append(fj)
        else:
            out.append([fj])
    return np.array([float(np.mean(g)) for g in out])


def modal_roller_modes(mbs: Any, roller: RollerModal, n: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Undamped modes of an assembled system with a modal roller: ``(frequencies_hz, axis displacement)``.

    The system's linearised ``M, K`` (:func:`flexmbs.models.linearize.linearized_matrices`),
    dense generalized eigenproblem; the axis displacement of each M-normalised
    mode at the roller's stations (global y) via :meth:`RollerModal.point_vector`.
    Zero (rigid) modes are included (free-free: 6 near 0 Hz).
    """
    import scipy.linalg

    from flexmbs.models.linearize import linearized_matrices

    m, k, _ = linearized_matrices(mbs)
    lam, vec = scipy.linalg.eigh(k, m)
    f = np.sqrt(np.abs(lam)) / (2.0 * math.pi)
    order = np.argsort(f)
    f, vec = f[order], vec[:, order]
    if n is not None:
        f, vec = f[:n], vec[:, :n]
    ys = roller.section_y_m
    pv = np.array([[roller.point_vector(mbs, y, d) for d in "xyz"] for y in ys])  # (k, 3, n_ode2)
    return f, pv @ vec

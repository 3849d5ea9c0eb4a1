"""Finite-element links: netgen mesh, FE matrices and reduced mode bases, cached on disk.

A link is a rectangular bar in its own (body) frame: length ``L`` along local x
(``0 <= x <= L``), in-plane thickness ``h`` along local y (``|y| <= h/2``) and
out-of-plane width ``b`` along local z (``|z| <= b/2``). The end faces are named
``"proximal"`` (x = 0) and ``"distal"`` (x = L); the centre of the proximal face is
the body-frame origin. The mesh is made with ``netgen.occ`` (second-order
tetrahedra by default; first order locks in shear, EXUDYN_NOTES.md) and imported
with ``FEMinterface.ImportMeshFromNGsolve``; the interface node sets and their
area weights come from the *named faces* (``GetBoundaryNodeSetsAsLists``), never
from geometric node queries.

Mode bases (``interface``):

``"clamped_free"``
    Eigenmodes of the link with every node of the proximal face fixed
    (Exudyn's Hurty-Craig-Bampton routine with the proximal face as the only
    boundary and its rigid-body static modes excluded: what remains are the
    fixed-interface eigenmodes).
``"craig_bampton"``
    Hurty-Craig-Bampton: rigid (RBE2) interfaces at the proximal and the distal
    face; the proximal face is the reference (its rigid-body modes are
    excluded, so it is clamped in the body frame), the distal face contributes
    its 6 static constraint modes (3 translations, 3 rotations), and the
    fixed-interface eigenmodes have both faces fixed.

Mode selection (``keep``): the planar arm moves in the body x-y plane, so by
default (``keep="in_plane"``) only *in-plane bending* modes are retained:
eigenmodes whose displacement is dominantly along local y (kinetic-energy share
of the y component > 0.8), and, for Craig-Bampton, the two in-plane static modes
of the distal face (translation along y and rotation about z). Out-of-plane
bending, torsion and axial modes are dropped: the joints keep the arm in plane,
gravity and torques act in plane, and for a linear structure that is symmetric
about its x-y plane the in-plane and out-of-plane fields do not couple (axial
modes are stiff, 4.98 kHz for link 1). ``n_modes`` counts the retained in-plane
bending *eigenmodes*; Craig-Bampton bases carry the 2 static modes on top.
``keep="bending"`` also retains out-of-plane bending (along z; the two
out-of-plane static modes for Craig-Bampton) with ``n_modes`` counting the
bending eigenmodes of both directions in frequency order; ``keep="all"`` keeps
the first ``n_modes`` eigenmodes of any kind (and all 6 static modes).

Eigenvector signs from ARPACK are random; each eigenmode is scaled to unit
modal mass (as Exudyn returns it) and its sign is fixed so that its largest
displacement component is positive, so a rebuilt basis is reproducible.

Cache: every built :class:`LinkFE` is stored as a plain ``.npz`` (no pickled
objects) in ``$FLEXMBS_CACHE_DIR`` (default ``~/.cache/flexmbs``), folder ``fe``,
named by the sha256 of all inputs (geometry, material, mesh size and order,
interface, ``keep``, ``n_modes``, :data:`CODE_VERSION` and the Exudyn/netgen
versions). Files are written to a temporary name and moved into place with
``os.replace`` (atomic on POSIX), and they carry a sha256 of their content: a
file that fails to load, has the wrong key or a wrong checksum is rebuilt and
overwritten, never trusted.
"""

from __future__ import annotations

import hashlib
import json
import os
import tempfile
import time
import zipfile
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from flexmbs.models.base import ModelError

__all__ = [
    "CODE_VERSION",
    "cache_versions",
    "BarSpec",
    "LinkFE",
    "bar_spec_from_geometry",
    "build_link_fe",
    "cache_dir",
    "classify_modes",
    "mesh_bar",
    "read_npz_cache",
    "write_npz_cache",
]

#: Bump when meshing, mode computation or selection changes: it is part of the cache key.
CODE_VERSION = "flexmbs-fe-1"

INTERFACES = ("clamped_free", "craig_bampton")
KEEPS = ("in_plane", "bending", "all")
BOUNDARY_NAMES = ("proximal", "distal")
#: Kinetic-energy share of one displacement component above which a mode is called
#: bending (y or z) or axial (x); anything else (torsion, mixed) is "other".
DIRECTION_SHARE = 0.8
#: Craig-Bampton static modes of the distal face, in Exudyn's column order.
STATIC_KINDS = ("static_tx", "static_ty", "static_tz", "static_rx", "static_ry", "static_rz")
_STATIC_KEEP = {
    "in_plane": ("static_ty", "static_rz"),
    "bending": ("static_ty", "static_rz", "static_tz", "static_ry"),
    "all": STATIC_KINDS,
}
_EIGEN_KEEP = {"in_plane": ("bending_y",), "bending": ("bending_y", "bending_z"), "all": None}


@dataclass(frozen=True)
class BarSpec:
    """Inputs of one meshed bar (SI units).

    Parameters
    ----------
    length_m, thickness_m, width_m
        ``L`` (local x), in-plane thickness ``h`` (local y), out-of-plane width ``b`` (local z).
    density_kg_per_m3, youngs_modulus_pa, poisson_ratio
        Isotropic linear-elastic material.
    mesh_size_m
        netgen ``maxh``.
    mesh_order
        1 or 2 (second-order tetrahedra, default).
    """

    length_m: float
    thickness_m: float
    width_m: float
    density_kg_per_m3: float
    youngs_modulus_pa: float
    poisson_ratio: float
    mesh_size_m: float = 0.010
    mesh_order: int = 2

    def __post_init__(self) -> None:
        for name in ("length_m", "thickness_m", "width_m", "density_kg_per_m3", "youngs_modulus_pa", "mesh_size_m"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and np.isfinite(v) and v > 0):
                raise ModelError(f"bar {name} = {v!r}; must be a finite number > 0")
        if not (0.0 <= self.poisson_ratio < 0.5):
            raise ModelError(f"bar poisson_ratio = {self.poisson_ratio}; must be in [0, 0.5)")
        if self.mesh_order not in (1, 2):
            raise ModelError(f"bar mesh_order = {self.mesh_order}; allowed: 1, 2")

    def to_dict(self) -> dict[str, float]:
        return {k: float(v) if k != "mesh_order" else int(v) for k, v in asdict(self).items()}


def bar_spec_from_geometry(geometry: Any, mesh_size_m: float = 0.010, mesh_order: int = 2) -> BarSpec:
    """:class:`BarSpec` of an :class:`~flexmbs.models.arm_common.LinkGeometry`."""
    return BarSpec(
        length_m=geometry.length_m,
        thickness_m=geometry.thickness_in_plane_m,
        width_m=geometry.width_out_of_plane_m,
        density_kg_per_m3=geometry.density_kg_per_m3,
        youngs_modulus_pa=geometry.youngs_modulus_pa,
        poisson_ratio=geometry.poisson_ratio,
        mesh_size_m=mesh_size_m,
        mesh_order=mesh_order,
    )


@dataclass
class LinkFE:
    """A meshed link with its retained mode basis (what the FFRF body needs).

    Attributes
    ----------
    spec, interface, keep, n_modes
        The inputs.
    fem
        ``exudyn.FEM.FEMinterface`` with nodes, M, K, surface, node sets and
        ``modeBasis`` = the retained modes only.
    mode_kinds
        Kind of each retained column: ``"bending_y"`` (in-plane), ``"bending_z"``,
        ``"axial"``, ``"other"`` for eigenmodes, ``"static_ty"`` ... for
        Craig-Bampton static modes.
    column_frequencies_hz
        Fixed-interface eigenfrequency of each eigenmode column (NaN for static modes).
    frequencies_hz
        Eigenfrequencies of the reduced link (reduced K, M) with the proximal
        face clamped: the link's own clamped-free frequencies as its basis sees them.
    proximal_nodes, proximal_weights, distal_nodes, distal_weights
        Interface node numbers and normalised area weights of the named faces.
    cache_info
        ``{"hit": bool, "path": str, "key": str, "rebuilt_reason": str | None}``.
    build_time_s
        Wall time of this call (load or build).
    """

    spec: BarSpec
    interface: str
    keep: str
    n_modes: int
    fem: Any
    mode_kinds: tuple[str, ...]
    column_frequencies_hz: np.ndarray
    frequencies_hz: np.ndarray
    proximal_nodes: np.ndarray
    proximal_weights: np.ndarray
    distal_nodes: np.ndarray
    distal_weights: np.ndarray
    cache_info: dict[str, Any] = field(default_factory=dict)
    build_time_s: float = 0.0

    @property
    def n_nodes(self) -> int:
        return int(self.fem.NumberOfNodes())

    @property
    def mode_basis(self) -> np.ndarray:
        """(3 n_nodes, n_columns) retained modes, node-interleaved x, y, z."""
        return np.asarray(self.fem.modeBasis["matrix"])

    def reduced_matrices(self) -> tuple[np.ndarray, np.ndarray]:
        """Reduced (M, K) of the retained basis, body-fixed, flexible part only."""
        phi = self.mode_basis
        m = phi.T @ (self.fem.GetMassMatrix(sparse=True) @ phi)
        k = phi.T @ (self.fem.GetStiffnessMatrix(sparse=True) @ phi)
        return 0.5 * (m + m.T), 0.5 * (k + k.T)

    def face_displacement_matrix(self, face: str) -> np.ndarray:
        """(3, n_columns): weighted mean displacement of a named face per modal coordinate."""
        nodes, weights = self._face(face)
        phi = self.mode_basis
        out = np.zeros((3, phi.shape[1]))
        for c in range(3):
            out[c] = weights @ phi[3 * nodes + c, :]
        return out

    def face_rotation_matrix(self, face: str) -> np.ndarray:
        """(3, n_columns): small rotation vector of a named face per modal coordinate.

        The weighted least-squares rigid rotation of the face nodes (the
        "inertia concept" of ``MarkerSuperElementRigid``):
        ``theta = J^-1 sum_i w_i p_i x u_i`` with ``p_i`` the node position
        relative to the weighted face centre and ``J = sum_i w_i (|p_i|^2 I - p_i p_i^T)``.
        Exact for a rigid (RBE2) face, the face-average section rotation otherwise.
        """
        nodes, weights = self._face(face)
        pos = np.asarray(self.fem.GetNodePositionsAsArray())[nodes]
        p = pos - weights @ pos
        j = np.einsum("i,ij,ik->jk", weights, p, p)
        inertia = np.trace(j) * np.eye(3) - j
        phi = self.mode_basis
        out = np.zeros((3, phi.shape[1]))
        for c in range(phi.shape[1]):
            u = phi[:, c].reshape(-1, 3)[nodes]
            out[:, c] = np.linalg.solve(inertia, weights @ np.cross(p, u))
        return out

    def _face(self, face: str) -> tuple[np.ndarray, np.ndarray]:
        if face == "proximal":
            return self.proximal_nodes, self.proximal_weights
        if face == "distal":
            return self.distal_nodes, self.distal_weights
        raise ModelError(f"unknown face '{face}'; allowed: proximal, distal")


def cache_dir() -> Path:
    """The cache folder: ``$FLEXMBS_CACHE_DIR`` or ``~/.cache/flexmbs``."""
    return Path(os.environ.get("FLEXMBS_CACHE_DIR", os.path.join(os.path.expanduser("~"), ".cache", "flexmbs")))


def cache_versions(code_version: str = CODE_VERSION) -> dict[str, str]:
    """Exudyn and netgen versions and a code version: part of every FE cache key (a new release rebuilds)."""
    import exudyn

    try:
        import netgen

        ng = getattr(netgen, "__version__", "unknown")
    except ImportError:  # pragma: no cover - ngsolve is a dependency
        ng = "missing"
    return {"exudyn": exudyn.__version__, "netgen": str(ng), "code": code_version}


def _cache_key(spec: BarSpec, interface: str, keep: str, n_modes: int) -> str:
    payload = {"spec": spec.to_dict(), "interface": interface, "keep": keep, "n_modes": int(n_modes), "versions": cache_versions()}
    return hashlib.sha256(json.dumps(payload, sort_keys=True).encode()).hexdigest()


def mesh_bar(spec: BarSpec):
    """netgen/NGsolve mesh of the bar with named faces ``proximal`` (x = 0) and ``distal`` (x = L)."""
    import ngsolve as ngs
    from netgen.occ import X, Box, OCCGeometry, Pnt

    h, b, length = spec.thickness_m, spec.width_m, spec.length_m
    box = Box(Pnt(0.0, -0.5 * h, -0.5 * b), Pnt(length, 0.5 * h, 0.5 * b))
    box.faces.Min(X).name = "proximal"
    box.faces.Max(X).name = "distal"
    return ngs.Mesh(OCCGeometry(box).GenerateMesh(maxh=spec.mesh_size_m))


def _import_fem(spec: BarSpec):
    from exudyn.FEM import FEMinterface

    mesh = mesh_bar(spec)
    fem = FEMinterface()
    fem.ImportMeshFromNGsolve(
        mesh,
        density=spec.density_kg_per_m3,
        youngsModulus=spec.youngs_modulus_pa,
        poissonsRatio=spec.poisson_ratio,
        meshOrder=spec.mesh_order,
        boundaryNamesList=list(BOUNDARY_NAMES),
    )
    names = [s["Name"] for s in fem.nodeSets if s.get("type") == "boundary"]
    nodes, weights = fem.GetBoundaryNodeSetsAsLists()
    sets = dict(zip(names, zip(nodes, weights)))
    for name in BOUNDARY_NAMES:
        if name not in sets or len(sets[name][0]) < 3:
            raise ModelError(f"mesh of bar {spec}: named face '{name}' has no interface nodes")
    return fem, sets


def classify_modes(fem: Any, modes: np.ndarray) -> list[str]:
    """Kind of each mode column by the kinetic-energy share of its x, y, z displacement.

    ``"bending_y"`` / ``"bending_z"`` / ``"axial"`` when the y / z / x share
    exceeds :data:`DIRECTION_SHARE`, else ``"other"`` (torsion, mixed).
    """
    m = fem.GetMassMatrix(sparse=True)
    kinds = []
    for j in range(modes.shape[1]):
        u = modes[:, j]
        total = float(u @ (m @ u))
        shares = []
        for c in range(3):
            uc = np.zeros_like(u)
            uc[c::3] = u[c::3]
            shares.append(float(uc @ (m @ uc)) / total if total > 0 else 0.0)
        c = int(np.argmax(shares))
        kinds.append(("axial", "bending_y", "bending_z")[c] if shares[c] > DIRECTION_SHARE else "other")
    return kinds


def _fix_signs(modes: np.ndarray) -> np.ndarray:
    out = modes.copy()
    for j in range(out.shape[1]):
        i = int(np.argmax(np.abs(out[:, j])))
        if out[i, j] < 0:
            out[:, j] *= -1.0
    return out


def _compute_basis(fem: Any, sets: dict, interface: str, keep: str, n_modes: int):
    """Run Exudyn's HCB routine and select columns; returns (basis, kinds, column freqs)."""
    from exudyn.FEM import HCBstaticModeSelection

    names = ["proximal"] if interface == "clamped_free" else ["proximal", "distal"]
    nodes = [np.asarray(sets[n][0]) for n in names]
    weights = [np.asarray(sets[n][1]) for n in names]
    n_static = 6 * (len(names) - 1)
    wanted = _EIGEN_KEEP[keep]
    n_request = n_modes if wanted is None else 3 * n_modes + 4
    n_free = 3 * fem.NumberOfNodes() - 3 * sum(len(n) for n in nodes)
    while True:
        n_request = min(n_request, n_free - 2)
        fem.ComputeHurtyCraigBamptonModes(
            boundaryNodesList=nodes,
            nEigenModes=n_request,
            useSparseSolver=True,
            computationMode=HCBstaticModeSelection.RBE2,
            boundaryNodesWeights=weights,
            excludeRigidBodyMotion=True,
        )
        full = np.asarray(fem.modeBasis["matrix"])
        eig = np.abs(np.asarray(fem.eigenValues, dtype=float)[:n_request])
        order = np.argsort(eig)
        eig_modes = _fix_signs(full[:, n_static:][:, order])
        eig = eig[order]
        kinds = classify_modes(fem, eig_modes)
        picked = [j for j, k in enumerate(kinds) if wanted is None or k in wanted][:n_modes]
        if len(picked) == n_modes or n_request >= n_free - 2:
            break
        n_request *= 2
    if len(picked) < n_modes:
        raise ModelError(f"only {len(picked)} of {n_modes} requested {keep} modes found in the mesh")
    columns = []
    col_kinds: list[str] = []
    col_freq: list[float] = []
    if n_static:
        for j, kind in enumerate(STATIC_KINDS):
            if kind in _STATIC_KEEP[keep]:
                columns.append(full[:, j])
                col_kinds.append(kind)
                col_freq.append(np.nan)
    for j in picked:
        columns.append(eig_modes[:, j])
        col_kinds.append(kinds[j])
        col_freq.append(float(np.sqrt(eig[j]) / (2.0 * np.pi)))
    basis = np.column_stack(columns) if columns else np.zeros((full.shape[0], 0))
    return basis, col_kinds, np.asarray(col_freq)


def _reduced_frequencies_hz(m: np.ndarray, k: np.ndarray) -> np.ndarray:
    from scipy.linalg import eigh

    if m.shape[0] == 0:
        return np.zeros(0)
    w2 = eigh(k, m, eigvals_only=True)
    return np.sqrt(np.abs(w2)) / (2.0 * np.pi)


# ---------------------------------------------------------------- cache file format
_ARRAY_FIELDS = (
    "nodes",
    "m_data",
    "m_indices",
    "m_indptr",
    "k_data",
    "k_indices",
    "k_indptr",
    "trigs",
    "trigs6",
    "proximal_nodes",
    "proximal_weights",
    "distal_nodes",
    "distal_weights",
    "mode_basis",
    "column_frequencies_hz",
    "mode_kinds",
)


def _digest(arrays: dict[str, np.ndarray], fields: tuple[str, ...] = _ARRAY_FIELDS) -> str:
    h = hashlib.sha256()
    for name in fields:
        a = np.ascontiguousarray(arrays[name])
        h.update(name.encode())
        h.update(str(a.dtype).encode())
        h.update(str(a.shape).encode())
        h.update(a.tobytes())
    return h.hexdigest()


def _to_arrays(fem: Any, sets: dict, basis: np.ndarray, kinds: list[str], col_freq: np.ndarray) -> dict[str, np.ndarray]:
    m = fem.GetMassMatrix(sparse=True).tocsr()
    k = fem.GetStiffnessMatrix(sparse=True).tocsr()
    surface = fem.surface[0]
    return {
        "nodes": np.asarray(fem.GetNodePositionsAsArray(), dtype=float),
        "m_data": m.data,
        "m_indices": m.indices,
        "m_indptr": m.indptr,
        "k_data": k.data,
        "k_indices": k.indices,
        "k_indptr": k.indptr,
        "trigs": np.asarray(surface["Trigs"], dtype=np.int64),
        "trigs6": np.asarray(surface.get("Trigs6", np.zeros((0, 6))), dtype=np.int64).reshape(-1, 6),
        "proximal_nodes": np.asarray(sets["proximal"][0], dtype=np.int64),
        "proximal_weights": np.asarray(sets["proximal"][1], dtype=float),
        "distal_nodes": np.asarray(sets["distal"][0], dtype=np.int64),
        "distal_weights": np.asarray(sets["distal"][1], dtype=float),
        "mode_basis": np.asarray(basis, dtype=float),
        "column_frequencies_hz": np.asarray(col_freq, dtype=float),
        "mode_kinds": np.asarray(kinds, dtype="U16"),
    }


def _fem_from_arrays(a: dict[str, np.ndarray]):
    from exudyn.FEM import FEMinterface
    from scipy.sparse import csr_matrix

    n = 3 * a["nodes"].shape[0]
    fem = FEMinterface()
    fem.nodes = {"Position": a["nodes"]}
    fem.elements = []
    fem.massMatrix = csr_matrix((a["m_data"], a["m_indices"], a["m_indptr"]), shape=(n, n))
    fem.stiffnessMatrix = csr_matrix((a["k_data"], a["k_indices"], a["k_indptr"]), shape=(n, n))
    surface = {"Name": "meshSurface", "Trigs": a["trigs"]}
    if a["trigs6"].shape[0]:
        surface["Trigs6"] = a["trigs6"]
    fem.surface = [surface]
    fem.nodeSets = [
        {"Name": name, "NodeNumbers": a[f"{name}_nodes"], "NodeWeights": a[f"{name}_weights"], "type": "boundary"}
        for name in BOUNDARY_NAMES
    ]
    fem.modeBasis = {"matrix": a["mode_basis"], "type": "flexmbs"}
    cf = a["column_frequencies_hz"]
    fem.eigenValues = np.where(np.isfinite(cf), (2.0 * np.pi * np.nan_to_num(cf)) ** 2, 0.0)
    fem.metaData = {"source": "flexmbs cache"}
    return fem


def write_npz_cache(path: Path, key: str, arrays: dict[str, np.ndarray], fields: tuple[str, ...] | None = None) -> None:
    """Write ``arrays`` (plain arrays, no pickles) with their key and a sha256 of ``fields`` atomically to ``path``.

    The file is written to a temporary name in the same folder and moved into
    place with ``os.replace`` (atomic on POSIX): a reader never sees half a file.
    ``fields`` defaults to all arrays in sorted order.
    """
    fields = tuple(sorted(arrays)) if fields is None else tuple(fields)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=path.stem + ".", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as f:
            np.savez(f, key=np.asarray(key), digest=np.asarray(_digest(arrays, fields)), **arrays)
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise


def read_npz_cache(path: Path, key: str, fields: tuple[str, ...]) -> tuple[dict[str, np.ndarray] | None, str | None]:
    """Read a file of :func:`write_npz_cache`: ``(arrays, None)`` if valid, ``(None, reason)`` otherwise.

    Invalid means missing, unreadable (truncated, not a zip, pickled objects),
    another key, a missing field or a checksum mismatch: the caller rebuilds.
    """
    if not path.is_file():
        return None, "missing"
    try:
        with np.load(path, allow_pickle=False) as data:
            if str(data["key"]) != key:
                return None, "key mismatch"
            arrays = {name: np.array(data[name]) for name in fields}
            digest = str(data["digest"])
    except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile) as err:
        return None, f"unreadable ({type(err).__name__})"
    if _digest(arrays, tuple(fields)) != digest:
        return None, "checksum mismatch"
    return arrays, None


def _write_cache(path: Path, key: str, arrays: dict[str, np.ndarray]) -> None:
    write_npz_cache(path, key, arrays, _ARRAY_FIELDS)


def _read_cache(path: Path, key: str) -> tuple[dict[str, np.ndarray] | None, str | None]:
    """(arrays, None) for a valid file, (None, reason) otherwise."""
    arrays, reason = read_npz_cache(path, key, _ARRAY_FIELDS)
    if arrays is None:
        return None, reason
    if arrays["mode_basis"].shape[0] != 3 * arrays["nodes"].shape[0]:
        return None, "inconsistent shapes"
    return arrays, None


def build_link_fe(
    spec: BarSpec,
    interface: str = "clamped_free",
    n_modes: int = 1,
    keep: str = "in_plane",
    use_cache: bool = True,
) -> LinkFE:
    """Mesh a bar and compute its retained mode basis (cached on disk).

    Parameters
    ----------
    spec
        Geometry, material and mesh.
    interface
        ``"clamped_free"`` or ``"craig_bampton"`` (see module docstring).
    n_modes
        Number of retained eigenmodes of the kinds ``keep`` selects (>= 1;
        0 is allowed for Craig-Bampton: static modes only).
    keep
        ``"in_plane"`` (default), ``"bending"`` or ``"all"``.
    use_cache
        Read/write the disk cache (``False``: always build, write nothing).

    Returns
    -------
    LinkFE
    """
    if interface not in INTERFACES:
        raise ModelError(f"interface '{interface}' is not allowed; allowed: {', '.join(INTERFACES)}")
    if keep not in KEEPS:
        raise ModelError(f"keep '{keep}' is not allowed; allowed: {', '.join(KEEPS)}")
    lowest = 0 if interface == "craig_bampton" else 1
    if not isinstance(n_modes, (int, np.integer)) or isinstance(n_modes, bool) or n_modes < lowest:
        raise ModelError(f"n_modes = {n_modes!r}; must be an integer >= {lowest} for interface '{interface}'")
    n_modes = int(n_modes)
    t0 = time.perf_counter()
    key = _cache_key(spec, interface, keep, n_modes)
    path = cache_dir() / "fe" / f"{key}.npz"
    arrays, reason = _read_cache(path, key) if use_cache else (None, "cache disabled")
    hit = arrays is not None
    if arrays is None:
        fem, sets = _import_fem(spec)
        basis, kinds, col_freq = _compute_basis(fem, sets, interface, keep, n_modes)
        arrays = _to_arrays(fem, sets, basis, kinds, col_freq)
        if use_cache:
            _write_cache(path, key, arrays)
    fem = _fem_from_arrays(arrays)
    link = LinkFE(
        spec=spec,
        interface=interface,
        keep=keep,
        n_modes=n_modes,
        fem=fem,
        mode_kinds=tuple(str(k) for k in arrays["mode_kinds"]),
        column_frequencies_hz=arrays["column_frequencies_hz"],
        frequencies_hz=np.zeros(0),
        proximal_nodes=arrays["proximal_nodes"],
        proximal_weights=arrays["proximal_weights"],
        distal_nodes=arrays["distal_nodes"],
        distal_weights=arrays["distal_weights"],
        cache_info={"hit": hit, "path": str(path), "key": key, "rebuilt_reason": None if hit else reason},
    )
    link.frequencies_hz = _reduced_frequencies_hz(*link.reduced_matrices())
    link.build_time_s = time.perf_counter() - t0
    return link

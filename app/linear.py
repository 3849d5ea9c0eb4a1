"""Linear analysis on M, K, D: eigenmodes, FRFs, FRF peaks and the H1 estimator.

numpy/scipy only (no Exudyn): the matrices come from
:func:`flexmbs.models.linearize.linearized_matrices` or are written by hand.

Conventions
-----------
* The linear system is ``M q'' + D q' + K q = f`` in the ODE2 coordinates
  ``q`` of the assembled model (SI units of each coordinate).
* A *point vector* ``c`` (length n_dof) maps the coordinates to one scalar
  displacement ``u = c . q`` (e.g. the x displacement of a point on a roller
  axis, from ``RollerChain.point_vector``). A force ``F`` on that point in that
  direction does the virtual work ``F c . dq``: its generalised force is
  ``F c``. FRFs from an input vector ``b`` to output vectors ``c_j`` are
  therefore ``H_j(w) = c_j^T (K - w^2 M + i w D)^-1 b`` (receptance).
* ``kind``: ``"receptance"`` (displacement/force, m/N), ``"mobility"``
  (velocity/force, m/(s*N)) = ``i w`` x receptance, ``"accelerance"``
  (acceleration/force, m/(s^2*N)) = ``-w^2`` x receptance. The units assume
  translational point vectors (rotations: rad instead of m).
* Frequencies are in Hz (``freq_hz``), angular frequencies in rad/s
  (``omega_rad_s``); eigenvalues ``lambda`` of the state-space matrix are in
  rad/s: ``lambda = -zeta*w_n +/- i*w_d``.

Exponential window (hammer tests of lightly damped structures)
--------------------------------------------------------------
A response that has not decayed at the end of the record leaks (ripple,
wrong peak heights). Multiplying force *and* response by
``w(t) = exp(-(t - t0)/tau)`` (``t >= t0``) makes the record decay; for a
linear system at rest before ``t0`` the windowed estimate is *exactly* the
FRF at the shifted Laplace variable, ``H1_w(w) = H(s = i w + 1/tau)``: every
pole moves left by ``1/tau``, so the apparent damping ratio of a mode is
``zeta_app = zeta + 1/(w_n tau)`` (to first order) and its peak drops by about
``zeta/zeta_app``. :func:`frf` evaluates that windowed FRF with
``window_decay_s=tau`` for a like-for-like comparison, and a modal fit on a
windowed measurement must subtract ``1/(w_n tau)`` from the fitted ``zeta``.
(For the accelerance the factor is ``s^2`` at the shifted ``s``, not
``-w^2``.)
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np
import scipy.linalg
import scipy.signal

from flexmbs.app.metrics import MetricError, _as_time, _check_uniform

__all__ = [
    "LinearError",
    "LinearSystem",
    "Modes",
    "FRF",
    "FRFPeaks",
    "FRF_KINDS",
    "FRF_UNITS",
    "eigenmodes",
    "mode_shape_along",
    "modal_decomposition",
    "ModalDecomposition",
    "coupled_blocks",
    "frf",
    "frf_peaks",
    "h1_estimate",
]

FRF_KINDS = ("receptance", "mobility", "accelerance")
"""FRF kinds: the response quantity per unit force (power of ``s``: 0, 1, 2)."""

FRF_UNITS = {"receptance": "m/N", "mobility": "m/(s*N)", "accelerance": "m/(s^2*N)"}
"""Units of the FRF kinds for translational inputs and outputs."""

_KIND_POWER = {"receptance": 0, "mobility": 1, "accelerance": 2}
_CHUNK_ELEMENTS = 4096
"""Pole-term matrix elements evaluated at once by the modal FRF (32 KiB per float temporary)."""
_MODAL_COND_LIMIT = 1e10
"""Above this condition number of the eigenvector matrix the modal FRF is unreliable (near-defective)."""


class LinearError(ValueError):
    """Invalid input to a linear-analysis function; the message is one line."""


def _check_kind(kind: str) -> int:
    if kind not in _KIND_POWER:
        import difflib

        close = difflib.get_close_matches(str(kind), FRF_KINDS, n=1)
        hint = f"; did you mean '{close[0]}'?" if close else ""
        raise LinearError(f"FRF kind '{kind}' is not one of {', '.join(FRF_KINDS)}{hint}")
    return _KIND_POWER[kind]


# ----------------------------------------------------------------------------
# data objects
# ----------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class LinearSystem:
    """``M q'' + D q' + K q = f`` (dense, n_dof x n_dof each).

    Parameters
    ----------
    mass, stiffness, damping
        Mass (symmetric positive definite), stiffness and damping matrices in
        the ODE2 coordinates (SI).
    """

    mass: np.ndarray
    stiffness: np.ndarray
    damping: np.ndarray

    def __post_init__(self) -> None:
        mats = {}
        for name in ("mass", "stiffness", "damping"):
            a = np.array(getattr(self, name), dtype=float)
            if a.ndim != 2 or a.shape[0] != a.shape[1]:
                raise LinearError(f"{name} matrix must be square, got shape {a.shape}")
            if not np.isfinite(a).all():
                raise LinearError(f"{name} matrix has non-finite entries")
            a.setflags(write=False)
            mats[name] = a
        shapes = {a.shape for a in mats.values()}
        if len(shapes) != 1:
            raise LinearError(f"mass, stiffness and damping differ in shape: {[mats[k].shape for k in mats]}")
        if mats["mass"].shape[0] == 0:
            raise LinearError("the linear system has no coordinates")
        for name, a in mats.items():
            object.__setattr__(self, name, a)

    @property
    def n_dof(self) -> int:
        """Number of coordinates."""
        return int(self.mass.shape[0])


@dataclass(frozen=True, eq=False)
class Modes:
    """Eigenmodes of a :class:`LinearSystem`, ascending in frequency.

    Attributes
    ----------
    freq_hz
        Damped natural frequencies ``w_d / 2 pi`` (n_modes,).
    natural_freq_hz
        Undamped natural frequencies ``|lambda| / 2 pi`` (n_modes,).
    damping_ratio
        ``zeta = -Re(lambda)/|lambda|`` (n_modes,).
    shapes
        Real mode shapes (n_dof, n_modes): the real part of the complex shape
        after rotating its largest entry onto the positive real axis,
        mass-normalised (``shapes[:, j] @ M @ shapes[:, j] = 1``).
    shapes_complex
        The displacement part of the state-space eigenvectors, phase-aligned
        the same way, scaled so that ``phi^H M phi = 1`` (n_dof, n_modes).
    eigenvalues_rad_s
        ``lambda`` with positive imaginary part (n_modes,).
    info
        ``n_excluded_low`` (modes below ``exclude_below_hz``),
        ``n_overdamped`` (real eigenvalues, not modes), ``exclude_below_hz``.
    """

    freq_hz: np.ndarray
    natural_freq_hz: np.ndarray
    damping_ratio: np.ndarray
    shapes: np.ndarray
    shapes_complex: np.ndarray
    eigenvalues_rad_s: np.ndarray
    info: dict[str, Any] = field(default_factory=dict)

    @property
    def n_modes(self) -> int:
        return int(self.freq_hz.size)


@dataclass(frozen=True, eq=False)
class FRF:
    """Frequency response functions from one input to several outputs.

    Attributes
    ----------
    freq_hz
        Frequencies (n_freq,).
    values
        Complex FRF values (n_out, n_freq).
    kind
        ``"receptance"``, ``"mobility"`` or ``"accelerance"``.
    unit
        Unit of ``values`` (see :data:`FRF_UNITS`).
    info
        How it was computed (method, window, record length...).
    """

    freq_hz: np.ndarray
    values: np.ndarray
    kind: str
    unit: str
    info: dict[str, Any] = field(default_factory=dict)

    @property
    def magnitude(self) -> np.ndarray:
        """``|values|`` (n_out, n_freq)."""
        return np.abs(self.values)

    @property
    def phase_rad(self) -> np.ndarray:
        """``angle(values)`` in rad (n_out, n_freq)."""
        return np.angle(self.values)

    @property
    def n_outputs(self) -> int:
        return int(self.values.shape[0])


@dataclass(frozen=True)
class FRFPeaks:
    """Peaks of one FRF row, ascending in frequency."""

    freq_hz: np.ndarray
    magnitude: np.ndarray
    output: int


# ----------------------------------------------------------------------------
# eigen-analysis
# ----------------------------------------------------------------------------


def _state_matrix(m: np.ndarray, k: np.ndarray, d: np.ndarray) -> tuple[np.ndarray, Any]:
    n = m.shape[0]
    try:
        cho = scipy.linalg.cho_factor(m, check_finite=False)
    except (np.linalg.LinAlgError, scipy.linalg.LinAlgError):
        raise LinearError("mass matrix is not positive definite (a coordinate without inertia?)") from None
    a = np.zeros((2 * n, 2 * n))
    a[:n, n:] = np.eye(n)
    a[n:, :n] = -scipy.linalg.cho_solve(cho, k, check_finite=False)
    a[n:, n:] = -scipy.linalg.cho_solve(cho, d, check_finite=False)
    return a, cho


BLOCK_RTOL = 1e-14
"""Entries below this fraction of a matrix's largest entry do not couple coordinates (see :func:`coupled_blocks`)."""


def _coupling_graph(lin: LinearSystem, rtol: float) -> np.ndarray:
    graph = np.zeros((lin.n_dof, lin.n_dof), dtype=bool)
    for a in (lin.mass, lin.stiffness, lin.damping):
        mag = np.abs(a)
        top = float(mag.max())
        if top > 0:
            graph |= mag > rtol * top
    return graph


def _closure(graph: np.ndarray, seed: np.ndarray) -> np.ndarray:
    """Coordinates reachable from the boolean ``seed`` through ``graph`` (includes the seed)."""
    reach = seed.copy()
    while True:
        new = reach | graph[:, reach].any(axis=1)
        if (new == reach).all():
            return reach
        reach = new


def coupled_blocks(lin: LinearSystem, rtol: float = BLOCK_RTOL) -> list[np.ndarray]:
    """Groups of coordinates that M, K and D couple (connected components), ascending.

    A straight roller at rest decouples into its two bending planes, the axial
    and the torsional motion; every group is an exact subsystem. Entries
    below ``rtol`` times the largest entry of their matrix are rounding noise of
    the linearisation (about 1e-18 for the roller chains) and do not couple;
    dropping them changes an FRF by the same relative order.
    """
    graph = _coupling_graph(lin, rtol)
    left = np.ones(lin.n_dof, dtype=bool)
    blocks = []
    while left.any():
        seed = np.zeros(lin.n_dof, dtype=bool)
        seed[int(np.argmax(left))] = True
        comp = _closure(graph, seed)
        blocks.append(np.flatnonzero(comp))
        left &= ~comp
    return blocks


@dataclass(frozen=True, eq=False)
class _Block:
    index: np.ndarray  # coordinates of the block in the full system
    eigenvalues: np.ndarray  # (2 nb,) complex, rad/s
    vectors: np.ndarray  # (2 nb, 2 nb) complex, state-space right eigenvectors
    lu: Any  # LU factors of vectors
    cho: Any  # Cholesky factors of the block's M
    condition: float  # 1-norm condition estimate of vectors


@dataclass(frozen=True, eq=False)
class ModalDecomposition:
    """State-space eigen-decomposition of a :class:`LinearSystem`, per coupled block."""

    n_dof: int
    blocks: tuple[_Block, ...]

    @property
    def eigenvalues(self) -> np.ndarray:
        """All eigenvalues (rad/s), block after block."""
        return np.concatenate([b.eigenvalues for b in self.blocks])

    @property
    def condition(self) -> float:
        """Largest eigenvector condition estimate over the blocks."""
        return max(b.condition for b in self.blocks)


def _decompose_block(lin: LinearSystem, idx: np.ndarray) -> _Block:
    ix = np.ix_(idx, idx)
    a, cho = _state_matrix(lin.mass[ix], lin.stiffness[ix], lin.damping[ix])
    lam, vec = np.linalg.eig(a)
    lu = scipy.linalg.lu_factor(vec, check_finite=False)
    anorm = float(np.abs(vec).sum(axis=0).max())
    rcond, _ = scipy.linalg.lapack.zgecon(lu[0], anorm, norm="1")  # LAPACK estimate from the LU factors
    cond = 1.0 / rcond if rcond > 0 else math.inf
    return _Block(idx, lam, vec, lu, cho, cond)


def modal_decomposition(lin: LinearSystem, blocks: Sequence[np.ndarray] | None = None) -> ModalDecomposition:
    """State-space eigen-decomposition ``A = V diag(lambda) V^-1`` of each coupled block.

    ``A = [[0, I], [-M^-1 K, -M^-1 D]]`` per block of :func:`coupled_blocks`
    (the cost of the eigen-solve grows with the cube of the block size, so a
    roller's four decoupled motions cost a tenth of one full solve). Reuse
    the result in :func:`frf` and :func:`eigenmodes`.

    Raises
    ------
    LinearError
        When M is not positive definite.
    """
    groups = coupled_blocks(lin) if blocks is None else [np.asarray(b, dtype=int) for b in blocks]
    return ModalDecomposition(lin.n_dof, tuple(_decompose_block(lin, g) for g in groups))


def eigenmodes(
    lin: LinearSystem,
    n_modes: int | None = None,
    exclude_below_hz: float = 1.0,
    decomposition: ModalDecomposition | None = None,
) -> Modes:
    """Damped eigenmodes from the state-space eigenproblem.

    Parameters
    ----------
    lin
        The linear system.
    n_modes
        Keep the lowest ``n_modes`` modes (None: all).
    exclude_below_hz
        Modes with ``|lambda|/2 pi`` below this are rigid-body or
        soft-suspension modes and are left out (0 keeps all but exact zeros).
    decomposition
        A :func:`modal_decomposition` of ``lin`` to reuse.

    Returns
    -------
    Modes
        Sorted by damped frequency. Overdamped (real) eigenvalues are not
        modes; their count is in ``info["n_overdamped"]``.
    """
    if exclude_below_hz < 0 or not math.isfinite(exclude_below_hz):
        raise LinearError(f"exclude_below_hz must be finite and >= 0, got {exclude_below_hz}")
    if n_modes is not None and int(n_modes) < 1:
        raise LinearError(f"n_modes must be at least 1, got {n_modes}")
    dec = decomposition or modal_decomposition(lin)
    n = lin.n_dof
    lam = dec.eigenvalues
    phi_all = np.zeros((n, lam.size), dtype=complex)
    col = 0
    for blk in dec.blocks:
        nb = blk.index.size
        phi_all[blk.index, col : col + 2 * nb] = blk.vectors[:nb, :]
        col += 2 * nb
    mag = np.abs(lam)
    scale = max(float(mag.max()), 1.0)
    oscillatory = lam.imag > 1e-9 * scale
    overdamped = np.abs(lam.imag) <= 1e-9 * scale
    low = mag < 2.0 * math.pi * exclude_below_hz
    if exclude_below_hz == 0.0:
        low = mag <= 1e-12 * scale
    keep = np.flatnonzero(oscillatory & ~low)
    keep = keep[np.argsort(lam[keep].imag, kind="stable")]
    if n_modes is not None:
        keep = keep[: int(n_modes)]
    lam_k = lam[keep]
    phi = phi_all[:, keep]
    m = lin.mass
    shapes = np.empty((n, keep.size))
    for j in range(keep.size):
        p = phi[:, j]
        k = int(np.argmax(np.abs(p)))
        p = p * (np.conj(p[k]) / abs(p[k]))
        p = p / math.sqrt(float(np.real(np.conj(p) @ m @ p)))
        phi[:, j] = p
        r = p.real
        shapes[:, j] = r / math.sqrt(float(r @ m @ r))
    w_n = np.abs(lam_k)
    info = {
        "exclude_below_hz": float(exclude_below_hz),
        "n_excluded_low": int(np.count_nonzero(oscillatory & low)),
        "n_overdamped": int(np.count_nonzero(overdamped & ~low)),
    }
    return Modes(
        freq_hz=lam_k.imag / (2.0 * math.pi),
        natural_freq_hz=w_n / (2.0 * math.pi),
        damping_ratio=-lam_k.real / w_n,
        shapes=shapes,
        shapes_complex=phi,
        eigenvalues_rad_s=lam_k,
        info=info,
    )


def _as_vectors(vectors: np.ndarray, n: int, name: str) -> np.ndarray:
    v = np.asarray(vectors, dtype=float)
    if v.ndim == 1:
        v = v[None, :]
    if v.ndim != 2 or v.shape[1] != n:
        raise LinearError(f"{name} must have shape ({n},) or (k, {n}), got {np.shape(vectors)}")
    if not np.isfinite(v).all():
        raise LinearError(f"{name} has non-finite entries")
    return v


def mode_shape_along(modes: Modes, vectors: np.ndarray) -> np.ndarray:
    """Project the mode shapes onto point vectors: ``(n_points, n_modes)``.

    ``vectors`` is ``(n_points, n_dof)`` (e.g. ``point_vector`` at a grid of
    positions along a roller, one direction); row ``i`` of the result is the
    displacement of point ``i`` in each (mass-normalised, real) mode.
    """
    v = _as_vectors(vectors, modes.shapes.shape[0], "vectors")
    return v @ modes.shapes


# ----------------------------------------------------------------------------
# FRF
# ----------------------------------------------------------------------------


def _as_freq(freq_hz: np.ndarray) -> np.ndarray:
    f = np.asarray(freq_hz, dtype=float)
    if f.ndim == 0:
        f = f[None]
    if f.ndim != 1 or f.size == 0:
        raise LinearError(f"freq_hz must be a non-empty 1-D array, got shape {np.shape(freq_hz)}")
    if not np.isfinite(f).all() or (f < 0).any():
        raise LinearError("freq_hz must be finite and >= 0")
    return f


def _pole_terms(s: np.ndarray, lam: np.ndarray) -> np.ndarray:
    """``1 / (s_j - lambda_k)`` as (n_lambda, n_s), in real arithmetic (numpy's complex division is 4x slower)."""
    dr = s.real[None, :] - lam.real[:, None]
    di = s.imag[None, :] - lam.imag[:, None]
    inv = 1.0 / (dr * dr + di * di)
    out = np.empty(dr.shape, dtype=complex)
    out.real = dr * inv
    out.imag = -di * inv
    return out


def frf(
    lin: LinearSystem,
    input_vector: np.ndarray,
    output_vectors: np.ndarray,
    freq_hz: np.ndarray,
    kind: str = "accelerance",
    method: str = "modal",
    *,
    window_decay_s: float | None = None,
    decomposition: ModalDecomposition | None = None,
    coupling_rtol: float = BLOCK_RTOL,
) -> FRF:
    """FRFs from a force along ``input_vector`` to the outputs ``output_vectors``.

    Parameters
    ----------
    lin
        The linear system.
    input_vector
        Generalised force of a unit force (n_dof,), e.g. ``point_vector`` of
        the excitation point and direction.
    output_vectors
        (n_dof,) or (n_out, n_dof): each row maps q to one output displacement.
    freq_hz
        Frequencies, Hz.
    kind
        ``"receptance"``, ``"mobility"`` or ``"accelerance"``.
    method
        ``"modal"``: state-space diagonalisation ``A = V diag(lambda) V^-1``,
        then ``H(s) = sum_k (C v_k)(w_k B) / (s - lambda_k)`` for all
        frequencies at once (one eigen-solve, then a matrix product);
        ``"direct"``: one complex solve of ``(K - w^2 M + i w D) x = b`` per
        frequency (the reference). They agree to rounding for a
        non-defective system (the eigenvector condition estimate is in
        ``info["eigenvector_condition"]``; above 1e10 the modal method
        refuses).
    window_decay_s
        Evaluate at ``s = i w + 1/tau`` with ``tau = window_decay_s``: the FRF an
        exponentially windowed hammer test measures (module docstring).
    decomposition
        A :func:`modal_decomposition` of ``lin`` to reuse (modal method).
    coupling_rtol
        Modal method without ``decomposition``: only the coordinates coupled
        to the force (entries above ``coupling_rtol`` times their matrix's
        largest, see :func:`coupled_blocks`) are decomposed. The default keeps
        everything but rounding noise (exact). A static preload tilts the
        roller bodies by about 1e-5 rad, which couples the axial to the
        bending coordinates at about 5e-6 relative; ``coupling_rtol=1e-4``
        drops that and halves the eigen-solve of the colour unit, at an FRF
        error of the order of the square of the dropped coupling
        (``info["coupling_rtol"]``).
    """
    power = _check_kind(kind)
    n = lin.n_dof
    b = _as_vectors(input_vector, n, "input_vector")
    if b.shape[0] != 1:
        raise LinearError(f"input_vector must be one vector of length {n}, got shape {np.shape(input_vector)}")
    b = b[0]
    c = _as_vectors(output_vectors, n, "output_vectors")
    f = _as_freq(freq_hz)
    shift = 0.0
    if window_decay_s is not None:
        if not (window_decay_s > 0 and math.isfinite(window_decay_s)):
            raise LinearError(f"window_decay_s must be > 0, got {window_decay_s}")
        shift = 1.0 / float(window_decay_s)
    s = shift + 2j * math.pi * f
    info: dict[str, Any] = {"method": method, "window_decay_s": window_decay_s}
    if method == "modal":
        if decomposition is None:
            # only the coupled block(s) the force reaches contribute: decompose just those
            reach = _closure(_coupling_graph(lin, coupling_rtol), b != 0.0)
            info["coupling_rtol"] = coupling_rtol
            dec = modal_decomposition(lin, [np.flatnonzero(reach)]) if reach.any() else ModalDecomposition(n, ())
        else:
            dec = decomposition
        values = np.zeros((c.shape[0], f.size), dtype=complex)
        used = [blk for blk in dec.blocks if np.any(b[blk.index] != 0.0)]  # blocks the force reaches
        info["eigenvector_condition"] = max((blk.condition for blk in used), default=1.0)
        info["blocks"] = [int(blk.index.size) for blk in used]
        if not info["eigenvector_condition"] < _MODAL_COND_LIMIT:
            raise LinearError(
                f"modal FRF: eigenvector matrix is near-defective (condition ~{info['eigenvector_condition']:.2g});"
                " use method='direct'"
            )
        for blk in used:
            nb = blk.index.size
            bs = np.zeros(2 * nb, dtype=complex)
            bs[nb:] = scipy.linalg.cho_solve(blk.cho, b[blk.index], check_finite=False)
            right = scipy.linalg.lu_solve(blk.lu, bs, check_finite=False)  # V^-1 B
            left = c[:, blk.index] @ blk.vectors[:nb, :]  # C V
            resid = left * right[None, :]
            # frequency chunks keep every temporary below glibc's mmap threshold (128 KiB): fresh mmaps cost a
            # page fault per 4 KiB, which made one 72 x 500 evaluation 5x slower on a VM
            step = max(8, _CHUNK_ELEMENTS // blk.eigenvalues.size)
            for j0 in range(0, f.size, step):
                values[:, j0 : j0 + step] += resid @ _pole_terms(s[j0 : j0 + step], blk.eigenvalues)
    elif method == "direct":
        values = np.empty((c.shape[0], f.size), dtype=complex)
        m, k, d = lin.mass, lin.stiffness, lin.damping
        for i, si in enumerate(s):
            z = k + si * d + (si * si) * m
            try:
                x = scipy.linalg.solve(z, b.astype(complex), check_finite=False)
            except (np.linalg.LinAlgError, scipy.linalg.LinAlgError):
                raise LinearError(f"direct FRF: dynamic stiffness is singular at {f[i]:g} Hz") from None
            values[:, i] = c @ x
    else:
        raise LinearError(f"FRF method '{method}' is not one of modal, direct")
    if power:
        values = values * s[None, :] ** power
    return FRF(f, values, kind, FRF_UNITS[kind], info)


def frf_peaks(result: FRF, n: int = 3, output: int = 0, min_rel_height: float = 0.01) -> FRFPeaks:
    """The ``n`` largest local maxima of ``|H|`` of one output, refined.

    Each peak is refined by a parabola through ``log|H|`` at the three grid
    points around it (any grid spacing): for a resonance resolved by a few
    points per half-power bandwidth the frequency error is a small fraction
    of the spacing and the magnitude error below about 1 %. Edge points are
    never peaks.

    Parameters
    ----------
    result
        An :class:`FRF`.
    n
        Number of peaks (at most).
    output
        Row of ``result.values``.
    min_rel_height
        Peaks lower than this fraction of the largest magnitude are ignored.

    Returns
    -------
    FRFPeaks
        Ascending in frequency.
    """
    if int(n) < 1:
        raise LinearError(f"n must be at least 1, got {n}")
    if not 0 <= int(output) < result.values.shape[0]:
        raise LinearError(f"output {output} out of range: the FRF has {result.values.shape[0]} output(s)")
    if not 0.0 <= min_rel_height < 1.0:
        raise LinearError(f"min_rel_height must lie in [0, 1), got {min_rel_height}")
    f = np.asarray(result.freq_hz, dtype=float)
    a = np.abs(result.values[int(output)])
    if f.size < 3 or (np.diff(f) <= 0).any():
        raise LinearError("frf_peaks needs at least 3 strictly increasing frequencies")
    if not np.isfinite(a).all():
        raise LinearError("FRF has non-finite values")
    top = float(a.max())
    if top == 0.0:
        return FRFPeaks(np.empty(0), np.empty(0), int(output))
    idx, _ = scipy.signal.find_peaks(a, height=min_rel_height * top)
    idx = np.sort(idx[np.argsort(a[idx])[::-1][: int(n)]])
    pf, pa = f[idx].copy(), a[idx].copy()
    for j, k in enumerate(idx):
        x = f[k - 1 : k + 2] - f[k]
        y = np.log(a[k - 1 : k + 2])
        if not np.isfinite(y).all():
            continue
        # parabola y = c0 + c1 x + c2 x^2 through the three points
        c2, c1, c0 = np.polyfit(x, y, 2)
        if c2 >= 0:
            continue
        xm = -c1 / (2.0 * c2)
        if abs(xm) > max(abs(x[0]), abs(x[2])):
            continue
        pf[j] = f[k] + xm
        pa[j] = math.exp(c0 + c1 * xm + c2 * xm * xm)
    return FRFPeaks(pf, pa, int(output))


# ----------------------------------------------------------------------------
# H1 estimate from a (simulated or measured) impact test
# ----------------------------------------------------------------------------


def _dtft(x: np.ndarray, dt: float, freq_hz: np.ndarray) -> np.ndarray:
    """``sum_k x_k exp(-2 pi i f k dt)`` along axis 0 of ``x`` (n,) or (n, m), at ``freq_hz``."""
    f = freq_hz
    n = x.shape[0]
    x2 = x.reshape(n, -1)
    if f.size > 2:
        df = np.diff(f)
        uniform = (df > 0).all() and np.max(np.abs(df - df.mean())) <= 1e-9 * max(abs(f[-1]), 1.0)
    else:
        uniform = False
    if uniform:
        # chirp z-transform: exact DTFT on a uniform grid in O((n + m) log(n + m))
        a = np.exp(2j * math.pi * f[0] * dt)
        w = np.exp(-2j * math.pi * float(df.mean()) * dt)
        out = np.stack([scipy.signal.czt(x2[:, j], m=f.size, w=w, a=a) for j in range(x2.shape[1])], axis=1)
    else:
        out = np.empty((f.size, x2.shape[1]), dtype=complex)
        k = np.arange(n) * dt
        block = max(1, int(2_000_000 // max(n, 1)))
        for i0 in range(0, f.size, block):
            e = np.exp(-2j * math.pi * np.outer(f[i0 : i0 + block], k))
            out[i0 : i0 + block] = e @ x2
    return out.reshape((f.size,) + x.shape[1:])


def h1_estimate(
    time_s: np.ndarray,
    force_n: np.ndarray,
    response: np.ndarray,
    *,
    kind: str,
    freq_hz: np.ndarray | None = None,
    n_fft: int | None = None,
    exponential_window_tau_s: float | None = None,
    window_start_s: float | None = None,
    max_freq_hz: float | None = None,
    dt_rtol: float = 1e-3,
) -> FRF:
    """H1 estimate ``S_fx / S_ff`` of an impact test from one record.

    For one impact ``S_fx = X conj(F)`` and ``S_ff = F conj(F)``, so
    ``H1 = X / F``; the time step cancels. ``X`` and ``F`` are DTFTs of the
    sampled records (``sum_k x_k exp(-i w t_k)``): on the FFT grid (zero-padded
    to ``n_fft``) or exactly at ``freq_hz`` (chirp z-transform on a uniform
    grid). A response that has not decayed at the end of the record leaks:
    use a longer record or ``exponential_window_tau_s`` (module docstring:
    the estimate is then ``H(i w + 1/tau)`` and each mode's apparent damping
    ratio grows by ``1/(w_n tau)``).

    Parameters
    ----------
    time_s
        Uniform sample times (n,), s.
    force_n
        Force (n,), N, along the input direction.
    response
        Response (n,) or (n, n_out), in the unit ``kind`` implies
        (acceleration in m/s^2 for ``"accelerance"``).
    kind
        What the response is: ``"receptance"`` (displacement),
        ``"mobility"`` (velocity) or ``"accelerance"`` (acceleration).
    freq_hz
        Evaluate at these frequencies (else the FFT grid).
    n_fft
        FFT length (>= n; zero padding refines the grid of a decayed record).
        Only without ``freq_hz``.
    exponential_window_tau_s
        Time constant of the exponential window applied to force and response.
    window_start_s
        Start of the window (default: the first sample); put it at or before
        the impact.
    max_freq_hz
        Drop FFT-grid frequencies above this.
    dt_rtol
        Uniform-sampling tolerance.

    Returns
    -------
    FRF
        ``values`` (n_out, n_freq); ``info`` holds the record length, the
        step, the window and ``force_spectrum_min_rel`` (smallest ``|F|``
        relative to ``|F(0)|`` over the returned band: where it is tiny the
        hammer did not excite and H1 is noise).
    """
    _check_kind(kind)
    try:
        t = _as_time(time_s, min_samples=8)
        dt = _check_uniform(t, dt_rtol)
    except MetricError as err:
        raise LinearError(f"h1_estimate: {err}") from None
    fo = np.asarray(force_n, dtype=float)
    if fo.shape != t.shape:
        raise LinearError(f"force_n must have shape {t.shape} to match time_s, got {fo.shape}")
    x = np.asarray(response, dtype=float)
    if x.ndim == 1:
        x = x[:, None]
    if x.ndim != 2 or x.shape[0] != t.size:
        raise LinearError(f"response must have shape ({t.size},) or ({t.size}, n_out), got {np.shape(response)}")
    if not (np.isfinite(fo).all() and np.isfinite(x).all()):
        raise LinearError("h1_estimate: force or response has non-finite values")
    if not np.any(fo != 0.0):
        raise LinearError("h1_estimate: the force record is zero (no impact in the record)")
    info: dict[str, Any] = {
        "method": "h1_impact",
        "step_s": dt,
        "record_length_s": float(t.size * dt),
        "n_samples": int(t.size),
        "exponential_window_tau_s": exponential_window_tau_s,
    }
    if exponential_window_tau_s is not None:
        tau = float(exponential_window_tau_s)
        if not (tau > 0 and math.isfinite(tau)):
            raise LinearError(f"exponential_window_tau_s must be > 0, got {exponential_window_tau_s}")
        t0 = float(t[0] if window_start_s is None else window_start_s)
        w = np.exp(-np.clip(t - t0, 0.0, None) / tau)
        fo = fo * w
        x = x * w[:, None]
        info["window_start_s"] = t0
    if freq_hz is None:
        nf = t.size if n_fft is None else int(n_fft)
        if nf < t.size:
            raise LinearError(f"n_fft = {nf} is shorter than the record ({t.size} samples)")
        fr = np.fft.rfftfreq(nf, d=dt)
        fx = np.fft.rfft(fo, n=nf)
        xx = np.fft.rfft(x, n=nf, axis=0)
        if max_freq_hz is not None:
            sel = fr <= max_freq_hz
            fr, fx, xx = fr[sel], fx[sel], xx[sel]
        # phase of the time origin: same factor for F and X, cancels in the ratio
    else:
        if n_fft is not None:
            raise LinearError("give either freq_hz or n_fft, not both")
        fr = _as_freq(freq_hz)
        fx = _dtft(fo, dt, fr)
        xx = _dtft(x, dt, fr)
    s_ff = (fx * np.conj(fx)).real
    s_fx = xx * np.conj(fx)[:, None]
    if (s_ff <= 0).any():
        raise LinearError("h1_estimate: the force spectrum vanishes at some frequency; narrow the band")
    values = (s_fx / s_ff[:, None]).T
    f_dc = abs(np.sum(fo))
    info["force_spectrum_min_rel"] = float(np.sqrt(s_ff.min()) / f_dc) if f_dc > 0 else float("nan")
    return FRF(fr, values, kind, FRF_UNITS[kind], info)

"""Stepped Timoshenko beam by finite elements: the reference the rigid-body chain is tested against.

Bending in one plane: deflection ``w(y)`` and cross-section rotation
``psi(y)`` (shear strain ``gamma = w' - psi``; in the shear-free limit
``psi = w'``). In the roller frame the x-plane has ``u_x = w``,
``theta_z = -psi``; the z-plane ``u_z = w``, ``theta_x = psi``.

Element: 2 nodes, DOFs ``(w1, psi1, w2, psi2)``, **interdependent
interpolation** (Friedman & Kosmatka 1993): cubic deflection and quadratic
rotation tied so that the shear strain is constant and the element stiffness
is the exact static stiffness of a uniform Timoshenko span (no shear
locking, no reduced integration needed). The mass matrix is *consistent*:
``rho A`` with the deflection shape functions plus ``rho I`` (rotary
inertia) with the rotation shape functions, integrated by 5-point Gauss
(exact). Frequencies converge from above. Measured on the reference
rollers (elements shorter than the section depth, ``phi = 12 EI / (kGA h^2)
>> 1``) and on the uniform press tube against the exact Timoshenko
solution of :mod:`flexmbs.models.beam_theory`, the error falls like
``h^2`` (fitted rate 2.00 from 8 to 64 elements, see the tests).

Boundary conditions: free-free, or translational and tilting springs at
given axial positions (bearings). The mesh has a node at every section
boundary and at every spring.

The sections are duck-typed: anything with ``y0_m, y1_m, ei_n_m2, kga_n,
mass_per_length_kg_per_m, rotary_inertia_per_length_kg_m`` (e.g.
:class:`flexmbs.models.roller_geometry.RollerSection`), or use
:func:`uniform_beam_sections`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np
import scipy.linalg

from flexmbs.models.base import ModelError
from flexmbs.models.beam_theory import timoshenko_element_matrices

__all__ = [
    "DEFAULT_N_ELEMENTS",
    "BeamSection",
    "BeamSpring",
    "BeamModes",
    "uniform_beam_sections",
    "element_matrices",
    "beam_modes",
    "roller_beam_modes",
]

DEFAULT_N_ELEMENTS = 200
"""Default number of elements over the whole beam (distributed by length, at least 2 per section).

Measured on the reference press cylinder and anilox roll: f1 and f2 within 2e-5 of the
Richardson-extrapolated limit at 200 elements (0.1 % needs about 20); 406 DOFs solve in about 40 ms.
"""


@dataclass(frozen=True)
class BeamSection:
    """A prismatic beam section for :func:`beam_modes`, ``y0_m <= y <= y1_m``."""

    y0_m: float
    y1_m: float
    ei_n_m2: float
    kga_n: float
    mass_per_length_kg_per_m: float
    rotary_inertia_per_length_kg_m: float


@dataclass(frozen=True)
class BeamSpring:
    """Translational (N/m) and tilting (N m/rad) spring to ground at ``y_m`` (a bearing)."""

    y_m: float
    translational_n_per_m: float = 0.0
    rotational_n_m_per_rad: float = 0.0


@dataclass
class BeamModes:
    """Elastic modes of a beam (rigid-body modes removed).

    Attributes
    ----------
    frequencies_hz
        Ascending, shape ``(n_modes,)``.
    y_m
        Node positions, ascending, shape ``(n_nodes,)``.
    deflection
        ``w`` at the nodes, shape ``(n_nodes, n_modes)``, each mode scaled to
        ``max |w| = 1`` with ``w > 0`` at the first node.
    rotation_rad
        ``psi`` at the nodes with the same scaling (rad per unit deflection).
    n_rigid_modes
        Number of rigid-body modes found and dropped (2 free-free).
    info
        Mesh facts (element count, DOFs).
    """

    frequencies_hz: np.ndarray
    y_m: np.ndarray
    deflection: np.ndarray
    rotation_rad: np.ndarray
    n_rigid_modes: int
    info: dict[str, Any] = field(default_factory=dict)


def uniform_beam_sections(youngs_modulus_pa: float, shear_modulus_pa: float, density_kg_per_m3: float,
                          area_m2: float, second_moment_m4: float, shear_coefficient: float,
                          length_m: float) -> list[BeamSection]:
    """One uniform section ``[0, length_m]`` (to compare with :mod:`flexmbs.models.beam_theory`)."""
    return [BeamSection(0.0, float(length_m), youngs_modulus_pa * second_moment_m4,
                        shear_coefficient * shear_modulus_pa * area_m2, density_kg_per_m3 * area_m2,
                        density_kg_per_m3 * second_moment_m4)]


def element_matrices(ei: float, kga: float, rho_a: float, rho_i: float, h: float) -> tuple[np.ndarray, np.ndarray]:
    """Stiffness and consistent mass of the interdependent-interpolation element, DOFs ``(w1, psi1, w2, psi2)``.

    The element is the one of :mod:`flexmbs.models.beam_theory` (written once there).

    Parameters
    ----------
    ei, kga
        Bending stiffness (N m^2) and shear stiffness (N).
    rho_a, rho_i
        Mass per length (kg/m) and rotary inertia per length (kg m).
    h
        Element length (m).
    """
    return timoshenko_element_matrices(ei, kga, rho_a, rho_i, h)


def _mesh(sections: Sequence[Any], springs: Sequence[BeamSpring], n_elements: int) -> tuple[np.ndarray, list[int]]:
    """Node positions and, per element, the index of its section."""
    y0, y1 = sections[0].y0_m, sections[-1].y1_m
    total = y1 - y0
    breaks = sorted({float(s.y0_m) for s in sections} | {float(sections[-1].y1_m)}
                    | {float(sp.y_m) for sp in springs})
    nodes: list[float] = [breaks[0]]
    owner: list[int] = []
    for a, b in zip(breaks[:-1], breaks[1:]):
        if b - a <= 1e-12 * total:
            continue
        mid = 0.5 * (a + b)
        k = next(i for i, s in enumerate(sections) if s.y0_m <= mid <= s.y1_m)
        n = max(2, int(math.ceil(n_elements * (b - a) / total)))
        nodes.extend(np.linspace(a, b, n + 1)[1:].tolist())
        owner.extend([k] * n)
    return np.array(nodes), owner


def _check_sections(sections: Sequence[Any]) -> None:
    if not sections:
        raise ModelError("beam_modes: no sections")
    for i, s in enumerate(sections):
        vals = (s.ei_n_m2, s.kga_n, s.mass_per_length_kg_per_m, s.rotary_inertia_per_length_kg_m)
        if not (s.y1_m > s.y0_m) or not all(math.isfinite(v) and v > 0 for v in vals):
            raise ModelError(f"beam_modes: section {i} needs y1 > y0 and positive EI, kGA, rho A, rho I")
        if i and abs(s.y0_m - sections[i - 1].y1_m) > 1e-12 * max(1.0, abs(s.y0_m)):
            raise ModelError(f"beam_modes: section {i} starts at {s.y0_m:g} m, not at the end of section {i - 1}")


def beam_modes(sections: Sequence[Any], n_modes: int = 4, *, springs: Sequence[BeamSpring] = (),
               n_elements: int = DEFAULT_N_ELEMENTS) -> BeamModes:
    """Elastic bending modes of a stepped Timoshenko beam in one plane.

    Parameters
    ----------
    sections
        Contiguous sections along ``+y`` (see the module docstring).
    n_modes
        Number of elastic modes returned.
    springs
        Translational/tilting springs to ground (none: free-free).
    n_elements
        Elements over the whole beam (distributed by length; each section and
        each interval between springs gets at least 2).

    Returns
    -------
    BeamModes
        Rigid-body modes (``w = a + b y, psi = b`` not restrained by the
        springs: 2 free-free, fewer with springs) are removed by count.
    """
    _check_sections(sections)
    if int(n_modes) != n_modes or n_modes < 1:
        raise ModelError(f"beam_modes: n_modes = {n_modes!r}; must be an integer >= 1")
    if int(n_elements) != n_elements or n_elements < 2:
        raise ModelError(f"beam_modes: n_elements = {n_elements!r}; must be an integer >= 2")
    y_lo, y_hi = sections[0].y0_m, sections[-1].y1_m
    for sp in springs:
        if not y_lo <= sp.y_m <= y_hi:
            raise ModelError(f"beam_modes: spring at y = {sp.y_m:g} m lies outside the beam [{y_lo:g}, {y_hi:g}] m")
        if sp.translational_n_per_m < 0 or sp.rotational_n_m_per_rad < 0:
            raise ModelError(f"beam_modes: spring at y = {sp.y_m:g} m has a negative stiffness")
    y, owner = _mesh(sections, springs, int(n_elements))
    ndof = 2 * y.size
    k = np.zeros((ndof, ndof))
    m = np.zeros((ndof, ndof))
    for e, sec_index in enumerate(owner):
        s = sections[sec_index]
        ke, me = element_matrices(s.ei_n_m2, s.kga_n, s.mass_per_length_kg_per_m, s.rotary_inertia_per_length_kg_m,
                                  y[e + 1] - y[e])
        sl = slice(2 * e, 2 * e + 4)
        k[sl, sl] += ke
        m[sl, sl] += me
    # rigid-body modes w = a + b (y - y_c), psi = b; springs restrain them with rank R^T K_s R
    y_c = 0.5 * (y_lo + y_hi)
    rigid = np.zeros((ndof, 2))
    rigid[0::2, 0] = 1.0
    rigid[0::2, 1] = y - y_c
    rigid[1::2, 1] = 1.0
    ks = np.zeros((ndof, ndof))
    for sp in springs:
        i = int(np.argmin(np.abs(y - sp.y_m)))
        ks[2 * i, 2 * i] += sp.translational_n_per_m
        ks[2 * i + 1, 2 * i + 1] += sp.rotational_n_m_per_rad
    k += ks
    restrained = rigid.T @ ks @ rigid
    scale = max(np.abs(restrained).max(), 1.0)
    n_rigid = 2 - int(np.linalg.matrix_rank(restrained, tol=1e-12 * scale)) if springs else 2
    n_want = min(int(n_modes) + n_rigid, ndof)
    lam, vec = scipy.linalg.eigh(k, m, subset_by_index=[0, n_want - 1])
    lam, vec = lam[n_rigid:], vec[:, n_rigid:]
    w, psi = vec[0::2, :].copy(), vec[1::2, :].copy()
    for j in range(w.shape[1]):
        i = int(np.argmax(np.abs(w[:, j])))
        s = np.abs(w[i, j]) * (1.0 if w[0, j] >= 0 else -1.0)
        w[:, j] /= s
        psi[:, j] /= s
    freqs = np.sqrt(np.maximum(lam, 0.0)) / (2.0 * math.pi)
    return BeamModes(freqs, y, w, psi, n_rigid, {"n_elements": len(owner), "n_dof": ndof})


def roller_beam_modes(geometry: Any, n_modes: int = 4, *, bearing_springs: tuple[float, float] | None = None,
                      n_elements: int = DEFAULT_N_ELEMENTS) -> BeamModes:
    """Timoshenko FE modes of a :class:`~flexmbs.models.roller_geometry.RollerGeometry`, one bending plane.

    Parameters
    ----------
    geometry
        The stepped roller.
    n_modes
        Elastic modes returned.
    bearing_springs
        ``(translational_n_per_m, rotational_n_m_per_rad)`` at each of the two
        bearings; None: free-free.
    n_elements
        Elements over the roller.
    """
    springs: list[BeamSpring] = []
    if bearing_springs is not None:
        kt, kr = bearing_springs
        springs = [BeamSpring(y, float(kt), float(kr)) for y in geometry.bearing_y_m]
    return beam_modes(geometry.sections, n_modes, springs=springs, n_elements=n_elements)

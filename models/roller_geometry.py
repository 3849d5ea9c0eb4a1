"""Stepped roller geometry: sections along the roller axis and their beam properties.

A roller (press cylinder or anilox roll, seed 000) is, from one end to the
other::

    journal | end plug | tube | end plug | journal

* the **body** (length ``body_length_m``, diameter ``body_outer_diameter_m``)
  is a tube of inner diameter ``body_inner_diameter_m`` closed at each end by a
  solid **end plug** of the body diameter and length ``end_plug_length_m``
  (the body length includes both plugs; the body ends are the *shoulders*);
* a solid **journal** (``journal_diameter_m`` x ``journal_length_m``) sits on
  each plug, outboard of the shoulder;
* each **bearing** lies on its journal, ``bearing_distance_from_journal_end_m``
  from the journal's free end.

Frame (REFERENCE.md): the roller axis is ``y`` with ``y = 0`` at the roller
centre; ``x`` points through the nip, ``z`` is vertical. The roller is
symmetric about ``y = 0``.

Section properties (per section, circular or annular, isotropic material):
``EA``, ``EI`` (diametral, the same about x and z), ``kappa G A`` (Cowper's
shear coefficient of a hollow circle, :func:`hollow_circle_shear_coefficient`),
``GJ`` (torsion, polar moment of the circle), mass per length ``rho A``,
rotary inertia per length ``rho I`` (bending) and ``rho J`` (about the axis).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from flexmbs.models.base import ModelError
from flexmbs.models.parameters import ParameterSet

__all__ = [
    "hollow_circle_shear_coefficient",
    "RollerSection",
    "RollerGeometry",
    "SliceMass",
    "GEOMETRY_KEYS",
]

GEOMETRY_KEYS = (
    "youngs_modulus_pa",
    "poisson_ratio",
    "density_kg_per_m3",
    "body_outer_diameter_m",
    "body_inner_diameter_m",
    "body_length_m",
    "end_plug_length_m",
    "journal_diameter_m",
    "journal_length_m",
    "bearing_distance_from_journal_end_m",
    "print_width_m",
)
"""Parameters a roller geometry is built from (parameter sets ``roller_press_cylinder``, ``roller_anilox``)."""


def hollow_circle_shear_coefficient(poisson_ratio: float, inner_to_outer_ratio: float = 0.0) -> float:
    """Timoshenko shear coefficient of a hollow circle, Cowper (1966).

    ``kappa = 6 (1 + nu) (1 + m^2)^2 / ((7 + 6 nu) (1 + m^2)^2 + (20 + 12 nu) m^2)``
    with ``m = d_inner / d_outer``; ``m = 0`` gives the solid circle
    ``6 (1 + nu) / (7 + 6 nu)`` (0.886 for nu = 0.3), ``m -> 1`` the thin tube
    ``2 (1 + nu) / (4 + 3 nu)`` (0.531).

    Parameters
    ----------
    poisson_ratio
        In (-1, 0.5).
    inner_to_outer_ratio
        ``d_inner / d_outer`` in [0, 1).
    """
    nu = float(poisson_ratio)
    m = float(inner_to_outer_ratio)
    if not -1.0 < nu < 0.5:
        raise ModelError(f"poisson_ratio must lie in (-1, 0.5), got {poisson_ratio}")
    if not 0.0 <= m < 1.0:
        raise ModelError(f"inner_to_outer_ratio must lie in [0, 1), got {inner_to_outer_ratio}")
    m2 = (1.0 + m * m) ** 2
    return 6.0 * (1.0 + nu) * m2 / ((7.0 + 6.0 * nu) * m2 + (20.0 + 12.0 * nu) * m * m)


@dataclass(frozen=True)
class RollerSection:
    """One prismatic (solid or annular) section of the roller, ``y0_m <= y <= y1_m``.

    Attributes
    ----------
    name
        ``"journal"``, ``"end_plug"`` or ``"tube"``.
    y0_m, y1_m
        Axial extent (roller frame, ``y = 0`` at the centre).
    outer_diameter_m, inner_diameter_m
        ``inner_diameter_m = 0`` for a solid section.
    youngs_modulus_pa, shear_modulus_pa, density_kg_per_m3, shear_coefficient
        Material and Cowper shear coefficient of this section.
    """

    name: str
    y0_m: float
    y1_m: float
    outer_diameter_m: float
    inner_diameter_m: float
    youngs_modulus_pa: float
    shear_modulus_pa: float
    density_kg_per_m3: float
    shear_coefficient: float

    @property
    def length_m(self) -> float:
        return self.y1_m - self.y0_m

    @property
    def area_m2(self) -> float:
        return math.pi / 4.0 * (self.outer_diameter_m**2 - self.inner_diameter_m**2)

    @property
    def second_moment_m4(self) -> float:
        """Diametral second moment of area ``pi/64 (D^4 - d^4)`` (about x and about z)."""
        return math.pi / 64.0 * (self.outer_diameter_m**4 - self.inner_diameter_m**4)

    @property
    def polar_moment_m4(self) -> float:
        """Polar moment ``pi/32 (D^4 - d^4)`` (torsion constant of a circular section)."""
        return 2.0 * self.second_moment_m4

    @property
    def ea_n(self) -> float:
        return self.youngs_modulus_pa * self.area_m2

    @property
    def ei_n_m2(self) -> float:
        return self.youngs_modulus_pa * self.second_moment_m4

    @property
    def kga_n(self) -> float:
        return self.shear_coefficient * self.shear_modulus_pa * self.area_m2

    @property
    def gj_n_m2(self) -> float:
        return self.shear_modulus_pa * self.polar_moment_m4

    @property
    def mass_per_length_kg_per_m(self) -> float:
        return self.density_kg_per_m3 * self.area_m2

    @property
    def rotary_inertia_per_length_kg_m(self) -> float:
        """``rho I``: bending rotary inertia per unit length (about x or z), kg m."""
        return self.density_kg_per_m3 * self.second_moment_m4

    @property
    def polar_inertia_per_length_kg_m(self) -> float:
        """``rho J``: mass moment of inertia about the axis per unit length, kg m."""
        return self.density_kg_per_m3 * self.polar_moment_m4

    @property
    def mass_kg(self) -> float:
        return self.mass_per_length_kg_per_m * self.length_m


@dataclass(frozen=True)
class SliceMass:
    """Rigid-body mass properties of the part of the roller between two axial stations.

    ``com_y_m`` on the axis (the roller is axisymmetric); inertias about the
    centre of mass: ``inertia_axial_kg_m2`` about the axis (y), ``inertia_transverse_kg_m2``
    about x and about z (equal).
    """

    y0_m: float
    y1_m: float
    mass_kg: float
    com_y_m: float
    inertia_axial_kg_m2: float
    inertia_transverse_kg_m2: float


@dataclass(frozen=True)
class RollerGeometry:
    """The stepped roller: five sections, shoulders, bearings and print width.

    Build with :meth:`from_params`. Sections are ordered along ``+y`` and
    tile ``[-length_m / 2, length_m / 2]`` without gaps.
    """

    name: str
    sections: tuple[RollerSection, ...]
    shoulder_y_m: tuple[float, float]
    bearing_y_m: tuple[float, float]
    print_width_y_m: tuple[float, float]
    body_outer_radius_m: float

    # ------------------------------------------------------------------ build
    @classmethod
    def from_params(cls, params: ParameterSet) -> "RollerGeometry":
        """Geometry from a roller parameter set (keys :data:`GEOMETRY_KEYS`).

        Raises
        ------
        ModelError
            One line, for non-positive values, an inner diameter not smaller
            than the outer, end plugs that do not fit in the body, a journal
            wider than the body, a bearing outside its journal or a print
            width wider than the body.
        """
        v = {}
        for key in GEOMETRY_KEYS:
            val = params[key]
            if isinstance(val, tuple):
                raise ModelError(f"{params.name}: parameter '{key}' must be a single number")
            v[key] = float(val)
            if key != "poisson_ratio" and not (math.isfinite(v[key]) and v[key] > 0.0):
                raise ModelError(f"{params.name}: {key} = {v[key]:g} must be positive")
        nu = v["poisson_ratio"]
        if not -1.0 < nu < 0.5:
            raise ModelError(f"{params.name}: poisson_ratio = {nu:g} must lie in (-1, 0.5)")
        d_o, d_i = v["body_outer_diameter_m"], v["body_inner_diameter_m"]
        l_body, l_plug = v["body_length_m"], v["end_plug_length_m"]
        d_j, l_j = v["journal_diameter_m"], v["journal_length_m"]
        a_bearing = v["bearing_distance_from_journal_end_m"]
        if d_i >= d_o:
            raise ModelError(f"{params.name}: body_inner_diameter_m = {d_i:g} m must be smaller than "
                             f"body_outer_diameter_m = {d_o:g} m")
        if 2.0 * l_plug >= l_body:
            raise ModelError(f"{params.name}: two end plugs (2 x end_plug_length_m = {2 * l_plug:g} m) must be shorter "
                             f"than body_length_m = {l_body:g} m")
        if d_j > d_o:
            raise ModelError(f"{params.name}: journal_diameter_m = {d_j:g} m must not exceed "
                             f"body_outer_diameter_m = {d_o:g} m")
        if a_bearing >= l_j:
            raise ModelError(f"{params.name}: bearing_distance_from_journal_end_m = {a_bearing:g} m puts the bearing "
                             f"outside its journal (journal_length_m = {l_j:g} m)")
        if v["print_width_m"] > l_body:
            raise ModelError(f"{params.name}: print_width_m = {v['print_width_m']:g} m is wider than "
                             f"body_length_m = {l_body:g} m")
        e, rho = v["youngs_modulus_pa"], v["density_kg_per_m3"]
        g = e / (2.0 * (1.0 + nu))
        half_body = 0.5 * l_body
        half_total = half_body + l_j
        stations = [-half_total, -half_body, -half_body + l_plug, half_body - l_plug, half_body, half_total]
        kinds = [("journal", d_j, 0.0), ("end_plug", d_o, 0.0), ("tube", d_o, d_i), ("end_plug", d_o, 0.0),
                 ("journal", d_j, 0.0)]
        sections = tuple(
            RollerSection(name, stations[k], stations[k + 1], dout, din, e, g, rho,
                          hollow_circle_shear_coefficient(nu, din / dout))
            for k, (name, dout, din) in enumerate(kinds)
        )
        bearing = half_total - a_bearing
        half_print = 0.5 * v["print_width_m"]
        return cls(params.name, sections, (-half_body, half_body), (-bearing, bearing), (-half_print, half_print),
                   0.5 * d_o)

    # ------------------------------------------------------------------ facts
    @property
    def y_min_m(self) -> float:
        return self.sections[0].y0_m

    @property
    def y_max_m(self) -> float:
        return self.sections[-1].y1_m

    @property
    def length_m(self) -> float:
        """Overall length (journal end to journal end)."""
        return self.y_max_m - self.y_min_m

    @property
    def mass_kg(self) -> float:
        return float(sum(s.mass_kg for s in self.sections))

    @property
    def stations_m(self) -> np.ndarray:
        """Section boundaries along y, ascending (``len(sections) + 1`` values)."""
        return np.array([self.sections[0].y0_m] + [s.y1_m for s in self.sections])

    def section_at(self, y_m: float) -> RollerSection:
        """The section containing ``y_m`` (a boundary belongs to the section on its +y side, the end to the last)."""
        y = float(y_m)
        if not self.y_min_m - 1e-12 <= y <= self.y_max_m + 1e-12:
            raise ModelError(f"y = {y:g} m lies outside the roller [{self.y_min_m:g}, {self.y_max_m:g}] m")
        for s in self.sections:
            if y < s.y1_m:
                return s
        return self.sections[-1]

    def pieces(self, y0_m: float, y1_m: float) -> list[tuple[RollerSection, float, float]]:
        """Sections cut to ``[y0, y1]`` (ascending or not): list of ``(section, a, b)`` with ``a < b``."""
        lo, hi = min(y0_m, y1_m), max(y0_m, y1_m)
        out = []
        for s in self.sections:
            a, b = max(lo, s.y0_m), min(hi, s.y1_m)
            if b > a:
                out.append((s, a, b))
        return out

    def slice_mass(self, y0_m: float, y1_m: float) -> SliceMass:
        """Exact mass, centre of mass and inertia of the roller material between ``y0_m`` and ``y1_m``.

        Each piece is a solid or hollow cylinder: transverse inertia about its
        own centre ``rho I l + m l^2 / 12``, moved to the slice's centre of mass
        (parallel axes); axial inertia ``rho J l``.
        """
        if not y1_m > y0_m:
            raise ModelError(f"slice [{y0_m:g}, {y1_m:g}] m is empty")
        pieces = self.pieces(y0_m, y1_m)
        masses = np.array([s.mass_per_length_kg_per_m * (b - a) for s, a, b in pieces])
        centres = np.array([0.5 * (a + b) for _, a, b in pieces])
        mass = float(masses.sum())
        com = float(masses @ centres / mass)
        i_ax = float(sum(s.polar_inertia_per_length_kg_m * (b - a) for s, a, b in pieces))
        i_tr = float(sum(s.rotary_inertia_per_length_kg_m * (b - a) + m * ((b - a) ** 2 / 12.0 + (c - com) ** 2)
                         for (s, a, b), m, c in zip(pieces, masses, centres)))
        return SliceMass(float(y0_m), float(y1_m), mass, com, i_ax, i_tr)

    def span_compliance(self, y0_m: float, y1_m: float, y_ref_m: float, include_bending_shear: bool = True) -> np.ndarray:
        """Exact 6x6 compliance of the massless beam span ``[y0, y1]`` at the point ``y_ref_m``.

        The span is clamped at ``y0_m`` and loaded at ``y1_m``'s side through a
        rigid body by a force ``F`` and a moment ``M`` acting at the axis point
        ``y_ref_m`` (global x, y, z components). The returned ``C`` gives the
        displacement and small rotation of that rigid body at ``y_ref_m``,
        ``[du; dtheta] = C [F; M]`` (complementary energy of the span, sections
        in series):

        ``C = integral B(s)^T S(s) B(s) ds``, section resultants
        ``[F; M + (p_ref - p(s)) x F] = B(s) [F; M]``, section compliance
        ``S = diag(1/kGA, 1/EA, 1/kGA, 1/EI, 1/GJ, 1/EI)``.

        The result holds the bending/shear coupling exactly: away from the
        span's elastic centre a force bends the span (off-diagonal terms) and
        ``C_FF`` contains the bending part ``integral (y_ref - s)^2 / EI``.

        Parameters
        ----------
        y0_m, y1_m
            Span ends (``y0 < y1``).
        y_ref_m
            Where the load acts and the relative motion is measured.
        include_bending_shear
            False: drop the bending contribution to the translational terms
            (``C_FF`` keeps only ``integral 1/kGA``, no coupling), the classic
            "Hencky" chain of rotational springs plus shear springs.
        """
        if not y1_m > y0_m:
            raise ModelError(f"span [{y0_m:g}, {y1_m:g}] m is empty")
        xg, wg = np.polynomial.legendre.leggauss(2)  # exact: the integrand is quadratic in s per piece
        c = np.zeros((6, 6))
        for sec, a, b in self.pieces(y0_m, y1_m):
            s_diag = np.array([1.0 / sec.kga_n, 1.0 / sec.ea_n, 1.0 / sec.kga_n,
                               1.0 / sec.ei_n_m2, 1.0 / sec.gj_n_m2, 1.0 / sec.ei_n_m2])
            for x, w in zip(xg, wg):
                s = 0.5 * (a + b) + 0.5 * (b - a) * x
                r = y_ref_m - s if include_bending_shear else 0.0
                bmat = np.eye(6)
                # (p_ref - p(s)) x F with p = (0, y, 0): (r Fz, 0, -r Fx)
                bmat[3, 2] = r
                bmat[5, 0] = -r
                c += 0.5 * (b - a) * w * (bmat.T * s_diag) @ bmat
        return c

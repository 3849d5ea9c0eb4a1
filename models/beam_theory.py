"""Closed-form and semi-analytic references for uniform beams (pure numpy/scipy).

Euler–Bernoulli (EB) frequencies come from the roots ``beta L`` of the
characteristic equations, found with :func:`scipy.optimize.brentq`:

* clamped-free: ``cos(x) cosh(x) + 1 = 0`` (1.8751, 4.6941, 7.8548, ...)
* free-free:    ``cos(x) cosh(x) - 1 = 0`` (4.7300, 7.8532, ...; the double
  root ``x = 0`` of the rigid-body modes is excluded)

and ``f_n = (beta_n L)^2 / (2 pi L^2) * sqrt(E I / (rho A))``.

Timoshenko frequencies (shear deformation and rotary inertia) are the roots
of the determinant of the boundary conditions of the exact solution of

    rho A w_tt = kappa G A (w'' - psi'),
    rho I psi_tt = E I psi'' + kappa G A (w' - psi),

the standard form of Huang (1961). With ``Omega^2 = rho A omega^2 L^4 / (E I)``,
``r^2 = I / (A L^2)`` and ``e = E I / (kappa G A L^2)`` the spatial
exponents ``sigma = (lambda L)^2`` solve

    sigma^2 + Omega^2 (r^2 + e) sigma + Omega^2 (Omega^2 r^2 e - 1) = 0,

and the solution is written in a basis that is an entire function of
``sigma`` (``cosh(sqrt(sigma) xi)`` and ``sinh(sqrt(sigma) xi)/sqrt(sigma)``,
which become ``cos`` and ``sin`` above the cut-off frequency
``omega_c = sqrt(kappa G A / (rho I))``), so the determinant is a smooth
function of ``Omega`` with no spurious sign changes at the cut-off. Its roots
are bracketed on a fine grid below the EB frequencies (Timoshenko's n-th
frequency is never above EB's n-th, by min-max) and refined with brentq.
:func:`timoshenko_fe_frequencies_hz` is an independent cross-check: a 2-node
Timoshenko finite element with interdependent (shear-locking-free) shape
functions, exact static stiffness and consistent mass including rotary
inertia (Friedman & Kosmatka 1993).
"""

from __future__ import annotations

import math

import numpy as np
import scipy.linalg
import scipy.optimize

__all__ = [
    "BeamTheoryError",
    "rectangle_area_m2",
    "rectangle_second_moment_m4",
    "isotropic_shear_modulus_pa",
    "rectangle_shear_coefficient",
    "cantilever_beta_l",
    "free_free_beta_l",
    "cantilever_frequencies_eb_hz",
    "free_free_frequencies_eb_hz",
    "cantilever_frequencies_timoshenko_hz",
    "free_free_frequencies_timoshenko_hz",
    "timoshenko_fe_frequencies_hz",
    "cantilever_tip_deflection_m",
]

_MAX_MODES = 50
_BOUNDARIES = ("clamped-free", "free-free")


class BeamTheoryError(ValueError):
    """Invalid input to a beam formula; the message is one line."""


def _positive(**values: float) -> None:
    for name, value in values.items():
        v = float(value)
        if not (math.isfinite(v) and v > 0.0):
            raise BeamTheoryError(f"{name} must be positive and finite, got {value}")


def _n_modes(n_modes: int) -> int:
    n = int(n_modes)
    if n != n_modes or not 1 <= n <= _MAX_MODES:
        raise BeamTheoryError(f"n_modes must be an integer in [1, {_MAX_MODES}], got {n_modes}")
    return n


# ----------------------------------------------------------------------------
# section and material helpers
# ----------------------------------------------------------------------------


def rectangle_area_m2(width_m: float, height_m: float) -> float:
    """Area ``b h`` of a solid rectangle, m^2."""
    _positive(width_m=width_m, height_m=height_m)
    return float(width_m) * float(height_m)


def rectangle_second_moment_m4(width_m: float, height_m: float) -> float:
    """Second moment ``b h^3 / 12`` of a solid rectangle bending across its height, m^4.

    ``height_m`` is the side in the plane of bending (seed 001 default: the
    10 mm side in the plane of motion).
    """
    _positive(width_m=width_m, height_m=height_m)
    return float(width_m) * float(height_m) ** 3 / 12.0


def isotropic_shear_modulus_pa(youngs_modulus_pa: float, poisson_ratio: float) -> float:
    """Shear modulus ``E / (2 (1 + nu))`` of an isotropic material, Pa."""
    _positive(youngs_modulus_pa=youngs_modulus_pa)
    nu = float(poisson_ratio)
    if not -1.0 < nu < 0.5:
        raise BeamTheoryError(f"poisson_ratio must lie in (-1, 0.5), got {poisson_ratio}")
    return float(youngs_modulus_pa) / (2.0 * (1.0 + nu))


def rectangle_shear_coefficient(poisson_ratio: float) -> float:
    """Timoshenko shear coefficient of a solid rectangle, Cowper (1966): ``10 (1 + nu) / (12 + 11 nu)``."""
    nu = float(poisson_ratio)
    if not -1.0 < nu < 0.5:
        raise BeamTheoryError(f"poisson_ratio must lie in (-1, 0.5), got {poisson_ratio}")
    return 10.0 * (1.0 + nu) / (12.0 + 11.0 * nu)


# ----------------------------------------------------------------------------
# Euler–Bernoulli
# ----------------------------------------------------------------------------


def cantilever_beta_l(n_modes: int = 3) -> np.ndarray:
    """Roots ``beta_n L`` of ``cos(x) cosh(x) + 1 = 0`` (clamped-free), ascending.

    Solved as ``cos(x) + 1/cosh(x) = 0`` (no overflow); root ``n`` lies in
    ``((n - 1) pi, n pi)``.
    """
    n = _n_modes(n_modes)

    def g(x: float) -> float:
        return math.cos(x) + 1.0 / math.cosh(x)

    return np.array([scipy.optimize.brentq(g, (k - 1) * math.pi + 1e-12, k * math.pi, xtol=1e-15, rtol=1e-15)
                     for k in range(1, n + 1)])


def free_free_beta_l(n_modes: int = 3) -> np.ndarray:
    """Non-zero roots ``beta_n L`` of ``cos(x) cosh(x) - 1 = 0`` (free-free), ascending.

    Solved as ``cos(x) - 1/cosh(x) = 0``; elastic root ``n`` lies in
    ``(n pi, (n + 1) pi)``.
    """
    n = _n_modes(n_modes)

    def g(x: float) -> float:
        return math.cos(x) - 1.0 / math.cosh(x)

    return np.array([scipy.optimize.brentq(g, k * math.pi, (k + 1) * math.pi, xtol=1e-15, rtol=1e-15)
                     for k in range(1, n + 1)])


def _eb_hz(beta_l: np.ndarray, youngs_modulus_pa: float, density_kg_per_m3: float, area_m2: float,
           second_moment_m4: float, length_m: float) -> np.ndarray:
    _positive(youngs_modulus_pa=youngs_modulus_pa, density_kg_per_m3=density_kg_per_m3, area_m2=area_m2,
              second_moment_m4=second_moment_m4, length_m=length_m)
    c = math.sqrt(youngs_modulus_pa * second_moment_m4 / (density_kg_per_m3 * area_m2))
    return beta_l**2 / (2.0 * math.pi * length_m**2) * c


def cantilever_frequencies_eb_hz(
    youngs_modulus_pa: float,
    density_kg_per_m3: float,
    area_m2: float,
    second_moment_m4: float,
    length_m: float,
    n_modes: int = 3,
) -> np.ndarray:
    """Euler–Bernoulli clamped-free bending frequencies, Hz, shape ``(n_modes,)``."""
    return _eb_hz(cantilever_beta_l(n_modes), youngs_modulus_pa, density_kg_per_m3, area_m2,
                  second_moment_m4, length_m)


def free_free_frequencies_eb_hz(
    youngs_modulus_pa: float,
    density_kg_per_m3: float,
    area_m2: float,
    second_moment_m4: float,
    length_m: float,
    n_modes: int = 3,
) -> np.ndarray:
    """Euler–Bernoulli free-free elastic bending frequencies, Hz (rigid modes excluded)."""
    return _eb_hz(free_free_beta_l(n_modes), youngs_modulus_pa, density_kg_per_m3, area_m2,
                  second_moment_m4, length_m)


# ----------------------------------------------------------------------------
# Timoshenko, exact (determinant of the boundary conditions)
# ----------------------------------------------------------------------------


def _c_and_s(sigma: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``C = cosh(sqrt(sigma))`` and ``S = sinh(sqrt(sigma))/sqrt(sigma)`` for real sigma of any sign."""
    pos = sigma > 0.0
    root = np.sqrt(np.abs(sigma))
    safe = np.where(root > 0.0, root, 1.0)
    c = np.where(pos, np.cosh(root), np.cos(root))
    s = np.where(root > 0.0, np.where(pos, np.sinh(root), np.sin(root)) / safe, 1.0)
    return c, s


def _timoshenko_det(omega: np.ndarray, r2: float, e: float, boundary: str) -> np.ndarray:
    """Sign-faithful, scaled determinant of the BC matrix at non-dimensional frequencies ``omega``."""
    w2 = omega**2
    b = w2 * (r2 + e)
    c = w2 * (w2 * r2 * e - 1.0)
    disc = np.sqrt(b * b - 4.0 * c)
    s_big = -0.5 * (b + disc)  # the negative root, computed without cancellation
    s_small = c / s_big
    q = w2 * e
    mats = np.zeros(omega.shape + (4, 4))
    for j, sig in enumerate((s_small, s_big)):
        cj, sj = _c_and_s(sig)
        scale = 1.0 / np.maximum(1.0, np.abs(cj))  # positive column scaling keeps the sign
        pq = sig + q
        if boundary == "clamped-free":
            mats[..., 0, j] = 1.0
            mats[..., 1, j] = 0.0
            mats[..., 0, 2 + j] = 0.0
            mats[..., 1, 2 + j] = pq
        else:  # free-free
            mats[..., 0, j] = pq
            mats[..., 1, j] = 0.0
            mats[..., 0, 2 + j] = 0.0
            mats[..., 1, 2 + j] = 1.0
        mats[..., 2, j] = pq * cj
        mats[..., 3, j] = sj
        mats[..., 2, 2 + j] = pq * sig * sj
        mats[..., 3, 2 + j] = cj
        mats[..., :, j] *= scale[..., None]
        mats[..., :, 2 + j] *= scale[..., None]
    return np.linalg.det(mats)


def _timoshenko_hz(youngs_modulus_pa: float, shear_modulus_pa: float, density_kg_per_m3: float, area_m2: float,
                   second_moment_m4: float, shear_coefficient: float, length_m: float, n_modes: int,
                   boundary: str) -> np.ndarray:
    _positive(youngs_modulus_pa=youngs_modulus_pa, shear_modulus_pa=shear_modulus_pa,
              density_kg_per_m3=density_kg_per_m3, area_m2=area_m2, second_moment_m4=second_moment_m4,
              shear_coefficient=shear_coefficient, length_m=length_m)
    n = _n_modes(n_modes)
    ei = youngs_modulus_pa * second_moment_m4
    r2 = second_moment_m4 / (area_m2 * length_m**2)
    e = ei / (shear_coefficient * shear_modulus_pa * area_m2 * length_m**2)
    beta_l = cantilever_beta_l(n) if boundary == "clamped-free" else free_free_beta_l(n)
    omega_eb = beta_l**2
    upper = 1.02 * omega_eb[-1]
    lower = 1e-4 * omega_eb[0]

    def det(x: float) -> float:
        return float(_timoshenko_det(np.array([x]), r2, e, boundary)[0])

    roots: list[float] = []
    for points in (400 * (n + 1), 4000 * (n + 1), 40000 * (n + 1)):
        grid = np.linspace(lower, upper, points)
        d = _timoshenko_det(grid, r2, e, boundary)
        change = np.nonzero(np.sign(d[:-1]) * np.sign(d[1:]) < 0.0)[0]
        roots = [scipy.optimize.brentq(det, grid[i], grid[i + 1], xtol=1e-14, rtol=1e-14) for i in change]
        if len(roots) >= n:
            break
    if len(roots) < n:
        raise BeamTheoryError(f"found {len(roots)} Timoshenko roots below the EB bound, {n} requested")
    omega = np.array(roots[:n])
    return omega / (2.0 * math.pi * length_m**2) * math.sqrt(ei / (density_kg_per_m3 * area_m2))


def cantilever_frequencies_timoshenko_hz(
    youngs_modulus_pa: float,
    shear_modulus_pa: float,
    density_kg_per_m3: float,
    area_m2: float,
    second_moment_m4: float,
    shear_coefficient: float,
    length_m: float,
    n_modes: int = 3,
) -> np.ndarray:
    """Timoshenko clamped-free bending frequencies, Hz (exact frequency equation).

    Clamped at ``x = 0`` (``w = psi = 0``), free at ``x = L`` (moment
    ``E I psi' = 0``, shear ``kappa G A (w' - psi) = 0``). Includes modes of
    the second spectrum above the cut-off, in ascending order.
    """
    return _timoshenko_hz(youngs_modulus_pa, shear_modulus_pa, density_kg_per_m3, area_m2, second_moment_m4,
                          shear_coefficient, length_m, n_modes, "clamped-free")


def free_free_frequencies_timoshenko_hz(
    youngs_modulus_pa: float,
    shear_modulus_pa: float,
    density_kg_per_m3: float,
    area_m2: float,
    second_moment_m4: float,
    shear_coefficient: float,
    length_m: float,
    n_modes: int = 3,
) -> np.ndarray:
    """Timoshenko free-free elastic bending frequencies, Hz (rigid modes excluded)."""
    return _timoshenko_hz(youngs_modulus_pa, shear_modulus_pa, density_kg_per_m3, area_m2, second_moment_m4,
                          shear_coefficient, length_m, n_modes, "free-free")


# ----------------------------------------------------------------------------
# Timoshenko finite element (cross-check)
# ----------------------------------------------------------------------------


def timoshenko_element_matrices(ei: float, kga: float, rho_a: float, rho_i: float, h: float) -> tuple[np.ndarray, np.ndarray]:
    """Stiffness and consistent mass of a 2-node Timoshenko element (interdependent interpolation, exact
    shape functions of the static Timoshenko beam), DOFs ``(w1, psi1, w2, psi2)``; symmetrised."""
    phi = 12.0 * ei / (kga * h * h)
    g = 1.0 / (1.0 + phi)
    xg, wg = np.polynomial.legendre.leggauss(5)
    xi = 0.5 * (xg + 1.0)
    wq = 0.5 * wg * h
    # deflection shape functions N_w and their x-derivatives, rotation shape functions N_psi and derivatives
    nw = g * np.array([2 * xi**3 - 3 * xi**2 - phi * xi + 1 + phi,
                       h * (xi**3 - (2 + phi / 2) * xi**2 + (1 + phi / 2) * xi),
                       -2 * xi**3 + 3 * xi**2 + phi * xi,
                       h * (xi**3 - (1 - phi / 2) * xi**2 - (phi / 2) * xi)])
    dnw = g / h * np.array([6 * xi**2 - 6 * xi - phi,
                            h * (3 * xi**2 - (4 + phi) * xi + 1 + phi / 2),
                            -6 * xi**2 + 6 * xi + phi,
                            h * (3 * xi**2 - (2 - phi) * xi - phi / 2)])
    npsi = g * np.array([6.0 / h * (xi**2 - xi),
                         3 * xi**2 - (4 + phi) * xi + 1 + phi,
                         -6.0 / h * (xi**2 - xi),
                         3 * xi**2 - (2 - phi) * xi])
    dnpsi = g / h * np.array([6.0 / h * (2 * xi - 1),
                              6 * xi - (4 + phi),
                              -6.0 / h * (2 * xi - 1),
                              6 * xi - (2 - phi)])
    gam = dnw - npsi
    k = ei * (dnpsi * wq) @ dnpsi.T + kga * (gam * wq) @ gam.T
    m = rho_a * (nw * wq) @ nw.T + rho_i * (npsi * wq) @ npsi.T
    return 0.5 * (k + k.T), 0.5 * (m + m.T)


def timoshenko_fe_frequencies_hz(
    youngs_modulus_pa: float,
    shear_modulus_pa: float,
    density_kg_per_m3: float,
    area_m2: float,
    second_moment_m4: float,
    shear_coefficient: float,
    length_m: float,
    n_modes: int = 3,
    *,
    boundary: str = "clamped-free",
    n_elements: int = 200,
) -> np.ndarray:
    """Timoshenko bending frequencies by finite elements, Hz (cross-check of the exact solution).

    Uniform mesh of 2-node elements with interdependent interpolation
    (cubic deflection, quadratic rotation, constant shear strain; exact for
    static loads, free of shear locking) and consistent mass with rotary
    inertia ``rho I``. Frequencies converge from above; once elements are
    shorter than about the section depth (``phi = 12 E I / (kappa G A h^2) >> 1``)
    the element behaves like a linear shear element and the error falls like
    ``n_elements^-2`` (measured: link 1 of seed 001, 200 elements, mode 3
    high by 2e-6). Beyond about 300 elements rounding (the stiffness
    matrix's condition number) limits the lowest frequency to about 1e-8.

    Parameters
    ----------
    boundary
        ``"clamped-free"`` or ``"free-free"`` (the two rigid modes dropped).
    n_elements
        Number of elements (>= 2 n_modes).
    """
    _positive(youngs_modulus_pa=youngs_modulus_pa, shear_modulus_pa=shear_modulus_pa,
              density_kg_per_m3=density_kg_per_m3, area_m2=area_m2, second_moment_m4=second_moment_m4,
              shear_coefficient=shear_coefficient, length_m=length_m)
    n = _n_modes(n_modes)
    if boundary not in _BOUNDARIES:
        raise BeamTheoryError(f"unknown boundary '{boundary}'; valid: {', '.join(_BOUNDARIES)}")
    ne = int(n_elements)
    if ne != n_elements or ne < 2 * n:
        raise BeamTheoryError(f"n_elements must be an integer >= 2 n_modes = {2 * n}, got {n_elements}")
    h = length_m / ne
    ke, me = timoshenko_element_matrices(youngs_modulus_pa * second_moment_m4, shear_coefficient * shear_modulus_pa * area_m2,
                               density_kg_per_m3 * area_m2, density_kg_per_m3 * second_moment_m4, h)
    ndof = 2 * (ne + 1)
    k = np.zeros((ndof, ndof))
    m = np.zeros((ndof, ndof))
    for i in range(ne):
        sl = slice(2 * i, 2 * i + 4)
        k[sl, sl] += ke
        m[sl, sl] += me
    skip = 0
    if boundary == "clamped-free":
        k, m = k[2:, 2:], m[2:, 2:]
    else:
        skip = 2
    lam = scipy.linalg.eigh(k, m, eigvals_only=True, subset_by_index=[0, skip + n - 1])
    return np.sqrt(np.maximum(lam[skip:], 0.0)) / (2.0 * math.pi)


# ----------------------------------------------------------------------------
# static deflection
# ----------------------------------------------------------------------------


def cantilever_tip_deflection_m(
    length_m: float,
    youngs_modulus_pa: float,
    second_moment_m4: float,
    *,
    force_n: float = 0.0,
    moment_n_m: float = 0.0,
    shear_modulus_pa: float | None = None,
    area_m2: float | None = None,
    shear_coefficient: float | None = None,
) -> float:
    """Tip deflection of a cantilever under a tip force and/or tip moment, m.

    ``delta = F L^3 / (3 E I) + M L^2 / (2 E I) [+ F L / (kappa G A)]``; the
    shear term (Timoshenko) is added when ``shear_modulus_pa``, ``area_m2``
    and ``shear_coefficient`` are all given (a tip moment causes no shear).
    """
    _positive(length_m=length_m, youngs_modulus_pa=youngs_modulus_pa, second_moment_m4=second_moment_m4)
    f, mo = float(force_n), float(moment_n_m)
    if not (math.isfinite(f) and math.isfinite(mo)):
        raise BeamTheoryError("force_n and moment_n_m must be finite")
    shear = (shear_modulus_pa, area_m2, shear_coefficient)
    if any(v is not None for v in shear) and not all(v is not None for v in shear):
        raise BeamTheoryError("the shear term needs shear_modulus_pa, area_m2 and shear_coefficient together")
    ei = youngs_modulus_pa * second_moment_m4
    delta = f * length_m**3 / (3.0 * ei) + mo * length_m**2 / (2.0 * ei)
    if shear_modulus_pa is not None:
        _positive(shear_modulus_pa=shear_modulus_pa, area_m2=area_m2, shear_coefficient=shear_coefficient)
        delta += f * length_m / (shear_coefficient * shear_modulus_pa * area_m2)
    return float(delta)

"""Geometry, options and loads shared by every two-link arm builder.

Frame: the arm moves in the x-y plane, joint axes along z, joint 1 at the
origin. Gravity (option ``gravity="in_plane"``, default) acts along -y.
Angles: ``theta1`` is link 1's angle from the +x axis, ``theta2`` the
relative angle of link 2 to link 1. ``start="hanging"`` (default) is
theta1 = -pi/2, theta2 = 0 (arm hanging at rest); ``"horizontal"`` is
theta1 = theta2 = 0.

Section: the option ``in_plane_side`` (default ``"short"``: the 10 mm side
lies in the plane of motion, so in-plane bending is about the weak axis)
selects which side of the rectangle is the in-plane thickness ``h``; the
other side ``b`` is out of plane. In-plane bending uses I = b h^3 / 12.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

from flexmbs.models.base import ModelError
from flexmbs.models.parameters import ParameterSet

__all__ = ["ArmOptions", "LinkGeometry", "link_geometry", "torque_n_m", "initial_angles_rad", "gravity_vector", "rigid_arm_linear_modes"]


@dataclass(frozen=True)
class ArmOptions:
    """Structural options of the arm (each with its default).

    Parameters
    ----------
    in_plane_side
        ``"short"`` (default, the 10 mm side in the plane of motion) or ``"long"``.
    gravity
        ``"in_plane"`` (default, along -y) or ``"none"``.
    start
        ``"hanging"`` (default) or ``"horizontal"``.
    """

    in_plane_side: str = "short"
    gravity: str = "in_plane"
    start: str = "hanging"

    def __post_init__(self) -> None:
        allowed = {"in_plane_side": ("short", "long"), "gravity": ("in_plane", "none"), "start": ("hanging", "horizontal")}
        for name, values in allowed.items():
            v = getattr(self, name)
            if v not in values:
                raise ModelError(f"arm option {name}='{v}' is not allowed; allowed: {', '.join(values)}")

    def to_dict(self) -> dict[str, str]:
        return asdict(self)


@dataclass(frozen=True)
class LinkGeometry:
    """Derived properties of one link (SI)."""

    length_m: float
    thickness_in_plane_m: float
    width_out_of_plane_m: float
    area_m2: float
    second_moment_in_plane_m4: float
    second_moment_out_of_plane_m4: float
    mass_kg: float
    density_kg_per_m3: float
    youngs_modulus_pa: float
    poisson_ratio: float

    @property
    def shear_modulus_pa(self) -> float:
        return self.youngs_modulus_pa / (2.0 * (1.0 + self.poisson_ratio))

    @property
    def inertia_about_joint_kg_m2(self) -> float:
        """Planar moment of inertia about the proximal joint axis (slender bar plus section term)."""
        m, length, h = self.mass_kg, self.length_m, self.thickness_in_plane_m
        return m * (length**2 / 3.0 + h**2 / 12.0)


def link_geometry(params: ParameterSet, link: int, options: ArmOptions | None = None) -> LinkGeometry:
    """Geometry and material of link 1 or 2 from the parameter set."""
    opts = options or ArmOptions()
    if link not in (1, 2):
        raise ModelError(f"link must be 1 or 2, got {link}")
    length = float(params[f"link{link}_length_m"])
    long_side = float(params["section_long_side_m"])
    short_side = float(params["section_short_side_m"])
    h, b = (short_side, long_side) if opts.in_plane_side == "short" else (long_side, short_side)
    if max(h, b) > 0.5 * length:
        raise ModelError(f"link {link}: section {long_side} x {short_side} m is not slender for length {length} m")
    rho = float(params["density_kg_per_m3"])
    area = h * b
    return LinkGeometry(
        length_m=length,
        thickness_in_plane_m=h,
        width_out_of_plane_m=b,
        area_m2=area,
        second_moment_in_plane_m4=b * h**3 / 12.0,
        second_moment_out_of_plane_m4=h * b**3 / 12.0,
        mass_kg=rho * area * length,
        density_kg_per_m3=rho,
        youngs_modulus_pa=float(params["youngs_modulus_pa"]),
        poisson_ratio=float(params["poisson_ratio"]),
    )


DEFAULT_MESH_SIZE_M = 0.0075
"""FFRF link mesh size (second-order tetrahedra): first in-plane frequency of both links within
0.4 % of a 3.3 mm mesh (10 mm: link 2 +0.67 %), at about the cost of 10 mm."""

TORQUE_OFF_SLACK_S = 1e-9
"""A step landing on t_off (up to this slack) still carries the torque."""


def torque_n_m(params: ParameterSet, joint: int, t_s: float) -> float:
    """Joint torque tau_i(t) = tau_i0 sin(omega t) for 0 <= t <= t_off, else 0 (seed 001, eq. 8)."""
    amp = float(params[f"torque{joint}_amplitude_n_m"])
    t_off = float(params["torque_off_time_s"])
    # Sensor/solver times drift by ~1e-12 s: a step landing on t_off keeps its torque deterministically.
    if t_s > t_off + TORQUE_OFF_SLACK_S or t_s < 0.0:
        return 0.0
    return amp * math.sin(float(params["torque_omega_rad_s"]) * t_s)


def initial_angles_rad(options: ArmOptions) -> tuple[float, float]:
    """(theta1, theta2) at t = 0 for the start option."""
    return (-0.5 * math.pi, 0.0) if options.start == "hanging" else (0.0, 0.0)


def gravity_vector(params: ParameterSet, options: ArmOptions) -> list[float]:
    """Gravity as a 3-vector in the global frame."""
    g = float(params["gravity_m_per_s2"]) if options.gravity == "in_plane" else 0.0
    return [0.0, -g, 0.0]


def rigid_arm_linear_modes(params: ParameterSet, options: ArmOptions | None = None) -> dict[str, list[float]]:
    """Small-oscillation modes of the rigid arm about its start pose (pendulum modes).

    Lagrange equations of two uniform bars (centre of mass at L/2, planar inertia
    m (L^2 + h^2)/12 about it) linearised about the start configuration, with
    gravity stiffness and the joint viscous damping on the relative rates.
    Exudyn's eigen-solver does not linearise gravity through constraint forces,
    so this closed form is the reference for the pendulum modes.

    Returns
    -------
    dict
        ``freq_hz`` (damped natural frequencies), ``zeta`` and
        ``decay_time_constant_s`` = 1/(zeta omega_n) for each oscillatory mode;
        ``overdamped_time_constant_s`` = -1/lambda for real eigenvalues (an
        overdamped mode, or the free joint rotation without gravity).
    """
    import numpy as np

    opts = options or ArmOptions()
    g1, g2 = link_geometry(params, 1, opts), link_geometry(params, 2, opts)
    grav = float(params["gravity_m_per_s2"]) if opts.gravity == "in_plane" else 0.0
    th1, th2 = initial_angles_rad(opts)
    m1, m2, l1 = g1.mass_kg, g2.mass_kg, g1.length_m
    a1, a2 = 0.5 * g1.length_m, 0.5 * g2.length_m
    ic1 = m1 * (g1.length_m**2 + g1.thickness_in_plane_m**2) / 12.0
    ic2 = m2 * (g2.length_m**2 + g2.thickness_in_plane_m**2) / 12.0
    c2 = math.cos(th2)
    m11 = ic1 + m1 * a1**2 + ic2 + m2 * (l1**2 + a2**2 + 2 * l1 * a2 * c2)
    m12 = ic2 + m2 * (a2**2 + l1 * a2 * c2)
    m22 = ic2 + m2 * a2**2
    mass = np.array([[m11, m12], [m12, m22]])
    s1, s12 = math.sin(th1), math.sin(th1 + th2)
    k11 = -grav * ((m1 * a1 + m2 * l1) * s1 + m2 * a2 * s12)
    k12 = -grav * m2 * a2 * s12
    stiff = np.array([[k11, k12], [k12, k12]])
    damp = float(params["joint_damping_n_m_s_per_rad"]) * np.eye(2)
    a = np.block([[np.zeros((2, 2)), np.eye(2)], [-np.linalg.solve(mass, stiff), -np.linalg.solve(mass, damp)]])
    lam_all = np.linalg.eigvals(a)
    real = lam_all[np.abs(lam_all.imag) <= 1e-9].real
    lam = lam_all[lam_all.imag > 1e-9]
    lam = lam[np.argsort(np.abs(lam))]
    wn = np.abs(lam)
    zeta = -lam.real / wn
    return {
        "freq_hz": [float(v) for v in lam.imag / (2 * math.pi)],
        "zeta": [float(v) for v in zeta],
        "decay_time_constant_s": [float(v) for v in 1.0 / (zeta * wn)],
        "overdamped_time_constant_s": [float(-1.0 / v) for v in sorted(real) if v < 0],
    }

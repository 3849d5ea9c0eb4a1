"""Roller bearings: radial and tilting spring-dampers between ground and a roller.

One bearing is **one** ``ObjectConnectorRigidBodySpringDamper`` between a
ground marker and the roller's rigid-body marker at the bearing's axial
position ``y`` (``chain.marker_at(mbs, y)``), with a diagonal 6x6 stiffness
and damping in the global frame (DESIGN.md: axis along y, x through the nip,
z vertical). Its six components, in Exudyn's order
``[u_x, u_y, u_z, phi_x, phi_y, phi_z]``:

=========  =============================  =====================================
component  stiffness                      meaning
=========  =============================  =====================================
u_x        ``s * stiffness_x_n_per_m``    radial, in the line of centres (nip)
u_y        ``axial_stiffness_n_per_m``    axial (weak restraint, see below)
u_z        ``s * stiffness_z_n_per_m``    radial, vertical
phi_x      ``s * tilt_stiffness``         tilting about x (bending in y-z)
phi_y      ``torsion_stiffness``          about the roller axis (weak restraint)
phi_z      ``s * tilt_stiffness``         tilting about z (bending in x-y)
=========  =============================  =====================================

``s`` is the stiffening factor (seed 000 sec. 2.3 proposes 1.5 under the nip
preload; a hypothesis, not a fact): it multiplies the radial and tilting
stiffness, not the damping (the bearing's damping is a separate, identified
value) and not the weak restraints.

Why one 6x6 connector rather than Cartesian + torsional pieces: one object per
bearing (fewer items, one Jacobian block), x and z and both tilts separately
set, and no extra data nodes. Small rotations only (µm vibration of a
non-rotating roller), so the Rxyz-angle differences used by the connector are
the tilts.

The roller is modelled non-rotating: a free spin about its axis (and a free
axial slide) would make the static solve singular (EXUDYN_NOTES), so every
bearing adds a weak axial and torsional restraint
(:data:`WEAK_AXIAL_STIFFNESS_N_PER_M`, :data:`WEAK_TORSION_STIFFNESS_N_M_PER_RAD`;
for the reference press cylinder on two bearings: an axial mode at 6.5 Hz and a
torsional one at 36 Hz, below the bending modes (101 Hz and up on 3e7 N/m) and
uncoupled from them for a straight roller at rest). Pass explicit values to model a real axial
location or a drive.

Load-dependent stiffness: :func:`bearing_stiffness_under_load` (pure) gives the
stiffness of a rolling bearing at a radial load from its stiffness at a
reference load (Hertz contact). Use it to compute ``stiffening_factor`` from
the static bearing load, e.g. ``s = bearing_stiffness_under_load(1.0, F_nip/2,
F_ref, law="hertz_point")``.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from flexmbs.models.base import ModelError

__all__ = [
    "add_bearing",
    "load_scaled_stiffness",
    "solve_preload_with_bearing_law",
    "bearing_stiffness_matrices",
    "bearing_stiffness_under_load",
    "BEARING_LAWS",
    "WEAK_AXIAL_STIFFNESS_N_PER_M",
    "WEAK_TORSION_STIFFNESS_N_M_PER_RAD",
]

WEAK_AXIAL_STIFFNESS_N_PER_M = 1.0e5
"""Default axial restraint per bearing: removes the free axial slide only (the axial mode of a
122 kg roller on two bearings: sqrt(2e5/122)/(2 pi) = 6.4 Hz)."""

WEAK_TORSION_STIFFNESS_N_M_PER_RAD = 1.0e4
"""Default torsional restraint per bearing: removes the free spin of the non-rotating roller only."""

BEARING_LAWS = {"hertz_point": 1.0 / 3.0, "hertz_line": 1.0 / 9.0, "constant": 0.0}
"""Exponent ``p`` of ``k(F) = k0 (F / F0)^p`` per law.

* ``hertz_point`` (ball bearings): point contact ``delta ~ F^(2/3)``, so
  ``k = dF/d delta ~ F^(1/3)``.
* ``hertz_line`` (cylindrical roller bearings): Palmgren's line contact
  ``delta ~ F^0.9``, so ``k ~ F^(1/9)`` (nearly constant).
* ``constant``: load-independent.
"""


def bearing_stiffness_under_load(
    k0: float, load_n: float | np.ndarray, reference_load_n: float, law: str = "hertz_point"
) -> float | np.ndarray:
    """Tangent radial stiffness of a rolling bearing at a radial load.

    ``k(F) = k0 * (F / F0)^p`` with ``p`` from :data:`BEARING_LAWS`: ``k0`` is
    the stiffness at the reference load ``F0`` (e.g. the identified stiffness
    at the bearing's preload). With ``hertz_point`` a stiffening by 50 %
    (seed 000) needs ``F/F0 = 1.5^3 = 3.4``; with ``hertz_line``, 38.

    Parameters
    ----------
    k0
        Stiffness at the reference load (any unit: N/m, or 1 for a factor).
    load_n
        Radial load(s), N, > 0.
    reference_load_n
        Reference load, N, > 0.
    law
        A key of :data:`BEARING_LAWS`.

    Returns
    -------
    float or ndarray
        Stiffness in the unit of ``k0``.

    Raises
    ------
    ModelError
        Unknown law, non-positive loads or a negative ``k0``.
    """
    if law not in BEARING_LAWS:
        raise ModelError(f"bearing law '{law}' is not one of {', '.join(BEARING_LAWS)}")
    if not (math.isfinite(k0) and k0 >= 0.0):
        raise ModelError(f"bearing stiffness k0 = {k0} must be finite and >= 0")
    if not (math.isfinite(reference_load_n) and reference_load_n > 0.0):
        raise ModelError(f"reference_load_n = {reference_load_n} must be > 0 (a Hertz contact has no stiffness at zero load)")
    f = np.asarray(load_n, dtype=float)
    if not np.isfinite(f).all() or (f <= 0.0).any():
        raise ModelError("load_n must be finite and > 0 (an unloaded Hertz contact has zero stiffness; use a preload)")
    k = k0 * (f / reference_load_n) ** BEARING_LAWS[law]
    return float(k) if np.ndim(k) == 0 else k


def bearing_stiffness_matrices(
    stiffness_x_n_per_m: float,
    stiffness_z_n_per_m: float,
    tilt_stiffness_n_m_per_rad: float,
    damping_x_n_s_per_m: float,
    damping_z_n_s_per_m: float,
    tilt_damping_n_m_s_per_rad: float,
    stiffening_factor: float = 1.0,
    axial_stiffness_n_per_m: float = WEAK_AXIAL_STIFFNESS_N_PER_M,
    torsion_stiffness_n_m_per_rad: float = WEAK_TORSION_STIFFNESS_N_M_PER_RAD,
    axial_damping_n_s_per_m: float = 0.0,
    torsion_damping_n_m_s_per_rad: float = 0.0,
) -> tuple[np.ndarray, np.ndarray]:
    """The 6x6 diagonal stiffness and damping of one bearing (module table). Pure; checks signs."""
    values = {
        "stiffness_x_n_per_m": stiffness_x_n_per_m,
        "stiffness_z_n_per_m": stiffness_z_n_per_m,
        "tilt_stiffness_n_m_per_rad": tilt_stiffness_n_m_per_rad,
        "damping_x_n_s_per_m": damping_x_n_s_per_m,
        "damping_z_n_s_per_m": damping_z_n_s_per_m,
        "tilt_damping_n_m_s_per_rad": tilt_damping_n_m_s_per_rad,
        "axial_stiffness_n_per_m": axial_stiffness_n_per_m,
        "torsion_stiffness_n_m_per_rad": torsion_stiffness_n_m_per_rad,
        "axial_damping_n_s_per_m": axial_damping_n_s_per_m,
        "torsion_damping_n_m_s_per_rad": torsion_damping_n_m_s_per_rad,
    }
    for name, v in values.items():
        if not (isinstance(v, (int, float, np.floating, np.integer)) and math.isfinite(float(v)) and float(v) >= 0.0):
            raise ModelError(f"bearing {name} = {v!r} must be a finite number >= 0")
    if not (math.isfinite(stiffening_factor) and stiffening_factor > 0.0):
        raise ModelError(f"bearing stiffening_factor = {stiffening_factor!r} must be > 0")
    if axial_stiffness_n_per_m == 0.0 or torsion_stiffness_n_m_per_rad == 0.0:
        raise ModelError("bearing axial and torsion stiffness must be > 0: a free slide or spin makes the static solve singular")
    s = float(stiffening_factor)
    k = np.diag([s * stiffness_x_n_per_m, axial_stiffness_n_per_m, s * stiffness_z_n_per_m,
                 s * tilt_stiffness_n_m_per_rad, torsion_stiffness_n_m_per_rad, s * tilt_stiffness_n_m_per_rad])
    d = np.diag([damping_x_n_s_per_m, axial_damping_n_s_per_m, damping_z_n_s_per_m,
                 tilt_damping_n_m_s_per_rad, torsion_damping_n_m_s_per_rad, tilt_damping_n_m_s_per_rad])
    return k.astype(float), d.astype(float)


def _marker_reference_position_m(mbs: Any, marker: int) -> np.ndarray:
    """Global reference position of a ``MarkerBodyRigid`` on a rigid body or of a ``MarkerSuperElementRigid``
    on an FFRF body with an Rxyz reference node (before assembly; modal coordinates at zero)."""
    from exudyn.rigidBodyUtilities import RotXYZ2RotationMatrix

    mk = mbs.GetMarker(marker)
    body = mk["bodyNumber"]
    obj = mbs.GetObject(body)
    if mk["markerType"] == "SuperElementRigid":  # a modal (FFRF) roller: weighted node mean + offset, body frame
        nodes = np.asarray(mk["meshNodeNumbers"], dtype=int)
        positions = np.asarray(obj["referencePositions"], dtype=float).reshape(-1, 3)
        local = np.asarray(mk["weightingFactors"], dtype=float) @ positions[nodes] + np.asarray(mk["offset"], dtype=float)
        node = mbs.GetNode(obj["nodeNumbers"][0])
    else:
        local = np.asarray(mk["localPosition"], dtype=float)
    if obj["objectType"] == "Ground":
        return np.asarray(obj["referencePosition"], dtype=float) + local
    if mk["markerType"] != "SuperElementRigid":
        node = mbs.GetNode(obj["nodeNumber"])
    ref = np.asarray(node["referenceCoordinates"], dtype=float)
    init = np.asarray(node.get("initialCoordinates", np.zeros_like(ref)), dtype=float)
    if node["nodeType"] != "RigidBodyRxyz":
        raise ModelError(f"bearing: marker {marker} is on a body with a {node['nodeType']} node; expected RigidBodyRxyz")
    q = ref + init
    return q[:3] + RotXYZ2RotationMatrix(q[3:6]) @ local


def add_bearing(
    mbs: Any,
    chain: Any,
    y_m: float,
    stiffness_x_n_per_m: float,
    stiffness_z_n_per_m: float,
    tilt_stiffness_n_m_per_rad: float,
    damping_x_n_s_per_m: float,
    damping_z_n_s_per_m: float,
    tilt_damping_n_m_s_per_rad: float,
    stiffening_factor: float = 1.0,
    axial_stiffness_n_per_m: float = WEAK_AXIAL_STIFFNESS_N_PER_M,
    torsion_stiffness_n_m_per_rad: float = WEAK_TORSION_STIFFNESS_N_M_PER_RAD,
    axial_damping_n_s_per_m: float = 0.0,
    torsion_damping_n_m_s_per_rad: float = 0.0,
    ground: int | None = None,
    show: bool = False,
) -> int:
    """Add one bearing between ground and ``chain`` at the axial position ``y_m``.

    Parameters
    ----------
    mbs
        Exudyn ``MainSystem`` (not yet assembled).
    chain
        A roller with ``marker_at(mbs, y_m)`` (:class:`~flexmbs.models.roller_chain.RollerChain`: a
        ``MarkerBodyRigid``; :class:`~flexmbs.models.roller_modal.RollerModal`: a ``MarkerSuperElementRigid``).
    y_m
        Axial position of the bearing on the roller (``chain.bearing_y_m``; a
        position outside the roller fails in ``chain.marker_at``).
    stiffness_x_n_per_m, stiffness_z_n_per_m
        Radial stiffness in x (nip direction) and z (vertical).
    tilt_stiffness_n_m_per_rad
        Tilting stiffness about x and about z.
    damping_x_n_s_per_m, damping_z_n_s_per_m, tilt_damping_n_m_s_per_rad
        The matching viscous damping.
    stiffening_factor
        Multiplies the radial and tilting stiffness (1: none).
    axial_stiffness_n_per_m, torsion_stiffness_n_m_per_rad
        Weak axial and torsional restraint (module docstring), > 0.
    axial_damping_n_s_per_m, torsion_damping_n_m_s_per_rad
        Their damping (default none).
    ground
        An ``ObjectGround`` to attach to (default: a new one).
    show
        Draw the connector.

    Returns
    -------
    int
        The connector's object number.
    """
    import exudyn.itemInterface as eii

    k, d = bearing_stiffness_matrices(
        stiffness_x_n_per_m, stiffness_z_n_per_m, tilt_stiffness_n_m_per_rad,
        damping_x_n_s_per_m, damping_z_n_s_per_m, tilt_damping_n_m_s_per_rad,
        stiffening_factor, axial_stiffness_n_per_m, torsion_stiffness_n_m_per_rad,
        axial_damping_n_s_per_m, torsion_damping_n_m_s_per_rad,
    )
    if not hasattr(chain, "marker_at"):
        raise ModelError(f"bearing: {type(chain).__name__} has no marker_at(mbs, y_m)")
    m_roller = chain.marker_at(mbs, float(y_m))
    point = _marker_reference_position_m(mbs, m_roller)
    if ground is None:
        ground = mbs.AddObject(eii.ObjectGround(visualization=eii.VObjectGround(show=False)))
    m_ground = mbs.AddMarker(eii.MarkerBodyRigid(bodyNumber=ground, localPosition=[float(v) for v in point]))
    return int(mbs.AddObject(eii.ObjectConnectorRigidBodySpringDamper(
        markerNumbers=[m_ground, m_roller], stiffness=k, damping=d,
        visualization=eii.VObjectConnectorRigidBodySpringDamper(show=show),
    )))


GRAVITY_M_PER_S2 = 9.81
"""Standard gravity: the bearings' reference radial load is the roller's weight share (z vertical)."""


def load_scaled_stiffness(k6: np.ndarray, load_ratio: float, exponent: float) -> np.ndarray:
    """A bearing's 6x6 stiffness at ``load_ratio = F / F_ref``: radial (x, z) and tilt terms times ``ratio**p``.

    The weak axial and torsional restraints (indices 1 and 4) are not bearing
    contact stiffness and keep their values.
    """
    k = np.array(k6, dtype=float, copy=True)
    scale = float(load_ratio) ** float(exponent)
    for i in (0, 2, 3, 5):
        k[i, i] *= scale
    return k


def solve_preload_with_bearing_law(model: Any, records: list[dict[str, Any]], exponent: float,
                                   settings: Any = None, max_iterations: int = 40,
                                   tolerance: float = 1e-10) -> dict[str, Any]:
    """Static preload with load-dependent bearings: a fixed point of load and stiffness.

    Each bearing's radial load is ``F = sqrt(F_x^2 + (F_z + W)^2)``, with
    ``F_x, F_z`` its static connector force (the nip preload; the model has no
    gravity) and ``W`` the roller's weight share on it, which is the reference
    load at which the given stiffness holds (the stiffness identified on the
    installed roller without the nip). The radial and tilt stiffness become
    ``k0 (F / W)^p`` (``p = exponent``: 1/3 for a ball bearing's point contact,
    1/9 for a roller bearing's line contact, :data:`BEARING_LAWS`); the static
    equilibrium is solved again until the load ratios change by less than
    ``tolerance`` (relative).

    Parameters
    ----------
    model
        The assembled colour unit.
    records
        Per bearing ``{"object", "k6", "weight_n"}`` (``handles["bearing_records"]``).
    exponent
        ``p`` >= 0.

    Returns
    -------
    dict
        ``iterations``, ``load_ratio`` (per bearing), ``stiffness_scale`` (``ratio**p``),
        ``radial_load_n``.
    """
    import exudyn as exu

    from flexmbs.models.linearize import solve_static

    if not (math.isfinite(exponent) and exponent >= 0.0):
        raise ModelError(f"bearing_load_exponent = {exponent!r} must be a finite number >= 0")
    mbs = model.mbs
    ratio = np.ones(len(records))
    q_start = np.asarray(mbs.systemData.GetODE2Coordinates(configuration=exu.ConfigurationType.Initial), dtype=float)
    for it in range(1, max_iterations + 1):
        for rec, r in zip(records, ratio):
            mbs.SetObjectParameter(rec["object"], "stiffness", load_scaled_stiffness(rec["k6"], r, exponent).tolist())
        mbs.systemData.SetODE2Coordinates(q_start, configuration=exu.ConfigurationType.Initial)
        solve_static(model, settings)
        loads = []
        for rec in records:
            f = np.asarray(mbs.GetObjectOutput(rec["object"], exu.OutputVariableType.ForceLocal), dtype=float)  # ground frame
            loads.append(math.hypot(f[0], f[2] + rec["weight_n"]))
        new = np.asarray(loads) / np.array([rec["weight_n"] for rec in records])
        change = float(np.max(np.abs(new - ratio) / ratio)) if ratio.size else 0.0
        ratio = new
        if change < tolerance:
            break
    else:
        raise ModelError(f"bearing load law: the preload did not converge in {max_iterations} iterations "
                         f"(last relative change {change:.3g})")
    for rec, r in zip(records, ratio):  # the stiffness at the converged load
        mbs.SetObjectParameter(rec["object"], "stiffness", load_scaled_stiffness(rec["k6"], r, exponent).tolist())
    return {"iterations": it, "load_ratio": ratio.tolist(), "stiffness_scale": (ratio ** exponent).tolist(),
            "radial_load_n": (ratio * np.array([rec["weight_n"] for rec in records])).tolist()}

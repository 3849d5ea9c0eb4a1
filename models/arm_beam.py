"""Flexible two-link arm from 2D geometrically exact (Timoshenko) beam elements.

An independent flexible reference for the FFRF arm: another element family,
no modal reduction, full geometric nonlinearity. Frames, angles, joint torques
and joint damping follow :mod:`flexmbs.models.arm_rigid` and
:mod:`flexmbs.models.arm_common`.

Each link is ``n_elements_per_link`` ``ObjectBeamGeometricallyExact2D`` elements
on ``NodeRigidBody2D`` nodes (x, y, rotation). Section data per link:

* ``bendingStiffness`` EI (in-plane second moment ``b h^3 / 12``),
* ``axialStiffness`` EA,
* ``shearStiffness`` kappa G A with Cowper's coefficient for a rectangle,
  ``kappa = 10 (1 + nu) / (12 + 11 nu)`` (0.851 for nu = 0.33; 5/6 would change the
  static tip deflection of a link by less than 0.003 %),
* ``massPerLength`` rho A and ``crossSectionInertia`` rho I (rotary inertia).

Joints: link 1's first node is pinned to the ground at the origin (positions only,
``ObjectJointRevolute2D``); link 1's last node and link 2's first node are separate
nodes at the same position, pinned together. Torque and viscous joint damping act
on the rotation coordinates of the joint nodes (``ObjectConnectorCoordinateSpringDamper``
with the user function of :func:`flexmbs.models.arm_rigid.joint_torque_user_function`).
Joint angles are therefore those of the beam cross-sections at the joint:
theta1 = rotation of link 1's first node, theta2 = rotation of link 2's first node
minus that of link 1's last node.

Structural damping (``structural_damping``):

* ``"modal_equivalent"`` (default): stiffness-proportional (Kelvin-Voigt) damping,
  ``bendingDamping = beta EI``, ``axialDamping = beta EA``, ``shearDamping = beta kappa G A``
  with ``beta = 2 zeta_1 / omega_1`` per link, where ``zeta_1 = modal_damping_ratios[0]``
  and ``omega_1`` is that link's first clamped-free Euler-Bernoulli bending frequency
  (beta L = 1.8751). That mode gets zeta_1; higher modes get zeta proportional to
  their frequency (stiffness-proportional damping over-damps them).
* ``"none"``: no structural damping.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from flexmbs.models.arm_common import ArmOptions, LinkGeometry, gravity_vector, initial_angles_rad, link_geometry
from flexmbs.models.arm_rigid import USER_FUNCTIONS, joint_torque_user_function
from flexmbs.models.base import Model, ModelError
from flexmbs.models.parameters import ParameterSet

__all__ = [
    "BeamSection",
    "beam_section",
    "shear_coefficient_rectangle",
    "clamped_free_frequency_eb_hz",
    "build_arm_beam2d",
    "build_link_cantilever_beam2d",
]

STRUCTURAL_DAMPING = ("modal_equivalent", "none")
CLAMPED_FREE_BETA_L = (1.8751040687, 4.6940911330, 7.8547574382)  # Euler-Bernoulli, textbook


def shear_coefficient_rectangle(poisson_ratio: float) -> float:
    """Cowper's shear coefficient of a rectangular section, ``10 (1 + nu) / (12 + 11 nu)``."""
    return 10.0 * (1.0 + poisson_ratio) / (12.0 + 11.0 * poisson_ratio)


def clamped_free_frequency_eb_hz(geom: LinkGeometry, mode: int = 1) -> float:
    """Euler-Bernoulli clamped-free bending frequency of a link (in-plane), Hz."""
    if not 1 <= mode <= len(CLAMPED_FREE_BETA_L):
        raise ModelError(f"clamped-free mode must be 1..{len(CLAMPED_FREE_BETA_L)}, got {mode}")
    bl = CLAMPED_FREE_BETA_L[mode - 1]
    ei = geom.youngs_modulus_pa * geom.second_moment_in_plane_m4
    rho_a = geom.density_kg_per_m3 * geom.area_m2
    return bl**2 / (2.0 * math.pi * geom.length_m**2) * math.sqrt(ei / rho_a)


@dataclass(frozen=True)
class BeamSection:
    """Section data of one link as given to ``ObjectBeamGeometricallyExact2D`` (SI)."""

    bending_stiffness_n_m2: float
    axial_stiffness_n: float
    shear_stiffness_n: float
    shear_coefficient: float
    mass_per_length_kg_per_m: float
    cross_section_inertia_kg_m: float
    stiffness_damping_s: float

    def to_dict(self) -> dict[str, float]:
        return dict(self.__dict__)


def beam_section(params: ParameterSet, geom: LinkGeometry, structural_damping: str = "modal_equivalent") -> BeamSection:
    """Section stiffness, inertia and stiffness-proportional damping time of a link."""
    if structural_damping not in STRUCTURAL_DAMPING:
        raise ModelError(f"structural_damping='{structural_damping}' is not allowed; allowed: {', '.join(STRUCTURAL_DAMPING)}")
    kappa = shear_coefficient_rectangle(geom.poisson_ratio)
    if structural_damping == "modal_equivalent":
        zeta1 = float(np.atleast_1d(params["modal_damping_ratios"])[0])
        beta = 2.0 * zeta1 / (2.0 * math.pi * clamped_free_frequency_eb_hz(geom, 1))
    else:
        beta = 0.0
    return BeamSection(
        bending_stiffness_n_m2=geom.youngs_modulus_pa * geom.second_moment_in_plane_m4,
        axial_stiffness_n=geom.youngs_modulus_pa * geom.area_m2,
        shear_stiffness_n=kappa * geom.shear_modulus_pa * geom.area_m2,
        shear_coefficient=kappa,
        mass_per_length_kg_per_m=geom.density_kg_per_m3 * geom.area_m2,
        cross_section_inertia_kg_m=geom.density_kg_per_m3 * geom.second_moment_in_plane_m4,
        stiffness_damping_s=beta,
    )


def _check_n_elements(n_elements: int) -> None:
    if not isinstance(n_elements, (int, np.integer)) or isinstance(n_elements, bool) or n_elements < 1:
        raise ModelError(f"number of beam elements per link must be an integer >= 1, got {n_elements!r}")


def _add_link(
    mbs,
    geom: LinkGeometry,
    section: BeamSection,
    start_xy: np.ndarray,
    angle_rad: float,
    n_elements: int,
    gravity: list[float],
):
    """Add one link's nodes, elements and gravity; return (node list, element list)."""
    import exudyn.itemInterface as eii

    direction = np.array([math.cos(angle_rad), math.sin(angle_rad)])
    le = geom.length_m / n_elements
    beta = section.stiffness_damping_s
    nodes = []
    for k in range(n_elements + 1):
        xy = start_xy + k * le * direction
        nodes.append(mbs.AddNode(eii.NodeRigidBody2D(referenceCoordinates=[xy[0], xy[1], angle_rad])))
    elements = []
    for k in range(n_elements):
        element = mbs.AddObject(
            eii.ObjectBeamGeometricallyExact2D(
                nodeNumbers=[nodes[k], nodes[k + 1]],
                length=le,
                massPerLength=section.mass_per_length_kg_per_m,
                crossSectionInertia=section.cross_section_inertia_kg_m,
                bendingStiffness=section.bending_stiffness_n_m2,
                axialStiffness=section.axial_stiffness_n,
                shearStiffness=section.shear_stiffness_n,
                bendingDamping=beta * section.bending_stiffness_n_m2,
                axialDamping=beta * section.axial_stiffness_n,
                shearDamping=beta * section.shear_stiffness_n,
                visualization={"show": True, "drawHeight": geom.thickness_in_plane_m, "color": [-1.0, -1.0, -1.0, -1.0]},
            )
        )
        elements.append(element)
        if any(gravity):
            marker = mbs.AddMarker(eii.MarkerBodyMass(bodyNumber=element))
            mbs.AddLoad(eii.LoadMassProportional(markerNumber=marker, loadVector=gravity))
    return nodes, elements


def build_arm_beam2d(
    params: ParameterSet,
    options: ArmOptions | None = None,
    n_elements_per_link: int = 8,
    structural_damping: str = "modal_equivalent",
    user_functions: str = "symbolic",
) -> Model:
    """Build the two-link arm from geometrically exact 2D beam elements.

    Parameters
    ----------
    params
        Parameter set ``arm_ti6al4v`` (or a user set with its schema).
    options
        Arm options; default :class:`ArmOptions`.
    n_elements_per_link
        Beam elements per link (two nodes each).
    structural_damping
        ``"modal_equivalent"`` (stiffness-proportional, each link's first clamped-free
        mode gets ``modal_damping_ratios[0]``) or ``"none"``.
    user_functions
        ``"symbolic"`` (default) or ``"python"`` joint law, as in
        :func:`flexmbs.models.arm_rigid.build_arm_rigid`.

    Returns
    -------
    Model
        ``kind`` ``"arm_beam2d"``. Sensors (``storeInternal``): for the joint and tip
        nodes ``{name}_coordinates``, ``{name}_coordinates_t`` and ``{name}_position``
        with names ``link1_proximal``, ``link1_distal``, ``link2_proximal``,
        ``link2_distal``. ``read_outputs`` gives ``time_s``, ``joint_angles_rad``,
        ``joint_rates_rad_s``, ``tip_position_m`` and ``link_deflection_m`` (per link,
        the transverse position of its distal node relative to its proximal node in
        the frame of the proximal node's rotation, positive towards that frame's +y).

    Raises
    ------
    ModelError
        For an invalid element count, damping option or geometry.
    """
    import exudyn as exu
    import exudyn.itemInterface as eii

    _check_n_elements(n_elements_per_link)
    if user_functions not in USER_FUNCTIONS:
        raise ModelError(f"user_functions='{user_functions}' is not allowed; allowed: {', '.join(USER_FUNCTIONS)}")
    opts = options or ArmOptions()
    geoms = (link_geometry(params, 1, opts), link_geometry(params, 2, opts))
    sections = tuple(beam_section(params, g, structural_damping) for g in geoms)
    theta1, theta2 = initial_angles_rad(opts)
    phi = (theta1, theta1 + theta2)
    gravity = gravity_vector(params, opts)
    damping = float(params["joint_damping_n_m_s_per_rad"])

    sc = exu.SystemContainer()
    mbs = sc.AddSystem()
    ground = mbs.AddObject(eii.ObjectGround(referencePosition=[0.0, 0.0, 0.0]))
    ground_node = mbs.AddNode(eii.NodePointGround(referenceCoordinates=[0.0, 0.0, 0.0]))

    start1 = np.zeros(2)
    nodes1, elements1 = _add_link(mbs, geoms[0], sections[0], start1, phi[0], n_elements_per_link, gravity)
    start2 = start1 + geoms[0].length_m * np.array([math.cos(phi[0]), math.sin(phi[0])])
    nodes2, elements2 = _add_link(mbs, geoms[1], sections[1], start2, phi[1], n_elements_per_link, gravity)

    # joint 1: pin link 1's first node to the ground; joint 2: pin the two joint nodes
    m_ground = mbs.AddMarker(eii.MarkerBodyPosition(bodyNumber=ground, localPosition=[0.0, 0.0, 0.0]))
    pins = [
        (m_ground, mbs.AddMarker(eii.MarkerNodePosition(nodeNumber=nodes1[0]))),
        (mbs.AddMarker(eii.MarkerNodePosition(nodeNumber=nodes1[-1])), mbs.AddMarker(eii.MarkerNodePosition(nodeNumber=nodes2[0]))),
    ]
    rot = [
        mbs.AddMarker(eii.MarkerNodeCoordinate(nodeNumber=ground_node, coordinate=0)),
        mbs.AddMarker(eii.MarkerNodeCoordinate(nodeNumber=nodes1[0], coordinate=2)),
        mbs.AddMarker(eii.MarkerNodeCoordinate(nodeNumber=nodes1[-1], coordinate=2)),
        mbs.AddMarker(eii.MarkerNodeCoordinate(nodeNumber=nodes2[0], coordinate=2)),
    ]
    rotation_pairs = [(rot[0], rot[1]), (rot[2], rot[3])]
    handles: dict[str, object] = {
        "ground": ground,
        "ground_node": ground_node,
        "link1_nodes": list(nodes1),
        "link2_nodes": list(nodes2),
        "link1_elements": list(elements1),
        "link2_elements": list(elements2),
    }
    for j, ((p0, p1), (r0, r1)) in enumerate(zip(pins, rotation_pairs), start=1):
        user_function = joint_torque_user_function(params, j, user_functions, mbs)
        handles[f"joint{j}"] = mbs.AddObject(eii.ObjectJointRevolute2D(markerNumbers=[p0, p1]))
        handles[f"joint{j}_actuator"] = mbs.AddObject(
            eii.ObjectConnectorCoordinateSpringDamper(
                markerNumbers=[r0, r1], stiffness=0.0, damping=damping, springForceUserFunction=user_function
            )
        )
        handles[f"joint{j}_user_function"] = user_function  # keep it alive (symbolic: its expression tree)

    ovt = exu.OutputVariableType
    sensors: dict[str, int] = {}
    named_nodes = {
        "link1_proximal": nodes1[0],
        "link1_distal": nodes1[-1],
        "link2_proximal": nodes2[0],
        "link2_distal": nodes2[-1],
    }
    for name, node in named_nodes.items():
        for suffix, var in (("coordinates", ovt.Coordinates), ("coordinates_t", ovt.Coordinates_t), ("position", ovt.Position)):
            sensors[f"{name}_{suffix}"] = mbs.AddSensor(
                eii.SensorNode(nodeNumber=node, outputVariableType=var, storeInternal=True, writeToFile=False)
            )

    mbs.Assemble()
    info = {
        "n_elements_per_link": int(n_elements_per_link),
        "n_ode2_coordinates": int(mbs.systemData.ODE2Size()),
        "sections": [s.to_dict() for s in sections],
        "clamped_free_f1_eb_hz": [clamped_free_frequency_eb_hz(g, 1) for g in geoms],
        "initial_absolute_angles_rad": list(phi),
    }
    return Model(
        kind="arm_beam2d",
        params=params,
        options={
            **opts.to_dict(),
            "n_elements_per_link": int(n_elements_per_link),
            "structural_damping": structural_damping,
            "user_functions": user_functions,
        },
        system_container=sc,
        mbs=mbs,
        sensors=sensors,
        handles=handles,
        read_outputs=_read_outputs_beam,
        info=info,
    )


def _read_outputs_beam(model: Model) -> dict[str, np.ndarray]:
    """Standard arm outputs of a solved beam arm (see :func:`build_arm_beam2d`)."""
    phi0 = model.info["initial_absolute_angles_rad"]
    ref = {"link1_proximal": phi0[0], "link1_distal": phi0[0], "link2_proximal": phi0[1], "link2_distal": phi0[1]}
    angle = {k: ref[k] + model.sensor_data(f"{k}_coordinates")[:, 3] for k in ref}
    rate = {k: model.sensor_data(f"{k}_coordinates_t")[:, 3] for k in ref}
    pos = {k: model.sensor_data(f"{k}_position")[:, 1:3] for k in ref}
    time_s = model.sensor_data("link1_proximal_coordinates")[:, 0]

    deflection = np.empty((time_s.size, 2))
    for i in (1, 2):
        a = angle[f"link{i}_proximal"]
        d = pos[f"link{i}_distal"] - pos[f"link{i}_proximal"]
        deflection[:, i - 1] = -np.sin(a) * d[:, 0] + np.cos(a) * d[:, 1]
    return {
        "time_s": time_s,
        "joint_angles_rad": np.column_stack([angle["link1_proximal"], angle["link2_proximal"] - angle["link1_distal"]]),
        "joint_rates_rad_s": np.column_stack([rate["link1_proximal"], rate["link2_proximal"] - rate["link1_distal"]]),
        "tip_position_m": pos["link2_distal"].copy(),
        "link_deflection_m": deflection,
    }


def build_link_cantilever_beam2d(
    params: ParameterSet,
    link: int = 1,
    options: ArmOptions | None = None,
    n_elements: int = 8,
    tip_force_n: float = 0.0,
    structural_damping: str = "none",
) -> Model:
    """One link as a cantilever along +x, clamped at its proximal end (validation model).

    Uses the same elements and section data as :func:`build_arm_beam2d`. The first
    node is clamped by three ``CoordinateConstraint`` objects (x, y, rotation) to a
    ground node; a transverse force ``tip_force_n`` acts on the last node along +y.
    Gravity follows ``options`` (along -y, i.e. across the link).

    Parameters
    ----------
    params
        Arm parameter set.
    link
        1 or 2.
    options
        Arm options (section orientation, gravity); ``start`` is ignored.
    n_elements
        Number of beam elements.
    tip_force_n
        Transverse tip force (+y), N.
    structural_damping
        As in :func:`build_arm_beam2d`; default ``"none"``.

    Returns
    -------
    Model
        ``kind`` ``"link_cantilever_beam2d"``; sensors ``tip_position`` and
        ``tip_coordinates``; handles ``nodes``, ``elements``, ``clamped_coordinates``
        (the ODE2 indices of the clamped node, for ``ComputeODE2Eigenvalues``).
    """
    import exudyn as exu
    import exudyn.itemInterface as eii

    _check_n_elements(n_elements)
    opts = options or ArmOptions()
    geom = link_geometry(params, link, opts)
    section = beam_section(params, geom, structural_damping)
    gravity = gravity_vector(params, opts)

    sc = exu.SystemContainer()
    mbs = sc.AddSystem()
    ground_node = mbs.AddNode(eii.NodePointGround(referenceCoordinates=[0.0, 0.0, 0.0]))
    nodes, elements = _add_link(mbs, geom, section, np.zeros(2), 0.0, n_elements, gravity)
    m_ground = mbs.AddMarker(eii.MarkerNodeCoordinate(nodeNumber=ground_node, coordinate=0))
    constraints = []
    for c in range(3):
        m = mbs.AddMarker(eii.MarkerNodeCoordinate(nodeNumber=nodes[0], coordinate=c))
        constraints.append(mbs.AddObject(eii.ObjectConnectorCoordinate(markerNumbers=[m_ground, m])))
    m_tip = mbs.AddMarker(eii.MarkerNodePosition(nodeNumber=nodes[-1]))
    load = mbs.AddLoad(eii.LoadForceVector(markerNumber=m_tip, loadVector=[0.0, float(tip_force_n), 0.0]))
    ovt = exu.OutputVariableType
    sensors = {
        name: mbs.AddSensor(eii.SensorNode(nodeNumber=nodes[-1], outputVariableType=var, storeInternal=True, writeToFile=False))
        for name, var in (("tip_position", ovt.Position), ("tip_coordinates", ovt.Coordinates))
    }
    mbs.Assemble()
    clamped = [int(i) for i in mbs.systemData.GetNodeLTGODE2(nodes[0])]
    return Model(
        kind="link_cantilever_beam2d",
        params=params,
        options={
            **opts.to_dict(),
            "link": link,
            "n_elements": int(n_elements),
            "tip_force_n": float(tip_force_n),
            "structural_damping": structural_damping,
        },
        system_container=sc,
        mbs=mbs,
        sensors=sensors,
        handles={
            "nodes": list(nodes),
            "elements": list(elements),
            "constraints": constraints,
            "tip_load": load,
            "clamped_coordinates": clamped,
        },
        info={
            "section": section.to_dict(),
            "length_m": geom.length_m,
            "clamped_free_f1_eb_hz": clamped_free_frequency_eb_hz(geom, 1),
        },
    )

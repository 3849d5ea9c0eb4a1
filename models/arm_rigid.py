"""Rigid two-link arm (planar 2D bodies or 3D rigid bodies), the reference of seed 001.

Each link is a uniform rigid bar (mass rho*A*L, centre of mass at mid-length).
Joint 1 joins link 1 to the ground at the origin, joint 2 joins link 2 to the
distal end of link 1; both are revolute joints about +z. Frames and angles follow
:mod:`flexmbs.models.arm_common`: theta1 is link 1's absolute angle from +x,
theta2 the angle of link 2 relative to link 1.

Joint loads (both dimensions): at joint i a torque ``tau_i(t) =
torque_n_m(params, i, t)`` acts counter-clockwise about +z on the distal body
(link i) and with the opposite sign on the proximal body (ground or link 1), and a
viscous torque ``-c * dtheta_i/dt`` acts on the *relative* joint rate (c =
``joint_damping_n_m_s_per_rad``), also with its reaction.

Exudyn items:

* ``dim=2``: ``NodeRigidBody2D`` + ``ObjectRigidBody2D`` (node at the centre of
  mass), ``ObjectJointRevolute2D`` joints, and per joint one
  ``ObjectConnectorCoordinateSpringDamper`` between the rotation coordinates
  whose force user function returns ``c * dv - tau`` (Exudyn applies ``+f`` to
  marker 0's coordinate and ``-f`` to marker 1's; checked by the torque-sign test).
  By default the law is an Exudyn *symbolic* user function (C++); ``user_functions=
  "python"`` gives the plain-Python one (identical results, 2-4 times slower).
* ``dim=3``: ``NodeRigidBodyRxyz`` + ``ObjectRigidBody`` with the full box inertia
  (``InertiaCuboid``), ``ObjectJointRevoluteZ`` joints, and per joint one
  ``ObjectConnectorTorsionalSpringDamper`` (stiffness 0) whose torque user function
  returns ``c * dw - tau`` (same sign convention as in 2D).

Gravity is a ``LoadMassProportional`` on every link.
"""

from __future__ import annotations

import math
from typing import Callable

import numpy as np

from flexmbs.models.arm_common import (
    TORQUE_OFF_SLACK_S,
    ArmOptions,
    LinkGeometry,
    gravity_vector,
    initial_angles_rad,
    link_geometry,
    torque_n_m,
)
from flexmbs.models.base import Model, ModelError
from flexmbs.models.parameters import ParameterSet

__all__ = ["build_arm_rigid", "joint_torque_user_function", "USER_FUNCTIONS"]


USER_FUNCTIONS = ("symbolic", "python")


def _torque_law_constants(params: ParameterSet, joint: int) -> tuple[float, float, float]:
    if joint not in (1, 2):
        raise ModelError(f"joint must be 1 or 2, got {joint}")
    return (
        float(params[f"torque{joint}_amplitude_n_m"]),
        float(params["torque_omega_rad_s"]),
        float(params["torque_off_time_s"]),
    )


def joint_torque_user_function(
    params: ParameterSet,
    joint: int,
    mode: str = "python",
    mbs=None,
    item_type_name: str = "ObjectConnectorCoordinateSpringDamper",
):
    """Exudyn spring/torque user function of joint ``joint``: ``f = c * rate - tau(t)``.

    The function has the signature shared by
    ``ObjectConnectorCoordinateSpringDamper.springForceUserFunction`` and
    ``ObjectConnectorTorsionalSpringDamper.springTorqueUserFunction``
    ``(mbs, t, itemNumber, displacement, velocity, stiffness, damping, offset)``.
    The damping value is the connector's own ``damping`` parameter, so the
    connector documents it. Exudyn applies ``-f`` to the distal coordinate
    (marker 1), i.e. ``tau - c * rate`` counter-clockwise on the distal body.
    ``tau(t)`` is :func:`flexmbs.models.arm_common.torque_n_m`.

    Parameters
    ----------
    params
        The arm parameter set (torque amplitudes, frequency, cut-off).
    joint
        1 or 2.
    mode
        ``"python"``: a Python callable calling ``torque_n_m``. ``"symbolic"``: the
        same law recorded once as an Exudyn symbolic expression (evaluated in C++,
        2-4 times faster runs; ``Evaluate`` reproduces ``torque_n_m`` exactly, see
        the tests). Keep the returned object alive while the system exists.
    mbs, item_type_name
        Needed for ``mode="symbolic"``: the system and the connector class name
        (``"ObjectConnectorCoordinateSpringDamper"`` or
        ``"ObjectConnectorTorsionalSpringDamper"``).
    """
    amp, omega, t_off = _torque_law_constants(params, joint)
    if mode == "python":

        def user_function(mbs, t, itemNumber, displacement, velocity, stiffness, damping, offset):  # noqa: N803
            return damping * velocity - torque_n_m(params, joint, t)

        return user_function
    if mode != "symbolic":
        raise ModelError(f"user_functions='{mode}' is not allowed; allowed: {', '.join(USER_FUNCTIONS)}")
    if mbs is None:
        raise ModelError("a symbolic joint user function needs the MainSystem (mbs)")
    import exudyn as exu
    from exudyn.advancedUtilities import CreateSymbolicUserFunction

    esym = exu.symbolic
    zero = esym.Real(0.0)

    def symbolic_law(mbs, t, itemNumber, displacement, velocity, stiffness, damping, offset):  # noqa: N803
        # torque_n_m: 0 for t > t_off or t < 0, else amp sin(omega t) (t = t_off included)
        tau = esym.IfThenElse(t > t_off + TORQUE_OFF_SLACK_S, zero, esym.IfThenElse(t < 0.0, zero, amp * esym.sin(omega * t)))
        return damping * velocity - tau

    name = "springTorqueUserFunction" if item_type_name == "ObjectConnectorTorsionalSpringDamper" else "springForceUserFunction"
    return CreateSymbolicUserFunction(mbs, symbolic_law, name, itemTypeName=item_type_name)


def _link_com_and_tip(geoms: tuple[LinkGeometry, LinkGeometry], theta1_rad: float, theta2_rad: float):
    """Centre-of-mass positions and absolute angles of both links (planar)."""
    l1, l2 = geoms[0].length_m, geoms[1].length_m
    phi1, phi2 = theta1_rad, theta1_rad + theta2_rad
    e1 = np.array([math.cos(phi1), math.sin(phi1), 0.0])
    e2 = np.array([math.cos(phi2), math.sin(phi2), 0.0])
    com1 = 0.5 * l1 * e1
    com2 = l1 * e1 + 0.5 * l2 * e2
    return (com1, com2), (phi1, phi2)


def build_arm_rigid(
    params: ParameterSet, options: ArmOptions | None = None, dim: int = 2, user_functions: str = "symbolic"
) -> Model:
    """Build the rigid two-link arm.

    Parameters
    ----------
    params
        Parameter set ``arm_ti6al4v`` (or a user set with its schema).
    options
        Arm options (section orientation, gravity, start); default :class:`ArmOptions`.
    dim
        2: planar rigid bodies (3 coordinates per link); 3: spatial rigid bodies with
        Tait-Bryan (``NodeRigidBodyRxyz``) nodes and the full box inertia.
    user_functions
        ``"symbolic"`` (default, C++-evaluated joint law) or ``"python"``; same results
        (see :func:`joint_torque_user_function`).

    Returns
    -------
    Model
        ``kind`` ``"arm_rigid_2d"`` or ``"arm_rigid_3d"``. Sensors (all
        ``storeInternal``): ``link{i}_coordinates`` and ``link{i}_coordinates_t``
        (node displacement coordinates and their rates), ``link{i}_com_position``,
        ``link{i}_com_velocity``, ``link{i}_angular_velocity`` and ``tip_position``.
        ``read_outputs`` gives ``time_s``, ``joint_angles_rad``, ``joint_rates_rad_s``,
        ``tip_position_m`` and ``link_deflection_m`` (zeros). ``info`` holds link
        masses and centroidal planar inertias.

    Raises
    ------
    ModelError
        For ``dim`` other than 2 or 3, an unknown ``user_functions``, or invalid geometry.
    """
    import exudyn as exu
    import exudyn.itemInterface as eii
    from exudyn.rigidBodyUtilities import InertiaCuboid

    if dim not in (2, 3):
        raise ModelError(f"build_arm_rigid: dim must be 2 or 3, got {dim}")
    if user_functions not in USER_FUNCTIONS:
        raise ModelError(f"user_functions='{user_functions}' is not allowed; allowed: {', '.join(USER_FUNCTIONS)}")
    opts = options or ArmOptions()
    geoms = (link_geometry(params, 1, opts), link_geometry(params, 2, opts))
    theta0 = initial_angles_rad(opts)
    (com1, com2), (phi1, phi2) = _link_com_and_tip(geoms, *theta0)
    gravity = gravity_vector(params, opts)
    damping = float(params["joint_damping_n_m_s_per_rad"])

    sc = exu.SystemContainer()
    mbs = sc.AddSystem()
    ground = mbs.AddObject(eii.ObjectGround(referencePosition=[0.0, 0.0, 0.0]))

    ovt = exu.OutputVariableType
    nodes, bodies = [], []
    inertia_info = []
    for geom, com, phi in zip(geoms, (com1, com2), (phi1, phi2)):
        # planar centroidal inertia m (L^2 + h^2) / 12 (h: in-plane thickness)
        inertia = InertiaCuboid(
            density=geom.density_kg_per_m3,
            sideLengths=[geom.length_m, geom.thickness_in_plane_m, geom.width_out_of_plane_m],
        )
        if dim == 2:
            node = mbs.AddNode(eii.NodeRigidBody2D(referenceCoordinates=[com[0], com[1], phi]))
            body = mbs.AddObject(
                eii.ObjectRigidBody2D(nodeNumber=node, mass=inertia.mass, inertia=inertia.inertiaTensor[2, 2])
            )
        else:
            node = mbs.AddNode(eii.NodeRigidBodyRxyz(referenceCoordinates=[com[0], com[1], com[2], 0.0, 0.0, phi]))
            body = mbs.AddObject(eii.ObjectRigidBody(nodeNumber=node, mass=inertia.mass, inertia=inertia.GetInertia6D()))
        nodes.append(node)
        bodies.append(body)
        inertia_info.append((inertia.mass, float(inertia.inertiaTensor[2, 2])))
        marker_mass = mbs.AddMarker(eii.MarkerBodyMass(bodyNumber=body))
        mbs.AddLoad(eii.LoadMassProportional(markerNumber=marker_mass, loadVector=gravity))

    half = [0.5 * g.length_m for g in geoms]
    # joint markers: (proximal item, local position), (distal item, local position)
    joint_points = [
        ((ground, [0.0, 0.0, 0.0]), (bodies[0], [-half[0], 0.0, 0.0])),
        ((bodies[0], [half[0], 0.0, 0.0]), (bodies[1], [-half[1], 0.0, 0.0])),
    ]
    handles: dict[str, object] = {"ground": ground}
    if dim == 2:
        ground_node = mbs.AddNode(eii.NodePointGround(referenceCoordinates=[0.0, 0.0, 0.0]))
        rotation_markers = [mbs.AddMarker(eii.MarkerNodeCoordinate(nodeNumber=ground_node, coordinate=0))]
        rotation_markers += [mbs.AddMarker(eii.MarkerNodeCoordinate(nodeNumber=n, coordinate=2)) for n in nodes]
        handles["ground_node"] = ground_node
    for j, ((b0, p0), (b1, p1)) in enumerate(joint_points, start=1):
        connector_type = "ObjectConnectorCoordinateSpringDamper" if dim == 2 else "ObjectConnectorTorsionalSpringDamper"
        user_function = joint_torque_user_function(params, j, user_functions, mbs, connector_type)
        if dim == 2:
            m0 = mbs.AddMarker(eii.MarkerBodyPosition(bodyNumber=b0, localPosition=p0))
            m1 = mbs.AddMarker(eii.MarkerBodyPosition(bodyNumber=b1, localPosition=p1))
            joint = mbs.AddObject(eii.ObjectJointRevolute2D(markerNumbers=[m0, m1]))
            actuator = mbs.AddObject(
                eii.ObjectConnectorCoordinateSpringDamper(
                    markerNumbers=[rotation_markers[j - 1], rotation_markers[j]],
                    stiffness=0.0,
                    damping=damping,
                    springForceUserFunction=user_function,
                )
            )
        else:
            m0 = mbs.AddMarker(eii.MarkerBodyRigid(bodyNumber=b0, localPosition=p0))
            m1 = mbs.AddMarker(eii.MarkerBodyRigid(bodyNumber=b1, localPosition=p1))
            joint = mbs.AddObject(eii.ObjectJointRevoluteZ(markerNumbers=[m0, m1]))
            actuator = mbs.AddObject(
                eii.ObjectConnectorTorsionalSpringDamper(
                    markerNumbers=[m0, m1],
                    stiffness=0.0,
                    damping=damping,
                    springTorqueUserFunction=user_function,
                )
            )
        handles[f"joint{j}"] = joint
        handles[f"joint{j}_actuator"] = actuator
        handles[f"joint{j}_user_function"] = user_function  # keep it alive (symbolic: its expression tree)

    sensors: dict[str, int] = {}

    def node_sensor(name: str, node, variable) -> None:
        sensors[name] = mbs.AddSensor(
            eii.SensorNode(nodeNumber=node, outputVariableType=variable, storeInternal=True, writeToFile=False)
        )

    def body_sensor(name: str, body, local_position: list[float], variable) -> None:
        sensors[name] = mbs.AddSensor(
            eii.SensorBody(
                bodyNumber=body, localPosition=local_position, outputVariableType=variable, storeInternal=True, writeToFile=False
            )
        )

    origin = [0.0, 0.0, 0.0]
    for i, (node, body) in enumerate(zip(nodes, bodies), start=1):
        handles[f"link{i}_node"] = node
        handles[f"link{i}_body"] = body
        node_sensor(f"link{i}_coordinates", node, ovt.Coordinates)
        node_sensor(f"link{i}_coordinates_t", node, ovt.Coordinates_t)
        body_sensor(f"link{i}_com_position", body, origin, ovt.Position)
        body_sensor(f"link{i}_com_velocity", body, origin, ovt.Velocity)
        body_sensor(f"link{i}_angular_velocity", body, origin, ovt.AngularVelocity)
    body_sensor("tip_position", bodies[1], [half[1], 0.0, 0.0], ovt.Position)

    mbs.Assemble()
    rotation_index = 2 if dim == 2 else 5
    info = {
        "dim": dim,
        "n_ode2_coordinates": int(mbs.systemData.ODE2Size()),
        "link_mass_kg": [m for m, _ in inertia_info],
        "link_inertia_com_kg_m2": [j for _, j in inertia_info],
        "link_length_m": [g.length_m for g in geoms],
        "initial_absolute_angles_rad": [phi1, phi2],
        "rotation_coordinate_index": rotation_index,
    }
    return Model(
        kind=f"arm_rigid_{dim}d",
        params=params,
        options={**opts.to_dict(), "dim": dim, "user_functions": user_functions},
        system_container=sc,
        mbs=mbs,
        sensors=sensors,
        handles=handles,
        read_outputs=_read_outputs_rigid,
        info=info,
    )


def _read_outputs_rigid(model: Model) -> dict[str, np.ndarray]:
    """Standard arm outputs of a solved rigid arm (see :func:`build_arm_rigid`)."""
    k = model.info["rotation_coordinate_index"] + 1  # column 0 is time
    phi0 = model.info["initial_absolute_angles_rad"]
    q1, q2 = model.sensor_data("link1_coordinates"), model.sensor_data("link2_coordinates")
    v1, v2 = model.sensor_data("link1_coordinates_t"), model.sensor_data("link2_coordinates_t")
    phi1, phi2 = phi0[0] + q1[:, k], phi0[1] + q2[:, k]
    tip = model.sensor_data("tip_position")
    time_s = q1[:, 0]
    return {
        "time_s": time_s,
        "joint_angles_rad": np.column_stack([phi1, phi2 - phi1]),
        "joint_rates_rad_s": np.column_stack([v1[:, k], v2[:, k] - v1[:, k]]),
        "tip_position_m": tip[:, 1:3].copy(),
        "link_deflection_m": np.zeros((time_s.size, 2)),
    }

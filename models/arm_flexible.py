"""The two-link arm with flexible links: FFRF reduced-order bodies (CMS) from netgen meshes.

Each link is an ``ObjectFFRFreducedOrder`` (added with
``ObjectFFRFreducedOrderInterface(fem).AddObjectFFRFreducedOrder``) whose mode
basis comes from :mod:`flexmbs.models.fe`: by default 1 clamped-free in-plane
bending mode per link (seed 001), optionally a Hurty-Craig-Bampton basis. Every
mode is zero on the proximal face, so each link's floating frame *is* its
proximal joint frame (body x along the link axis, y in plane, z = joint axis).

Layout (``ArmOptions``): the arm moves in the x-y plane. Link 1's frame is at the
origin, rotated by theta1 about z; link 2's frame sits at the centre of link 1's
distal face, rotated by theta1 + theta2 (``initial_angles_rad``; "hanging" is
link 1 along -y). Joint 1 (ground - link 1, at the origin) and joint 2 (centre
of link 1's distal face - centre of link 2's proximal face) are revolute about
z; face centres and face motion come from the named faces' nodes and area
weights (``MarkerSuperElementRigid`` / ``MarkerSuperElementPosition``).
``lock_joints=True`` replaces them by fully fixed joints (``ObjectJointGeneric``)
for locked-joint eigenfrequencies.

Loads: gravity (``gravity_vector``) on both links; at each joint viscous
damping ``joint_damping_n_m_s_per_rad`` on the relative joint rate and the joint
torque ``torque_n_m(params, joint, t)`` (positive counter-clockwise about +z on
the outboard link, the reaction on the inboard link / ground; zero after
``torque_off_time_s``), evaluated in C++ by Exudyn symbolic user functions.
Two ways of writing joints and drives give the same motion (4e-7 relative,
1e-13 with Craig-Bampton bases, in the
tests): ``formulation="reference"`` (torsional spring-dampers and revolute
joints on rigid face markers) and the default ``"fast"`` (planar
constraints and a linear joint-rate damper), 5-8x cheaper; see
:func:`build_arm_flexible`.

Mode selection: only in-plane bending modes are retained (``fe`` module):
out-of-plane bending, torsion and axial modes are dropped for the planar arm.

Structural damping is per mode: the reduced damping matrix
``D = M Phi diag(2 zeta_k omega_k) Phi^T M`` is built from the eigen-decomposition
(Phi mass-normalised) of the link's reduced (K, M) with the proximal face
clamped, and ``zeta_k`` = ``modal_damping_ratios[k]`` in frequency order, the last
value repeated for further modes (seed 001 lists three ratios for three system
peaks; mapping them to each link's modes is our choice, REFERENCE.md). For a
clamped-free basis this is exactly diagonal modal damping; for a
Craig-Bampton basis it damps the reduced link's own modes, not its raw
(static/fixed-interface) coordinates.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from flexmbs.models.arm_common import DEFAULT_MESH_SIZE_M, TORQUE_OFF_SLACK_S, ArmOptions, gravity_vector, initial_angles_rad, link_geometry
from flexmbs.models.base import Model, ModelError
from flexmbs.models.fe import INTERFACES, LinkFE, bar_spec_from_geometry, build_link_fe
from flexmbs.models.parameters import ParameterSet

__all__ = ["build_arm_flexible", "arm_eigenfrequencies_hz", "modal_damping_matrix", "link_modes"]

#: Ways of writing joints and drives (see :func:`build_arm_flexible`).
FORMULATIONS = ("fast", "reference")

#: Upper bound (Hz) for the joint (pendulum) modes that come out as numerical zeros with
#: free joints in :func:`arm_eigenfrequencies_hz`; larger values mean something is wrong.
ZERO_FREQUENCY_HZ = 0.5


def link_modes(
    params: ParameterSet,
    link: int,
    options: ArmOptions | None = None,
    n_modes: int = 1,
    interface: str = "clamped_free",
    mesh_size_m: float = DEFAULT_MESH_SIZE_M,
    keep: str = "in_plane",
) -> LinkFE:
    """The meshed link ``link`` (1 or 2) with its retained modes (cached, :func:`~flexmbs.models.fe.build_link_fe`)."""
    geom = link_geometry(params, link, options)
    return build_link_fe(bar_spec_from_geometry(geom, mesh_size_m), interface=interface, n_modes=n_modes, keep=keep)


def modal_damping_matrix(
    mass: np.ndarray, stiffness: np.ndarray, ratios: tuple[float, ...] | list[float] | float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per-mode damping matrix of a reduced body.

    Parameters
    ----------
    mass, stiffness
        Reduced (n, n) matrices, positive definite.
    ratios
        Modal damping ratios in frequency order; a mode beyond the list takes the last value.

    Returns
    -------
    damping, frequencies_hz, zeta
        ``D = M Phi diag(2 zeta_k omega_k) Phi^T M`` (Phi^T M Phi = I), the
        modal frequencies (Hz) and the ratio given to each.
    """
    from scipy.linalg import eigh

    r = np.atleast_1d(np.asarray(ratios, dtype=float))
    if r.size == 0 or np.any(r < 0):
        raise ModelError(f"modal damping ratios {ratios!r}: need at least one value >= 0")
    w2, phi = eigh(stiffness, mass)
    omega = np.sqrt(np.abs(w2))
    zeta = np.array([r[min(k, r.size - 1)] for k in range(omega.size)])
    mphi = mass @ phi
    damping = mphi @ np.diag(2.0 * zeta * omega) @ mphi.T
    return 0.5 * (damping + damping.T), omega / (2.0 * math.pi), zeta


def _torque_function(params: ParameterSet, joint: int):
    """springTorqueUserFunction of joint ``joint``: returns the connector's torque law.

    Exudyn's torsional connector applies *minus* its torque to marker 1 (like a
    spring k*phi), so the law is ``damping * omega - tau(t)`` for a drive torque
    tau(t) acting counter-clockwise on marker 1 (the outboard link).
    """
    import exudyn as exu

    esym = exu.symbolic
    amp = float(params[f"torque{joint}_amplitude_n_m"])
    omega = float(params["torque_omega_rad_s"])
    t_off = float(params["torque_off_time_s"])

    def springTorqueUserFunction(mbs, t, itemNumber, rotation, angularVelocity, stiffness, damping, offset):
        zero = esym.Real(0.0)  # IfThenElse takes symbolic reals only
        # torque_n_m: 0 for t > t_off (+ its slack) or t < 0, else amp sin(omega t)
        tau = esym.IfThenElse(t > t_off + TORQUE_OFF_SLACK_S, zero, esym.IfThenElse(t < 0.0, zero, amp * esym.sin(omega * t)))
        return damping * angularVelocity - tau

    return springTorqueUserFunction


def _drive_function(params: ParameterSet, scale: float):
    """loadUserFunction of one drive coordinate: ``scale * torque_n_m(...) / amplitude``, i.e. ``scale sin(omega t)`` for 0 <= t <= t_off."""
    import exudyn as exu

    esym = exu.symbolic
    omega = float(params["torque_omega_rad_s"])
    t_off = float(params["torque_off_time_s"])

    def loadUserFunction(mbs, t, load):
        zero = esym.Real(0.0)  # IfThenElse takes symbolic reals only
        return esym.IfThenElse(t > t_off + TORQUE_OFF_SLACK_S, zero, esym.IfThenElse(t < 0.0, zero, scale * esym.sin(omega * t)))

    return loadUserFunction


def build_arm_flexible(
    params: ParameterSet,
    options: ArmOptions | None = None,
    n_modes: int = 1,
    interface: str = "clamped_free",
    mesh_size_m: float = DEFAULT_MESH_SIZE_M,
    lock_joints: bool = False,
    *,
    formulation: str = "fast",
) -> Model:
    """Build the flexible (FFRF reduced-order) two-link arm; assembled, not solved.

    Parameters
    ----------
    params
        An ``arm_ti6al4v``-schema parameter set.
    options
        :class:`ArmOptions` (in-plane side, gravity, start pose).
    n_modes
        In-plane bending eigenmodes per link (>= 1; 0 allowed for
        ``"craig_bampton"``, which adds the 2 in-plane static modes of the
        distal face to them).
    interface
        ``"clamped_free"`` (default) or ``"craig_bampton"`` (:mod:`flexmbs.models.fe`).
    mesh_size_m
        netgen ``maxh`` of the second-order tetrahedral mesh. First in-plane
        frequency against a 3.3 mm mesh: 10 mm +0.36 % (link 1) / +0.67 % (link 2),
        7.5 mm +0.36 % / +0.37 %, 5 mm +0.07 % / +0.09 %; the peak link
        deflection (forced phase) is 0.5 % / 1.3 % low at 10 mm, 0.5 % / 0.7 % at
        7.5 mm and 0.1 % / 0.2 % at 5 mm.
    lock_joints
        Weld both joints (eigenfrequency studies); joint 2 is then a fully
        fixed ``ObjectJointGeneric`` on the face markers in either formulation.
    formulation
        How joints and drives are written; both give the same motion (the test
        suite checks it), ``"fast"`` is 5-8x cheaper (5 s of motion in 1.4-2.2 s
        instead of 9-14 s):

        ``"reference"``
            Textbook Exudyn: ``MarkerSuperElementRigid`` on all four end faces,
            ``ObjectJointRevoluteZ`` at both joints and an
            ``ObjectConnectorTorsionalSpringDamper`` (stiffness 0, damping c,
            symbolic torque user function) per joint.
        ``"fast"`` (default)
            Exact for in-plane mode bases, where no face rotates out of plane:
            the proximal frames are the floating-frame nodes (every mode vanishes
            on the proximal face); joint 2 holds link 1's distal-face centre
            (``MarkerSuperElementPosition``) and link 2's origin together in x, y
            and keeps link 2 in plane against ground (z, rotations about x, y);
            the joint rates are linear in the coordinates,
            ``w1 = dpsi1``, ``w2 = dpsi2 - dpsi1 - r . dq1`` (psi: the Rxyz angle about z
            of each floating frame, r: rotation of link 1's distal face per modal
            coordinate, :meth:`~flexmbs.models.fe.LinkFE.face_rotation_matrix`), so
            the joint damping is one constant damping matrix
            ``c (g1 g1^T + g2 g2^T)`` (``ObjectGenericODE2`` with zero mass) and the
            torques are ``LoadCoordinate``s ``tau_j(t) g_j`` with symbolic user
            functions. ``MarkerSuperElementRigid`` cost about 6 us plus 0.6 us per
            interface node per evaluation and dominated the reference run time.

    Returns
    -------
    Model
        ``kind = "arm_ffrf"``; ``read_outputs`` gives ``time_s``,
        ``joint_angles_rad``, ``tip_position_m``, ``link_deflection_m``.
    """
    import exudyn as exu
    import exudyn.itemInterface as eii
    from exudyn.FEM import ObjectFFRFreducedOrderInterface
    from exudyn.advancedUtilities import CreateSymbolicUserFunction
    from exudyn.rigidBodyUtilities import RotationMatrixZ

    opts = options or ArmOptions()
    if interface not in INTERFACES:
        raise ModelError(f"interface '{interface}' is not allowed; allowed: {', '.join(INTERFACES)}")
    lowest = 0 if interface == "craig_bampton" else 1
    if not isinstance(n_modes, int) or isinstance(n_modes, bool) or n_modes < lowest:
        raise ModelError(f"n_modes = {n_modes!r}; must be an integer >= {lowest} for interface '{interface}'")
    if not (isinstance(mesh_size_m, (int, float)) and mesh_size_m > 0):
        raise ModelError(f"mesh_size_m = {mesh_size_m!r}; must be > 0")
    if formulation not in FORMULATIONS:
        raise ModelError(f"formulation '{formulation}' is not allowed; allowed: {', '.join(FORMULATIONS)}")
    fast = formulation == "fast"

    theta0 = initial_angles_rad(opts)
    gravity = gravity_vector(params, opts)
    ratios = params["modal_damping_ratios"]
    joint_damping = float(params["joint_damping_n_m_s_per_rad"])

    sc = exu.SystemContainer()
    mbs = sc.AddSystem()
    ground = mbs.AddObject(eii.ObjectGround(referencePosition=[0.0, 0.0, 0.0]))

    links: list[LinkFE] = []
    bodies: list[dict] = []
    damping_info: list[dict[str, list[float]]] = []
    position = np.zeros(3)
    angle = 0.0
    for i in (1, 2):
        lfe = link_modes(params, i, opts, n_modes=n_modes, interface=interface, mesh_size_m=mesh_size_m)
        links.append(lfe)
        angle += theta0[i - 1]
        rot = RotationMatrixZ(angle)
        cms = ObjectFFRFreducedOrderInterface(lfe.fem, rigidBodyNodeType=exu.NodeType.RotationRxyz)
        body = cms.AddObjectFFRFreducedOrder(
            mbs,
            positionRef=list(position),
            rotationMatrixRef=rot,
            gravity=gravity,
            color=[0.2, 0.5, 0.9, 1.0] if i == 1 else [0.9, 0.5, 0.2, 1.0],
            name=f"link{i}",
        )
        damp, freq_hz, zeta = modal_damping_matrix(cms.massMatrixReduced, cms.stiffnessMatrixReduced, ratios)
        dmc = exu.MatrixContainer()
        dmc.SetWithDenseMatrix(damp, useDenseMatrix=True)
        mbs.SetObjectParameter(body["oFFRFreducedOrder"], "dampingMatrixReduced", dmc)
        damping_info.append({"frequencies_hz": freq_hz.tolist(), "zeta": zeta.tolist()})
        body["cms"] = cms
        bodies.append(body)
        position = position + rot @ np.array([lfe.spec.length_m, 0.0, 0.0])

    def face_marker(k: int, face: str, rotation=None):
        lfe = links[k]
        nodes, weights = (lfe.proximal_nodes, lfe.proximal_weights) if face == "proximal" else (lfe.distal_nodes, lfe.distal_weights)
        kwargs = {} if rotation is None else {"localHT": exu.HT(rotation=rotation, translation=[0.0, 0.0, 0.0])}
        return mbs.AddMarker(
            eii.MarkerSuperElementRigid(
                bodyNumber=bodies[k]["oFFRFreducedOrder"],
                meshNodeNumbers=np.asarray(nodes),
                weightingFactors=np.asarray(weights),
                **kwargs,
            )
        )

    def face_point_marker(k: int):
        lfe = links[k]
        return mbs.AddMarker(
            eii.MarkerSuperElementPosition(
                bodyNumber=bodies[k]["oFFRFreducedOrder"],
                meshNodeNumbers=np.asarray(lfe.distal_nodes),
                weightingFactors=np.asarray(lfe.distal_weights),
            )
        )

    # Marker frames of each joint coincide in the start pose, so joint rotations start at 0.
    m_ground = mbs.AddMarker(
        eii.MarkerBodyRigid(bodyNumber=ground, localHT=exu.HT(rotation=RotationMatrixZ(theta0[0]), translation=[0.0, 0.0, 0.0]))
    )
    markers: dict[str, Any] = {"ground": m_ground}
    if fast:
        markers["link1_proximal"] = mbs.AddMarker(eii.MarkerNodeRigid(nodeNumber=bodies[0]["nRigidBody"]))
        markers["link2_proximal"] = mbs.AddMarker(eii.MarkerNodeRigid(nodeNumber=bodies[1]["nRigidBody"]))
        markers["link1_distal_point"] = face_point_marker(0)
        if lock_joints:
            markers["link1_distal"] = face_marker(0, "distal", RotationMatrixZ(theta0[1]))
    else:
        markers["link1_proximal"] = face_marker(0, "proximal")
        markers["link1_distal"] = face_marker(0, "distal", RotationMatrixZ(theta0[1]))
        markers["link2_proximal"] = face_marker(1, "proximal")
    markers["link2_distal_point"] = face_point_marker(1)

    # joints
    joints = []
    if lock_joints:
        for ma, mb in ((m_ground, markers["link1_proximal"]), (markers["link1_distal"], markers["link2_proximal"])):
            joints.append(mbs.AddObject(eii.ObjectJointGeneric(markerNumbers=[ma, mb], constrainedAxes=[1, 1, 1, 1, 1, 1])))
    else:
        joints.append(mbs.AddObject(eii.ObjectJointRevoluteZ(markerNumbers=[m_ground, markers["link1_proximal"]])))
        if fast:
            joints.append(
                mbs.AddObject(eii.ObjectJointSpherical(markerNumbers=[markers["link1_distal_point"], markers["link2_proximal"]], constrainedAxes=[1, 1, 0]))
            )
            joints.append(
                mbs.AddObject(eii.ObjectJointGeneric(markerNumbers=[m_ground, markers["link2_proximal"]], constrainedAxes=[0, 0, 1, 1, 1, 0]))
            )
        else:
            joints.append(mbs.AddObject(eii.ObjectJointRevoluteZ(markerNumbers=[markers["link1_distal"], markers["link2_proximal"]])))

    # joint damping and drive torques
    symbolic: list[Any] = []  # expression trees must outlive the model
    drive_items: list[Any] = []
    drive_loads: list[dict[str, Any]] = []  # fast formulation: one LoadCoordinate per driven coordinate
    r1 = links[0].face_rotation_matrix("distal")[2]  # link 1 distal-face rotation about z per modal coordinate
    n_q1 = r1.size
    if fast:
        # coordinates of the drive object: [rigid1 (6), modal1 (n_q1), rigid2 (6)]; psi = Rxyz angle index 5
        n_c = 12 + n_q1
        i_psi1, i_psi2 = 5, 6 + n_q1 + 5
        g1 = np.zeros(n_c)
        g1[i_psi1] = 1.0
        g2 = np.zeros(n_c)
        g2[i_psi2] = 1.0
        g2[i_psi1] = -1.0
        g2[6 : 6 + n_q1] = -r1
        node_list = [bodies[0]["nRigidBody"], bodies[0]["nGenericODE2"], bodies[1]["nRigidBody"]]
        mass0 = exu.MatrixContainer()
        mass0.SetWithDenseMatrix(np.zeros((n_c, n_c)), useDenseMatrix=True)
        dmat = exu.MatrixContainer()
        dmat.SetWithDenseMatrix(joint_damping * (np.outer(g1, g1) + np.outer(g2, g2)), useDenseMatrix=True)
        kmat = exu.MatrixContainer()
        kmat.SetWithDenseMatrix(np.zeros((n_c, n_c)), useDenseMatrix=True)
        drive_items.append(
            mbs.AddObject(eii.ObjectGenericODE2(nodeNumbers=node_list, massMatrix=mass0, stiffnessMatrix=kmat, dampingMatrix=dmat, visualization=eii.VObjectGenericODE2(show=False)))
        )
        # generalized drive force tau1(t) g1 + tau2(t) g2 = s(t) (A1 g1 + A2 g2): torque_n_m gives both
        # joints the same time law s(t) = sin(omega t) on 0 <= t <= t_off (one omega, one t_off)
        force = float(params["torque1_amplitude_n_m"]) * g1 + float(params["torque2_amplitude_n_m"]) * g2
        coord_of = [(node_list[0], k) for k in range(6)] + [(node_list[1], k) for k in range(n_q1)] + [(node_list[2], k) for k in range(6)]
        for idx in np.flatnonzero(np.abs(force) > 0.0):
            node, k = coord_of[idx]
            mc = mbs.AddMarker(eii.MarkerNodeCoordinate(nodeNumber=node, coordinate=int(k)))
            load = mbs.AddLoad(eii.LoadCoordinate(markerNumber=mc, load=0.0))
            sf = CreateSymbolicUserFunction(mbs, _drive_function(params, float(force[idx])), "loadUserFunction", load)
            mbs.SetLoadParameter(load, "loadUserFunction", sf)
            symbolic.append(sf)
            drive_items.append(load)
            drive_loads.append({"load": load, "node": node, "coordinate": int(k), "scale": float(force[idx]), "function": sf})
    else:
        for j, (ma, mb) in enumerate(((m_ground, markers["link1_proximal"]), (markers["link1_distal"], markers["link2_proximal"])), start=1):
            turns = mbs.AddNode(eii.NodeGenericData(numberOfDataCoordinates=1, initialCoordinates=[0.0]))
            conn = mbs.AddObject(
                eii.ObjectConnectorTorsionalSpringDamper(markerNumbers=[ma, mb], nodeNumber=turns, stiffness=0.0, damping=joint_damping)
            )
            sf = CreateSymbolicUserFunction(mbs, _torque_function(params, j), "springTorqueUserFunction", conn)
            mbs.SetObjectParameter(conn, "springTorqueUserFunction", sf)
            symbolic.append(sf)
            drive_items.append(conn)

    ovt = exu.OutputVariableType
    sensors = {
        "link1_frame": mbs.AddSensor(eii.SensorNode(nodeNumber=bodies[0]["nRigidBody"], outputVariableType=ovt.Coordinates, storeInternal=True)),
        "link2_frame": mbs.AddSensor(eii.SensorNode(nodeNumber=bodies[1]["nRigidBody"], outputVariableType=ovt.Coordinates, storeInternal=True)),
        "link1_modal": mbs.AddSensor(eii.SensorNode(nodeNumber=bodies[0]["nGenericODE2"], outputVariableType=ovt.Coordinates, storeInternal=True)),
        "link2_modal": mbs.AddSensor(eii.SensorNode(nodeNumber=bodies[1]["nGenericODE2"], outputVariableType=ovt.Coordinates, storeInternal=True)),
        "tip_position": mbs.AddSensor(eii.SensorMarker(markerNumber=markers["link2_distal_point"], outputVariableType=ovt.Position, storeInternal=True)),
    }
    if not fast:
        for j, conn in enumerate(drive_items, start=1):
            sensors[f"joint{j}_rotation"] = mbs.AddSensor(eii.SensorObject(objectNumber=conn, outputVariableType=ovt.Rotation, storeInternal=True))
    mbs.Assemble()

    # transverse (local y) deflection of each distal face centre per modal coordinate
    deflection_rows = [lfe.face_displacement_matrix("distal")[1] for lfe in links]

    def read_outputs(model: Model) -> dict[str, np.ndarray]:
        f1 = model.sensor_data("link1_frame")
        f2 = model.sensor_data("link2_frame")
        q1 = model.sensor_data("link1_modal")[:, 1:]
        q2 = model.sensor_data("link2_modal")[:, 1:]
        tip = model.sensor_data("tip_position")
        if "joint1_rotation" in model.sensors:  # reference formulation: the connectors measure the joints
            a1 = model.sensor_data("joint1_rotation")[:, 1]
            a2 = model.sensor_data("joint2_rotation")[:, 1]
        else:  # Rxyz angle about z (planar motion) and the linearised distal-face rotation
            a1 = f1[:, 6]
            a2 = f2[:, 6] - f1[:, 6] - q1 @ r1
        return {
            "time_s": f1[:, 0].copy(),
            "joint_angles_rad": np.column_stack([theta0[0] + a1, theta0[1] + a2]),
            "tip_position_m": tip[:, 1:3].copy(),
            "link_deflection_m": np.column_stack([q1 @ deflection_rows[0], q2 @ deflection_rows[1]]),
        }

    info: dict[str, Any] = {
        "n_ode2_coordinates": int(mbs.systemData.ODE2Size()),
        "n_algebraic_coordinates": int(mbs.systemData.AEsize()),
        "interface": interface,
        "n_modes": n_modes,
        "mesh_size_m": float(mesh_size_m),
        "formulation": formulation,
        "rigid_body_node": "RotationRxyz",
    }
    for i, (lfe, dinfo) in enumerate(zip(links, damping_info), start=1):
        info[f"link{i}"] = {
            "mesh_nodes": lfe.n_nodes,
            "mode_kinds": list(lfe.mode_kinds),
            "mode_frequencies_hz": [float(f) for f in dinfo["frequencies_hz"]],
            "modal_damping_ratios": dinfo["zeta"],
            "fixed_interface_frequencies_hz": [None if not np.isfinite(f) else float(f) for f in lfe.column_frequencies_hz],
            "interface_nodes": {"proximal": int(lfe.proximal_nodes.size), "distal": int(lfe.distal_nodes.size)},
            "cache": dict(lfe.cache_info),
        }
    handles = {
        "ground": ground,
        "bodies": [b["oFFRFreducedOrder"] for b in bodies],
        "rigid_nodes": [b["nRigidBody"] for b in bodies],
        "modal_nodes": [b["nGenericODE2"] for b in bodies],
        "markers": markers,
        "joints": joints,
        "drive": drive_items,
        "drive_loads": drive_loads,
        "symbolic_functions": symbolic,
        "cms": [b["cms"] for b in bodies],
        "link_fe": links,
    }
    return Model(
        kind="arm_ffrf",
        params=params,
        options={
            **opts.to_dict(),
            "n_modes": n_modes,
            "interface": interface,
            "mesh_size_m": float(mesh_size_m),
            "lock_joints": bool(lock_joints),
            "formulation": formulation,
        },
        system_container=sc,
        mbs=mbs,
        sensors=sensors,
        handles=handles,
        read_outputs=read_outputs,
        info=info,
    )


def arm_eigenfrequencies_hz(
    params: ParameterSet,
    options: ArmOptions | None = None,
    n_modes: int = 1,
    interface: str = "clamped_free",
    joints: str = "free",
    n_values: int = 6,
    mesh_size_m: float = DEFAULT_MESH_SIZE_M,
    formulation: str = "fast",
) -> np.ndarray:
    """Undamped eigenfrequencies (Hz) of the flexible arm, linearised at the start pose.

    Uses ``mbs.ComputeODE2Eigenvalues(convert2Frequencies=True)`` with the joint
    constraints projected out (dense SVD null space of the constraint Jacobian,
    ``ignoreAlgebraicEquations=False``). With ``joints="free"`` the two lowest
    values are the joint (pendulum) modes and are dropped: Exudyn does not
    linearise gravity through the constraint forces and the joint drives have
    no stiffness, so they come out as numerical zeros (observed below 0.01 Hz; a
    value above :data:`ZERO_FREQUENCY_HZ` raises ``ModelError``). What remains
    are the elastic modes of the chain with free (pinned) joints.
    ``joints="locked"`` welds both joints (a cantilevered two-link beam) and
    nothing is dropped. The first ``n_values`` are returned (fewer if the
    reduced system has fewer).

    Notes
    -----
    A single clamped-free mode per link represents the free-joint chain
    poorly (its first elastic mode came out 40 % above a Craig-Bampton or
    2-mode basis); the locked-joint modes converge much faster.
    """
    if joints not in ("free", "locked"):
        raise ModelError(f"joints = '{joints}'; allowed: free, locked")
    if not isinstance(n_values, int) or n_values < 1:
        raise ModelError(f"n_values = {n_values!r}; must be an integer >= 1")
    model = build_arm_flexible(
        params,
        options,
        n_modes=n_modes,
        interface=interface,
        mesh_size_m=mesh_size_m,
        lock_joints=joints == "locked",
        formulation=formulation,
    )
    freq, _ = model.mbs.ComputeODE2Eigenvalues(
        convert2Frequencies=True, useAbsoluteValues=True, ignoreAlgebraicEquations=False, useSparseSolver=False
    )
    freq = np.sort(np.abs(np.asarray(freq, dtype=float)))
    n_zero = 2 if joints == "free" else 0
    if n_zero and (freq.size < n_zero or freq[n_zero - 1] > ZERO_FREQUENCY_HZ):
        raise ModelError(f"expected {n_zero} zero joint modes below {ZERO_FREQUENCY_HZ} Hz, got {freq[:n_zero + 1]}")
    return freq[n_zero:][:n_values]

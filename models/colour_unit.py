"""Colour unit of a flexographic press: press cylinder and anilox roll, bearings, nip, excitation.

Frame (DESIGN.md): roller axes along y (print width), x through the nip (line of
centres), z vertical. The press (plate) cylinder sits at x = 0, the anilox roll at
x = R_contact + R_anilox - infeed, so the undeformed rollers overlap by the infeed.
The nip is ``n`` spring-dampers between the roller axes at the spring centres
across the print width (:func:`flexmbs.models.contact.nip_spring_positions_m`),
each standing for its width share; the law is evaluated in C++ (symbolic user
function) and the image coverage enters through each spring's ``stiffness``
parameter, updated once per step.

The contact radius of the press cylinder is that of the plate repeat,
R_contact = U / (2 pi): the plate and sleeve sit on the body tube.

Rollers are modelled non-rotating; the print image passes the nip as a
prescribed, time-varying coverage at the print speed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np

from flexmbs.models.base import Model, ModelError
from flexmbs.models.parameters import ParameterSet

__all__ = ["Excitation", "build_colour_unit", "ROLLER_KINDS", "MODAL_OPTIONS", "ColourUnitParams", "load_colour_unit_params", "nip_forces_now_n"]

ROLLER_KINDS = ("chain", "modal")
MODAL_OPTIONS = ("n_modes", "mode_kind", "mesh_size_m", "mesh_preset", "marker_nodes", "damping_ratio")
"""Keyword options of the modal roller that ``build_colour_unit(roller_options=...)`` passes on."""


@dataclass(frozen=True)
class Excitation:
    """What drives the colour unit.

    Parameters
    ----------
    kind
        ``"none"``, ``"hammer"`` (half-sine at a point of one roller), ``"pair"``
        (half-sine pair force between the rollers at the nip centre, in x, as in
        the seed), ``"image"`` (the plate image passing the nip at the print speed)
        or ``"runout"`` (once-per-revolution radial runout of the press cylinder,
        as an equivalent pair force a1 * width * e * sin(2 pi f_rot t)).
    roller
        ``"press"`` or ``"anilox"`` (hammer).
    y_m
        Axial position of the hammer (default: roller centre).
    direction
        Unit vector of the hammer force (default +x).
    t0_s
        Start of the impulse.
    coverage
        ``coverage(t) -> array(n_springs)`` for ``kind="image"`` (see
        :func:`flexmbs.models.print_image.coverage_function`).
    """

    kind: str = "none"
    roller: str = "press"
    y_m: float = 0.0
    direction: tuple[float, float, float] = (1.0, 0.0, 0.0)
    t0_s: float = 1.0e-3
    coverage: Callable[[float], np.ndarray] | None = field(default=None, compare=False)

    def __post_init__(self) -> None:
        kinds = ("none", "hammer", "pair", "image", "runout")
        if self.kind not in kinds:
            raise ModelError(f"excitation '{self.kind}' is not allowed; allowed: {', '.join(kinds)}")
        if self.roller not in ("press", "anilox"):
            raise ModelError(f"excitation roller '{self.roller}'; allowed: press, anilox")
        if self.kind == "image" and self.coverage is None:
            raise ModelError("excitation 'image' needs a coverage function (plate image and print speed)")


def contact_radius_press_m(unit: ParameterSet) -> float:
    """Contact radius of the press cylinder with sleeve and plate: U / (2 pi)."""
    return float(unit["plate_repeat_m"]) / (2.0 * math.pi)


def build_colour_unit(
    press: ParameterSet,
    anilox: ParameterSet,
    unit: ParameterSet,
    n_segments: int = 4,
    journal_bodies: bool = True,
    rollers: tuple[str, ...] = ("press", "anilox"),
    contact: bool = True,
    installed: bool = True,
    excitation: Excitation | None = None,
    sensor_y_m: tuple[float, ...] | None = None,
    roller_kind: str = "chain",
    user_functions: str = "symbolic",
    roller_options: dict[str, Any] | None = None,
) -> Model:
    """Build the colour unit (or one roller of it) as an Exudyn system.

    Parameters
    ----------
    press, anilox
        Roller parameter sets (``roller_press_cylinder`` schema).
    unit
        ``colour_unit`` parameter set (bearings, nip, print, excitation).
    n_segments
        Rigid body segments per roller body (DMBS).
    journal_bodies
        One journal body at each roller end (the body in the bearing).
    rollers
        Which rollers to build: both (default) or one, e.g. ``("press",)``.
    contact
        Add the nip springs (needs both rollers).
    installed
        Bearings on (``False``: free-free, for the soft-suspension modes).
    excitation
        :class:`Excitation` (default none).
    sensor_y_m
        Axial positions of the virtual triaxial accelerometers on each roller
        (default: 9 equally spaced over the body).
    roller_kind
        ``"chain"`` (rigid-body chain, ``n_segments``) or ``"modal"`` (FFRF/CMS
        roller, :func:`~flexmbs.models.roller_modal.add_roller_modal`).
    user_functions
        ``"symbolic"`` (C++) or ``"python"`` for the nip law.
    roller_options
        Options of the modal roller (:data:`MODAL_OPTIONS`: ``n_modes``,
        ``mode_kind``, ``mesh_size_m``, ``mesh_preset``, ``marker_nodes``,
        ``damping_ratio``); only with ``roller_kind="modal"``.

    Returns
    -------
    Model
        kind ``"colour_unit"``; handles ``rollers`` ({name: RollerChain}),
        ``nip_springs`` (object numbers), ``nip_y_m``, ``nip_width_share_m``,
        ``sensor_y_m``; sensors ``acc_{roller}_{i}`` (triaxial acceleration at
        sensor i), ``nip_force_{i}`` (connector force, tension positive) and
        ``nip_gap_{i}``.
    """
    import exudyn as exu
    import exudyn.itemInterface as eii

    from flexmbs.models.bearings import add_bearing
    from flexmbs.models.contact import nip_spring_positions_m, nip_spring_user_function
    from flexmbs.models.roller_chain import add_roller_chain

    if roller_kind not in ROLLER_KINDS:
        raise ModelError(f"roller kind '{roller_kind}' is not available; available: {', '.join(ROLLER_KINDS)}")
    for r in rollers:
        if r not in ("press", "anilox"):
            raise ModelError(f"unknown roller '{r}'; allowed: press, anilox")
    if contact and len(set(rollers)) < 2:
        raise ModelError("the nip contact needs both rollers")
    if not isinstance(n_segments, int) or n_segments < 1:
        raise ModelError(f"n_segments = {n_segments!r}; must be an integer >= 1")
    roller_options = dict(roller_options or {})
    if roller_options and roller_kind != "modal":
        raise ModelError(f"roller options {sorted(roller_options)} apply to the modal roller only (roller kind '{roller_kind}')")
    unknown = sorted(set(roller_options) - set(MODAL_OPTIONS))
    if unknown:
        raise ModelError(f"unknown modal roller option(s) {', '.join(unknown)}; allowed: {', '.join(MODAL_OPTIONS)}")
    exc = excitation or Excitation()
    n_springs = int(round(float(unit["nip_spring_count"])))
    if n_springs < 1 or abs(n_springs - float(unit["nip_spring_count"])) > 1e-9:
        raise ModelError(f"{unit.origin}: nip_spring_count = {unit['nip_spring_count']} must be a whole number >= 1")

    sc = exu.SystemContainer()
    mbs = sc.AddSystem()
    ground = mbs.AddObject(eii.ObjectGround())
    r_p = contact_radius_press_m(unit)
    r_a = None
    chains: dict[str, Any] = {}
    x_anilox = 0.0
    if "anilox" in rollers:
        from flexmbs.models.roller_geometry import RollerGeometry

        r_a = RollerGeometry.from_params(anilox).body_outer_radius_m
        x_anilox = r_p + r_a - float(unit["nip_infeed_m"])
    params_of = {"press": press, "anilox": anilox}
    origin_of = {"press": (0.0, 0.0, 0.0), "anilox": (x_anilox, 0.0, 0.0)}
    for r in rollers:
        if roller_kind == "modal":  # FFRF/CMS roller (models/roller_modal.py); sections at the nip springs and sensors
            from flexmbs.models.roller_modal import add_roller_modal

            stations = [*nip_spring_positions_m(float(unit["print_width_m"]), n_springs)[0], *(sensor_y_m or ())]
            chains[r] = add_roller_modal(mbs, params_of[r], origin_m=origin_of[r], name=r, section_y_m=stations,
                                         **roller_options)
            continue
        chains[r] = add_roller_chain(mbs, params_of[r], n_segments=n_segments, journal_bodies=journal_bodies,
                                     origin_m=origin_of[r], name=r)

    bearings: list[int] = []
    bearing_records: list[dict[str, Any]] = []
    if installed:
        from flexmbs.models.bearings import GRAVITY_M_PER_S2, bearing_stiffness_matrices

        factor = float(unit["bearing_stiffening_factor"])
        load_law = float(unit["bearing_load_exponent"]) > 0.0
        for r, chain in chains.items():
            for y in chain.bearing_y_m:
                if load_law:  # the data the load-dependent preload needs (models/bearings.py)
                    k6, _ = bearing_stiffness_matrices(
                        float(unit[f"{r}_bearing_stiffness_x_n_per_m"]), float(unit[f"{r}_bearing_stiffness_z_n_per_m"]),
                        float(unit[f"{r}_bearing_tilt_stiffness_n_m_per_rad"]), 0.0, 0.0, 0.0, stiffening_factor=factor)
                    bearing_records.append({"roller": r, "y_m": float(y), "k6": k6,
                                            "weight_n": float(chain.mass_kg) * GRAVITY_M_PER_S2 / len(chain.bearing_y_m)})
                bearings.append(add_bearing(
                    mbs, chain, y,
                    stiffness_x_n_per_m=float(unit[f"{r}_bearing_stiffness_x_n_per_m"]),
                    stiffness_z_n_per_m=float(unit[f"{r}_bearing_stiffness_z_n_per_m"]),
                    tilt_stiffness_n_m_per_rad=float(unit[f"{r}_bearing_tilt_stiffness_n_m_per_rad"]),
                    damping_x_n_s_per_m=float(unit[f"{r}_bearing_damping_x_n_s_per_m"]),
                    damping_z_n_s_per_m=float(unit[f"{r}_bearing_damping_z_n_s_per_m"]),
                    tilt_damping_n_m_s_per_rad=float(unit[f"{r}_bearing_tilt_damping_n_m_s_per_rad"]),
                    stiffening_factor=factor,
                ))
                if load_law:
                    bearing_records[-1]["object"] = bearings[-1]

    handles: dict[str, Any] = {"rollers": chains, "bearings": bearings, "bearing_records": bearing_records,
                               "bearing_load_exponent": float(unit["bearing_load_exponent"]), "ground": ground,
                               "contact_radius_press_m": r_p, "radius_anilox_m": r_a, "x_anilox_m": x_anilox}
    sensors: dict[str, int] = {}
    keep_alive: list[Any] = []

    nip_objects: list[int] = []
    if contact:
        y_c, dy = nip_spring_positions_m(float(unit["print_width_m"]), n_springs)
        laws: dict[float, Any] = {}  # one recorded law per distinct width share (all equal by default): it holds no state
        for i, (y, share) in enumerate(zip(y_c, dy)):
            m_p = chains["press"].position_marker_at(mbs, float(y))
            m_a = chains["anilox"].position_marker_at(mbs, float(y))
            law_i = laws.get(float(share))
            if law_i is None:
                law_i = laws[float(share)] = nip_spring_user_function(
                    mbs, float(unit["nip_a1_n_per_m2"]), float(unit["nip_a2_n_per_m3"]), float(unit["nip_a3_n_per_m4"]),
                    float(unit["nip_damping_n_s_per_m2"]), float(share), mode=user_functions)
                keep_alive.append(law_i)
            obj = mbs.AddObject(eii.ObjectConnectorSpringDamper(
                markerNumbers=[m_p, m_a], referenceLength=r_p + r_a, stiffness=1.0, damping=0.0,
                springForceUserFunction=law_i, visualization=eii.VObjectConnectorSpringDamper(show=False)))
            nip_objects.append(obj)
            sensors[f"nip_force_{i}"] = mbs.AddSensor(eii.SensorObject(objectNumber=obj, storeInternal=True,
                                                                      outputVariableType=exu.OutputVariableType.Force))
            sensors[f"nip_gap_{i}"] = mbs.AddSensor(eii.SensorObject(objectNumber=obj, storeInternal=True,
                                                                    outputVariableType=exu.OutputVariableType.Distance))
        handles.update({"nip_springs": nip_objects, "nip_y_m": np.asarray(y_c), "nip_width_share_m": np.asarray(dy)})

    # Virtual triaxial accelerometers along each roller body.
    if sensor_y_m is None:
        any_chain = next(iter(chains.values()))
        y0, y1 = any_chain.body_y_range_m
        sensor_y_m = tuple(float(v) for v in np.linspace(y0, y1, 9))
    for r, chain in chains.items():
        for i, y in enumerate(sensor_y_m):
            sensors[f"acc_{r}_{i}"] = chain.sensor_at(mbs, float(y), output="Acceleration")
    handles["sensor_y_m"] = tuple(sensor_y_m)

    # Excitation.
    if exc.kind == "hammer":
        from flexmbs.models.linearize import hammer_load

        if exc.roller not in chains:
            raise ModelError(f"hammer on '{exc.roller}', which is not built")
        handles["hammer"] = hammer_load(mbs, chains[exc.roller].position_marker_at(mbs, exc.y_m), exc.direction,
                                        float(unit["hammer_peak_force_n"]), float(unit["hammer_duration_s"]), exc.t0_s)
    elif exc.kind in ("pair", "runout"):
        if len(chains) < 2:
            raise ModelError(f"excitation '{exc.kind}' acts between both rollers")
        from flexmbs.models.linearize import hammer_load

        m_p = chains["press"].position_marker_at(mbs, 0.0)
        m_a = chains["anilox"].position_marker_at(mbs, 0.0)
        if exc.kind == "pair":
            f0, dur = float(unit["hammer_peak_force_n"]), float(unit["hammer_duration_s"])
            handles["pair"] = (hammer_load(mbs, m_p, (-1.0, 0.0, 0.0), f0, dur, exc.t0_s),
                               hammer_load(mbs, m_a, (1.0, 0.0, 0.0), f0, dur, exc.t0_s))
        else:
            v = float(unit["print_speed_m_per_min"]) / 60.0
            f_rot = v / float(unit["plate_repeat_m"])
            amp = float(unit["nip_a1_n_per_m2"]) * float(unit["print_width_m"]) * float(unit["runout_amplitude_m"])
            handles["runout"] = _harmonic_pair_load(mbs, m_p, m_a, amp, f_rot)
    elif exc.kind == "image":
        if not contact:
            raise ModelError("excitation 'image' needs the nip contact")
        from flexmbs.models.contact import coverage_prestep

        mbs.SetPreStepUserFunction(coverage_prestep(mbs, nip_objects, exc.coverage))
    handles["keep_alive"] = keep_alive

    info = {
        "n_segments": n_segments,
        "journal_bodies": journal_bodies,
        "n_nip_springs": len(nip_objects),
        "rollers": list(chains),
        "contact": contact,
        "installed": installed,
        "excitation": exc.kind,
    }
    return Model(
        kind="colour_unit",
        params=unit,
        options={"n_segments": n_segments, "journal_bodies": journal_bodies, "rollers": list(rollers), "contact": contact,
                 "installed": installed, "excitation": exc.kind, "roller_kind": roller_kind, "user_functions": user_functions,
                 "roller_options": roller_options},
        system_container=sc,
        mbs=mbs,
        sensors=sensors,
        handles=handles,
        read_outputs=_read_outputs,
        info=info,
    )


def nip_forces_now_n(model: Model) -> np.ndarray:
    """Compressive force of each nip spring in the current state (after a static solve), N."""
    import exudyn as exu

    return np.array([max(-float(np.atleast_1d(model.mbs.GetObjectOutput(o, exu.OutputVariableType.Force))[0]), 0.0)
                     for o in model.handles.get("nip_springs", [])])


def _harmonic_pair_load(mbs, marker_press: int, marker_anilox: int, amplitude_n: float, freq_hz: float) -> tuple[int, int]:
    """Equal and opposite x forces amplitude * sin(2 pi f t) on the two rollers (runout equivalent)."""
    import exudyn.itemInterface as eii

    w = 2.0 * math.pi * freq_hz

    def push(mbs_, t, load):  # noqa: ARG001 - Exudyn signature
        return [amplitude_n * math.sin(w * t), 0.0, 0.0]

    def pull(mbs_, t, load):  # noqa: ARG001
        return [-amplitude_n * math.sin(w * t), 0.0, 0.0]

    return (mbs.AddLoad(eii.LoadForceVector(markerNumber=marker_press, loadVector=[0.0, 0.0, 0.0], loadVectorUserFunction=pull)),
            mbs.AddLoad(eii.LoadForceVector(markerNumber=marker_anilox, loadVector=[0.0, 0.0, 0.0], loadVectorUserFunction=push)))


def _read_outputs(model: Model) -> dict[str, np.ndarray]:
    """time_s, nip_force_n (n, n_springs; compressive, >= 0), nip_overlap_m, acc_{roller}_m_s2 (n, n_sensors, 3)."""
    out: dict[str, np.ndarray] = {}
    names = [k for k in model.sensors if k.startswith("nip_force_")]
    first = next(iter(model.sensors))
    out["time_s"] = model.sensor_data(first)[:, 0]
    if names:
        forces = np.column_stack([model.sensor_data(f"nip_force_{i}")[:, 1] for i in range(len(names))])
        out["nip_force_n"] = np.maximum(-forces, 0.0) * (forces <= 0.0)
        ref = model.handles["contact_radius_press_m"] + model.handles["radius_anilox_m"]
        gaps = np.column_stack([model.sensor_data(f"nip_gap_{i}")[:, 1] for i in range(len(names))])
        out["nip_overlap_m"] = ref - gaps
    for r in model.handles["rollers"]:
        acc = [model.sensor_data(f"acc_{r}_{i}")[:, 1:4] for i in range(len(model.handles["sensor_y_m"]))]
        out[f"acc_{r}_m_s2"] = np.stack(acc, axis=1)
    return out


@dataclass(frozen=True)
class ColourUnitParams:
    """The three parameter sets of a colour unit."""

    press: ParameterSet
    anilox: ParameterSet
    unit: ParameterSet

    def to_dict(self) -> dict[str, Any]:
        return {"press": self.press.to_dict(), "anilox": self.anilox.to_dict(), "unit": self.unit.to_dict()}


def load_colour_unit_params(
    press: str = "roller_press_cylinder",
    anilox: str = "roller_anilox",
    unit: str = "colour_unit",
    overrides: dict[str, Any] | None = None,
) -> ColourUnitParams:
    """Load the press, anilox and colour-unit sets; overrides ``press.KEY``, ``anilox.KEY`` or ``KEY`` (unit).

    Raises
    ------
    flexmbs.models.parameters.ParameterError
        One line naming file and key.
    """
    from flexmbs.models.parameters import ParameterError, load_parameter_set

    split: dict[str, dict[str, Any]] = {"press": {}, "anilox": {}, "unit": {}}
    for key, value in (overrides or {}).items():
        prefix, _, rest = key.partition(".")
        if rest and prefix in ("press", "anilox"):
            split[prefix][rest] = value
        elif rest:
            raise ParameterError(f"--set {key}: prefix '{prefix}' is not allowed; use press.KEY, anilox.KEY or a colour-unit KEY")
        else:
            split["unit"][key] = value
    return ColourUnitParams(
        load_parameter_set(press, split["press"] or None, schema="roller_press_cylinder" if press != "roller_press_cylinder" and str(press).endswith(".toml") else None),
        load_parameter_set(anilox, split["anilox"] or None, schema="roller_press_cylinder" if str(anilox).endswith(".toml") else None),
        load_parameter_set(unit, split["unit"] or None, schema="colour_unit" if str(unit).endswith(".toml") else None),
    )

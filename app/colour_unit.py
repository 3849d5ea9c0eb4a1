"""The colour unit above the models: modes, FRFs and print runs.

Configurations (seed 000's three identification steps):

* ``free``: one roller, no bearings (the soft suspension of the measurement is
  below every bending mode and is left out);
* ``installed``: one roller on its bearings;
* ``contact``: both rollers on their bearings, in contact at the infeed, after the
  static preload at the coverage of t = 0.

Each mode is classified by the displacement of the roller axes at the sensor
points: direction (``x`` through the nip, ``z`` vertical, or ``other`` for the
weak axial/torsional restraints), the roller that moves most, and, in contact,
whether the rollers move in phase or in anti-phase along x.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from flexmbs.app import linear as lin_
from flexmbs.app.simulate import Result, Scenario, simulate
from flexmbs.models.base import Model, ModelError
from flexmbs.models.colour_unit import ColourUnitParams, Excitation, build_colour_unit, nip_forces_now_n

__all__ = ["classify_mode", "bearing_matrices", "nip_tangent_stiffness_n_per_m", "fe3d_unit_modes", "seed_measured", "modes_summary", "CONFIGURATIONS", "FORMULATIONS", "ModeTable", "unit_model", "unit_linear", "unit_modes", "unit_frf", "print_run", "PrintRun"]

CONFIGURATIONS = ("free", "installed", "contact")

EXCLUDE_BELOW_HZ = 50.0
"""Modes below this are those of the weak axial and torsional restraints the bearings add so that a
non-rotating roller is not singular (4-40 Hz with the assumed values); they are left out of mode tables."""


def unit_model(params: ColourUnitParams, configuration: str, roller: str = "press", n_segments: int = 4,
               excitation: Excitation | None = None, **kw: Any) -> Model:
    """Build the colour unit in one of :data:`CONFIGURATIONS` (``roller`` for free/installed)."""
    if configuration not in CONFIGURATIONS:
        raise ModelError(f"configuration '{configuration}' is not allowed; allowed: {', '.join(CONFIGURATIONS)}")
    if configuration == "contact":
        return build_colour_unit(params.press, params.anilox, params.unit, n_segments=n_segments, excitation=excitation, **kw)
    return build_colour_unit(params.press, params.anilox, params.unit, n_segments=n_segments, rollers=(roller,),
                             contact=False, installed=configuration == "installed", excitation=excitation, **kw)


def prepare(model: Model, coverage0: np.ndarray | None = None) -> None:
    """Assemble, set the t = 0 coverage of the nip springs and solve the static preload.

    With ``bearing_load_exponent > 0`` the bearings' radial and tilt stiffness follow
    their static load (:func:`~flexmbs.models.bearings.solve_preload_with_bearing_law`;
    ``model.info["bearing_preload"]`` holds the converged load ratios and stiffness scales).
    """
    from flexmbs.models.contact import set_coverage
    from flexmbs.models.linearize import solve_static

    model.mbs.Assemble()
    springs = model.handles.get("nip_springs") or []
    exponent = float(model.params["bearing_load_exponent"]) if "bearing_load_exponent" in model.params.keys() else 0.0
    if exponent > 0.0 and springs and not model.handles.get("bearing_records"):
        raise ModelError(f"bearing_load_exponent = {exponent:g} needs the bearings as connectors (formulation 'chain')")
    if springs:
        c0 = np.ones(len(springs)) if coverage0 is None else np.asarray(coverage0, dtype=float)
        setter = model.handles.get("set_coverage")  # the linearised unit's coverage channel
        if setter is not None:
            setter(c0)
        else:
            set_coverage(model.mbs, springs, c0)
        if exponent > 0.0:
            from flexmbs.models.bearings import solve_preload_with_bearing_law

            model.info["bearing_preload"] = solve_preload_with_bearing_law(model, model.handles["bearing_records"],
                                                                           exponent)
        else:
            solve_static(model)


def unit_linear(model: Model, coverage0: np.ndarray | None = None) -> lin_.LinearSystem:
    """Static preload (in contact), then M, K, D about it."""
    from flexmbs.models.linearize import linearized_matrices

    prepare(model, coverage0)
    m, k, d = linearized_matrices(model)
    return lin_.LinearSystem(m, k, d)


@dataclass
class ModeTable:
    """Classified modes of one configuration."""

    configuration: str
    rollers: list[str]
    freq_hz: np.ndarray
    damping_ratio: np.ndarray
    direction: list[str]
    dominant_roller: list[str]
    phase: list[str]
    symmetry: list[str]
    shapes_x: dict[str, np.ndarray]
    shapes_z: dict[str, np.ndarray]
    sensor_y_m: tuple[float, ...]
    info: dict[str, Any] = field(default_factory=dict)

    def rows(self, direction: str | None = None) -> list[dict[str, Any]]:
        """One dict per mode (optionally of one direction), for tables and JSON."""
        out = []
        for i in range(len(self.freq_hz)):
            if direction and self.direction[i] != direction:
                continue
            out.append({"configuration": self.configuration, "freq_hz": float(self.freq_hz[i]),
                        "damping_ratio": float(self.damping_ratio[i]), "direction": self.direction[i],
                        "dominant_roller": self.dominant_roller[i], "phase": self.phase[i],
                        "symmetry": self.symmetry[i]})
        return out

    def bending(self, direction: str = "x", symmetry: str | None = None) -> np.ndarray:
        """Frequencies of the modes in ``direction`` (optionally only symmetric/antisymmetric ones), Hz."""
        return np.array([f for f, d, s in zip(self.freq_hz, self.direction, self.symmetry)
                         if d == direction and (symmetry is None or s == symmetry)])


def _point_matrix(model: Model, direction: str) -> dict[str, np.ndarray]:
    mbs = model.mbs
    return {r: np.array([ch.point_vector(mbs, y, direction) for y in model.handles["sensor_y_m"]])
            for r, ch in model.handles["rollers"].items()}


def classify_mode(nx: dict[str, np.ndarray], ny: dict[str, np.ndarray], nz: dict[str, np.ndarray]
                  ) -> tuple[str, str, str, str]:
    """Direction, dominant roller, phase and symmetry of one mode from its axis profiles.

    Parameters
    ----------
    nx, ny, nz
        Per roller, the x / y / z displacement of the mode at the (symmetric) sensor positions.

    Returns
    -------
    direction, dominant, phase, symmetry
        ``"x"``, ``"z"`` or ``"other"``; the roller with the largest amplitude;
        ``"in-phase"``, ``"anti-phase"``, ``"<roller> only"`` or ``"-"``; ``"symmetric"``
        (the centre moves) or ``"antisymmetric"`` (rocking) about the roller centre.
    """
    ex = sum(float(np.sum(v**2)) for v in nx.values())
    ez = sum(float(np.sum(v**2)) for v in nz.values())
    ey = sum(float(np.sum(v**2)) for v in ny.values())
    if max(ex, ez) < 0.5 * max(ey, 1e-300) or max(ex, ez) == 0.0:
        d = "other"
    else:
        d = "x" if ex >= ez else "z"
    disp = nx if d != "z" else nz
    amp = {r: float(np.max(np.abs(v))) for r, v in disp.items()}
    dom = max(amp, key=amp.get)
    ph = "-"
    if len(disp) == 2 and d in ("x", "z"):
        a, b = (float(disp[r][len(disp[r]) // 2]) for r in ("press", "anilox"))
        small = 0.05 * max(abs(a), abs(b))
        if abs(a) > small and abs(b) > small:
            ph = "in-phase" if a * b > 0 else "anti-phase"
        else:
            ph = f"{dom} only"
    prof = np.concatenate([disp[r] for r in disp])
    mirror = np.concatenate([disp[r][::-1] for r in disp])
    sym = float(prof @ mirror) / max(float(prof @ prof), 1e-300)
    return d, dom, ph, "symmetric" if sym > 0 else "antisymmetric"


def unit_modes(params: ColourUnitParams, configuration: str, roller: str = "press", n_segments: int = 4,
               n_modes: int = 12, coverage0: np.ndarray | None = None,
               exclude_below_hz: float = EXCLUDE_BELOW_HZ, roller_kind: str = "chain",
               roller_options: dict[str, Any] | None = None) -> ModeTable:
    """Eigenmodes of a configuration, classified (see module docstring).

    ``roller_kind``: ``"chain"`` (rigid-body chains, ``n_segments``) or ``"modal"``
    (FFRF/CMS rollers, :mod:`flexmbs.models.roller_modal`; ``roller_options`` such as
    ``{"n_modes": 6}``, :data:`~flexmbs.models.colour_unit.MODAL_OPTIONS`; default mesh and modes).
    """
    t0 = time.perf_counter()
    model = unit_model(params, configuration, roller, n_segments, roller_kind=roller_kind, roller_options=roller_options)
    lin = unit_linear(model, coverage0)
    modes = lin_.eigenmodes(lin, n_modes=None, exclude_below_hz=exclude_below_hz)
    px, pz, py = _point_matrix(model, "x"), _point_matrix(model, "z"), _point_matrix(model, "y")
    direction, dominant, phase, symmetry = [], [], [], []
    sx: dict[str, list[np.ndarray]] = {r: [] for r in px}
    sz: dict[str, list[np.ndarray]] = {r: [] for r in px}
    keep = []
    for j in range(modes.n_modes):
        phi = modes.shapes[:, j]
        nx = {r: px[r] @ phi for r in px}
        nz = {r: pz[r] @ phi for r in pz}
        ny = {r: py[r] @ phi for r in py}
        d, dom, ph, sym = classify_mode(nx, ny, nz)
        symmetry.append(sym)
        direction.append(d)
        dominant.append(dom)
        phase.append(ph)
        for r in px:
            sx[r].append(nx[r])
            sz[r].append(nz[r])
        keep.append(j)
        if len(keep) >= n_modes:
            break
    idx = np.array(keep, dtype=int)
    return ModeTable(
        configuration, list(px), modes.freq_hz[idx], modes.damping_ratio[idx], direction, dominant, phase, symmetry,
        {r: np.array(v).T for r, v in sx.items()}, {r: np.array(v).T for r, v in sz.items()},
        tuple(model.handles["sensor_y_m"]),
        {"wall_time_s": time.perf_counter() - t0, "n_dof": int(lin.mass.shape[0]), "n_segments": n_segments,
         "roller_kind": roller_kind, "roller_options": dict(roller_options or {})},
    )


def unit_frf(params: ColourUnitParams, configuration: str, roller: str = "press", n_segments: int = 4,
             freq_hz: np.ndarray | None = None, direction: str = "x", input_roller: str | None = None,
             input_y_m: float = 0.0, kind: str = "accelerance", roller_kind: str = "chain",
             roller_options: dict[str, Any] | None = None) -> tuple[lin_.FRF, list[str]]:
    """Drive-point and transfer FRFs: unit force at ``input_roller`` centre in ``direction``.

    ``roller_kind`` / ``roller_options``: as :func:`unit_modes`.

    Returns
    -------
    (FRF, output names): outputs are the axis points at the sensor positions of each roller.
    """
    model = unit_model(params, configuration, roller, n_segments, roller_kind=roller_kind, roller_options=roller_options)
    lin = unit_linear(model)
    f = np.linspace(20.0, 400.0, 1901) if freq_hz is None else np.asarray(freq_hz, dtype=float)
    chains = model.handles["rollers"]
    src = input_roller or (roller if configuration != "contact" else "press")
    b = chains[src].point_vector(model.mbs, input_y_m, direction)
    outs, names = [], []
    for r, ch in chains.items():
        for i, y in enumerate(model.handles["sensor_y_m"]):
            outs.append(ch.point_vector(model.mbs, y, direction))
            names.append(f"{r}_{i}_{direction}")
    return lin_.frf(lin, b, np.array(outs), f, kind=kind), names


@dataclass
class PrintRun:
    """A print simulation: the result, the contact loss and the predicted print."""

    result: Result
    loss: Any
    predicted: Any
    stripes: Any
    static_force_n: np.ndarray
    speed_m_per_s: float
    info: dict[str, Any] = field(default_factory=dict)


FORMULATIONS = ("chain", "linearised")
"""``chain``: the rigid-body chains (:func:`~flexmbs.models.colour_unit.build_colour_unit`);
``linearised``: one constant-matrix superelement of the same chains with the nonlinear nip
(:func:`~flexmbs.models.colour_unit_linear.build_colour_unit_linear`, validated against the chain)."""


def print_run(params: ColourUnitParams, image: Any, speed_m_per_s: float, end_time_s: float,
              n_segments: int = 4, step_s: float = 1.0e-4, user_functions: str = "symbolic",
              formulation: str = "chain", roller_kind: str = "chain",
              roller_options: dict[str, Any] | None = None) -> PrintRun:
    """Simulate the colour unit printing ``image`` at ``speed_m_per_s`` and predict the print.

    The static preload is solved at the coverage of t = 0, then the dynamics run
    from that state (generalized-alpha, modified Newton; EXUDYN_NOTES-style
    settings with a sensible absolute tolerance). ``formulation``: one of
    :data:`FORMULATIONS` (``"linearised"`` is several times faster; same outputs).
    ``roller_kind`` / ``roller_options``: as :func:`unit_modes` (the modal rollers
    with the ``"chain"`` formulation only: it is the nonlinear FFRF model).
    """
    from flexmbs.app.bouncing import contact_loss, predicted_print, stripe_statistics
    from flexmbs.models.contact import nip_spring_positions_m
    from flexmbs.models.print_image import coverage_function
    from flexmbs.models.solver import solver_settings

    if not (speed_m_per_s > 0):
        raise ModelError(f"print speed {speed_m_per_s} m/s must be > 0")
    n_springs = int(round(float(params.unit["nip_spring_count"])))
    y_c, dy = nip_spring_positions_m(float(params.unit["print_width_m"]), n_springs)
    cov = coverage_function(image, speed_m_per_s, y_c, dy)
    if formulation == "chain":
        builder = build_colour_unit
    elif formulation == "linearised":
        from flexmbs.models.colour_unit_linear import build_colour_unit_linear as builder
    else:
        raise ModelError(f"formulation '{formulation}' is not allowed; allowed: {', '.join(FORMULATIONS)}")
    extra: dict[str, Any] = {}
    if roller_kind != "chain" or roller_options:
        if formulation != "chain":
            raise ModelError(f"formulation '{formulation}' is for rigid-body chains; use formulation 'chain' with "
                             f"roller kind '{roller_kind}'")
        extra = {"roller_kind": roller_kind, "roller_options": roller_options}
    model = builder(params.press, params.anilox, params.unit, n_segments=n_segments,
                    excitation=Excitation(kind="image", coverage=cov), user_functions=user_functions, **extra)
    c0 = np.asarray(cov(0.0), dtype=float)
    prepare(model, c0)
    f_static = nip_forces_now_n(model)
    # Sparse LU: faster than dense already at N = 4 and linear in N (bench/colour_unit.py: slope 0.71 vs 1.51).
    settings = solver_settings(step_s=step_s, newton_absolute_tolerance=1e-4, spectral_radius=0.9, linear_solver="sparse")
    res = simulate(model, Scenario("print", end_time_s, f"print at {speed_m_per_s * 60:g} m/min"), settings)
    t = res.signals["time_s"]
    cov_t = np.array([cov(tt) for tt in t])
    loss = contact_loss(t, res.signals["nip_force_n"], coverage=cov_t, static_force_n=f_static)
    pred = predicted_print(image, t, loss.in_contact, speed_m_per_s, y_c, dy)
    stats = stripe_statistics(pred, image)
    return PrintRun(res, loss, pred, stats, f_static, speed_m_per_s,
                    {"coverage_t": cov_t, "formulation": formulation, "roller_kind": roller_kind,
                     "roller_options": dict(roller_options or {})})


def seed_measured() -> dict[str, dict[str, Any]]:
    """Seed 000's measured frequencies (package data ``app/data/seed000_measured.toml``)."""
    import tomllib
    from importlib import resources

    text = (resources.files("flexmbs.app") / "data" / "seed000_measured.toml").read_text(encoding="utf-8")
    return tomllib.loads(text)["measured"]


def _pct(a: float | None, b: float | None) -> float | None:
    return None if a is None or b is None or not b else 100.0 * (a - b) / b


def modes_summary(params: ColourUnitParams, n_segments: int = 4) -> dict[str, Any]:
    """Free-free, installed and in-contact bending frequencies beside the Timoshenko reference and the seed.

    Returns
    -------
    dict
        JSON-serialisable; see the README ("flexmbs modes").
    """
    from flexmbs.models.roller_geometry import RollerGeometry
    from flexmbs.models.timoshenko_fe import roller_beam_modes

    seed = seed_measured()
    out: dict[str, Any] = {"n_segments": n_segments, "free": {}, "installed": {}, "contact": {}}
    factor = float(params.unit["bearing_stiffening_factor"])
    for r, p in (("press", params.press), ("anilox", params.anilox)):
        geo = RollerGeometry.from_params(p)
        free = unit_modes(params, "free", r, n_segments)
        ref = roller_beam_modes(geo, 2).frequencies_hz
        fx = free.bending("x")[:2]
        entry = {"chain_hz": [float(v) for v in fx], "timoshenko_hz": [float(v) for v in ref],
                 "chain_vs_timoshenko_pct": [_pct(a, b) for a, b in zip(fx, ref)]}
        if r == "press":
            entry["seed_hz"] = seed["press_free_hz"]["value"]
            entry["chain_vs_seed_pct"] = [_pct(a, b) for a, b in zip(fx, entry["seed_hz"])]
        out["free"][r] = entry
        inst = unit_modes(params, "installed", r, n_segments)
        k_x = float(params.unit[f"{r}_bearing_stiffness_x_n_per_m"]) * factor
        k_t = float(params.unit[f"{r}_bearing_tilt_stiffness_n_m_per_rad"]) * factor
        ref_i = roller_beam_modes(geo, 2, bearing_springs=(k_x, k_t)).frequencies_hz
        ix = inst.bending("x")[:3]
        iz = inst.bending("z")[:3]
        s_key = f"{r}_installed_hz"
        out["installed"][r] = {"chain_x_hz": [float(v) for v in ix], "chain_z_hz": [float(v) for v in iz],
                               "timoshenko_x_hz": [float(v) for v in ref_i],
                               "chain_vs_timoshenko_pct": [_pct(a, b) for a, b in zip(ix, ref_i)],
                               "seed_hz": seed[s_key]["value"], "chain_vs_seed_pct": _pct(float(ix[0]), seed[s_key]["value"][0])}
    con = unit_modes(params, "contact", "press", n_segments, n_modes=16)
    out["contact"] = {"modes_x": con.rows("x")[:4], "modes_z": con.rows("z")[:4], "seed_hz": seed["contact_hz"]["value"]}
    return out


def bearing_matrices(params: ColourUnitParams, roller: str, stiffening: bool = True) -> np.ndarray:
    """The 6x6 stiffness of one bearing of ``roller`` (global axes), as :func:`~flexmbs.models.bearings.add_bearing` builds it."""
    from flexmbs.models.bearings import bearing_stiffness_matrices

    u = params.unit
    k6, _ = bearing_stiffness_matrices(
        float(u[f"{roller}_bearing_stiffness_x_n_per_m"]), float(u[f"{roller}_bearing_stiffness_z_n_per_m"]),
        float(u[f"{roller}_bearing_tilt_stiffness_n_m_per_rad"]), float(u[f"{roller}_bearing_damping_x_n_s_per_m"]),
        float(u[f"{roller}_bearing_damping_z_n_s_per_m"]), float(u[f"{roller}_bearing_tilt_damping_n_m_s_per_rad"]),
        stiffening_factor=float(u["bearing_stiffening_factor"]) if stiffening else 1.0)
    return k6


def nip_tangent_stiffness_n_per_m(params: ColourUnitParams) -> list[tuple[float, float]]:
    """``(y, k)`` of each nip spring: its position and the law's slope at the infeed (full coverage), N/m.

    Exact for the default linear law (``a2 = a3 = 0``: ``k = a1 dy``); for a
    polynomial law the static deflection of the rollers, which changes the
    overlap slightly, is neglected.
    """
    from flexmbs.models.contact import nip_force_n, nip_spring_positions_m

    u = params.unit
    y_c, dy = nip_spring_positions_m(float(u["print_width_m"]), int(round(float(u["nip_spring_count"]))))
    d0, eps = float(u["nip_infeed_m"]), 1e-9
    law = (float(u["nip_a1_n_per_m2"]), float(u["nip_a2_n_per_m3"]), float(u["nip_a3_n_per_m4"]), 0.0)
    return [(float(y), float((nip_force_n(d0 + eps, 0.0, 1.0, share, *law) - nip_force_n(d0 - eps, 0.0, 1.0, share, *law))
                             / (2 * eps))) for y, share in zip(y_c, dy)]


def fe3d_unit_modes(params: ColourUnitParams, configuration: str, roller: str = "press", n_modes: int = 12,
                    roller_options: dict[str, Any] | None = None) -> ModeTable:
    """The full 3D FE reference of a configuration, classified like :func:`unit_modes`.

    The meshes are those of the modal rollers built with ``roller_options`` (same
    stations, same tetrahedra). ``free``: free-free; ``installed``: on the
    bearing springs (on the seats' weighted mean translation and rotation, as the
    multibody bearing acts on its marker); ``contact``: both rollers on their
    bearings coupled by the nip springs' tangent stiffness
    (:func:`nip_tangent_stiffness_n_per_m`,
    :func:`~flexmbs.models.roller_modal.fe_reference_unit_modes`). Mode shapes are the
    section means at the same sensor positions as the multibody model; the
    damping ratios are NaN (the reference is undamped).
    """
    from flexmbs.models.roller_modal import fe_reference_modes, fe_reference_unit_modes

    t0 = time.perf_counter()
    model = unit_model(params, configuration, roller, roller_kind="modal", roller_options=roller_options)
    rollers = model.handles["rollers"]
    names = list(rollers)
    meshes = [rollers[r].mesh for r in names]
    n_extra = 6 if configuration == "free" else 0
    if configuration == "contact":
        springs = [(y, y, k) for y, k in nip_tangent_stiffness_n_per_m(params)]
        fe = fe_reference_unit_modes(meshes, [[bearing_matrices(params, r)] * 2 for r in names], springs,
                                     n=n_modes + 8)
        freq, axes = fe.frequencies_hz, fe.axis_displacement
    else:
        bearings = None if configuration == "free" else [bearing_matrices(params, roller)] * 2
        one = fe_reference_modes(meshes[0], n_modes + 4, bearings)
        freq, axes = one.frequencies_hz, [one.axis_displacement]
        fe = one
    y_s = np.asarray(model.handles["sensor_y_m"], dtype=float)
    prof: dict[str, dict[str, np.ndarray]] = {}
    for r, mesh, axis in zip(names, meshes, axes):
        y_local = mesh.section_y_m
        prof[r] = {c: np.array([np.interp(y_s - float(rollers[r].origin_m[1]), y_local, axis[:, k, j])
                                for j in range(axis.shape[2])]).T for k, c in enumerate("xyz")}
    keep, direction, dominant, phase, symmetry = [], [], [], [], []
    for j in range(len(freq)):
        if freq[j] < EXCLUDE_BELOW_HZ:
            continue
        d, dom, ph, sym = classify_mode(*({r: prof[r][c][:, j] for r in names} for c in "xyz"))
        keep.append(j)
        direction.append(d)
        dominant.append(dom)
        phase.append(ph)
        symmetry.append(sym)
        if len(keep) >= n_modes:
            break
    idx = np.array(keep, dtype=int)
    return ModeTable(
        configuration, names, np.asarray(freq)[idx], np.full(idx.size, np.nan), direction, dominant, phase, symmetry,
        {r: prof[r]["x"][:, idx] for r in names}, {r: prof[r]["z"][:, idx] for r in names}, tuple(y_s),
        {"wall_time_s": time.perf_counter() - t0, "n_dof": int(fe.info["n_dof"]), "roller_kind": "fe3d",
         "n_excluded_rigid": n_extra, "roller_options": dict(roller_options or {})},
    )


def modes_summary_modal(params: ColourUnitParams, roller_options: dict[str, Any] | None = None) -> dict[str, Any]:
    """Installed bending frequencies of the modal (Craig-Bampton FFRF) rollers beside the 3D FE of the same
    mesh on the same bearing springs, the Timoshenko FE and the seed; and the in-contact modes.

    The 3D FE reference puts each bearing's 6x6 spring on the seat's weighted mean translation and rotation,
    as the multibody bearing acts on its marker.
    """
    from flexmbs.models.roller_geometry import RollerGeometry
    from flexmbs.models.timoshenko_fe import roller_beam_modes

    seed = seed_measured()
    out: dict[str, Any] = {"roller_kind": "modal", "installed": {}, "contact": {}}
    factor = float(params.unit["bearing_stiffening_factor"])
    for r, p in (("press", params.press), ("anilox", params.anilox)):
        sym = unit_modes(params, "installed", r, roller_kind="modal", roller_options=roller_options).bending("x")[:4]
        fe = fe3d_unit_modes(params, "installed", r, n_modes=10, roller_options=roller_options)
        fe_b = fe.bending("x")[:4]
        u = params.unit
        geo = RollerGeometry.from_params(p)
        k_x = float(u[f"{r}_bearing_stiffness_x_n_per_m"]) * factor
        k_t = float(u[f"{r}_bearing_tilt_stiffness_n_m_per_rad"]) * factor
        beam = roller_beam_modes(geo, 4, bearing_springs=(k_x, k_t)).frequencies_hz
        n = min(len(sym), len(fe_b))
        out["installed"][r] = {
            "modal_x_hz": [float(v) for v in sym], "fe3d_hz": [float(v) for v in fe_b],
            "modal_vs_fe3d_pct": [_pct(float(a), float(b)) for a, b in zip(sym[:n], fe_b[:n])],
            "timoshenko_x_hz": [float(v) for v in beam], "seed_hz": seed[f"{r}_installed_hz"]["value"],
            "fe3d_dof": int(fe.info["n_dof"]), "fe3d_solve_s": float(fe.info["wall_time_s"]),
        }
    con = unit_modes(params, "contact", "press", n_modes=16, roller_kind="modal", roller_options=roller_options)
    fe_con = fe3d_unit_modes(params, "contact", n_modes=16, roller_options=roller_options)
    out["contact"] = {"modes_x": con.rows("x")[:4], "fe3d_modes_x": fe_con.rows("x")[:4],
                      "fe3d_dof": int(fe_con.info["n_dof"]), "seed_hz": seed["contact_hz"]["value"]}
    return out

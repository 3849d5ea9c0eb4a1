"""Case functions for :mod:`flexmbs.app.sweep`: one model built and solved per call, in the worker.

Each function takes its case's parameters as keywords and returns a dict of
JSON-serialisable numbers. Colour-unit functions take parameter overrides with
the keys of :func:`flexmbs.models.colour_unit.load_colour_unit_params`
(``KEY`` for the colour-unit set, ``press.KEY`` / ``anilox.KEY`` for the rollers).
"""

from __future__ import annotations

from typing import Any

__all__ = ["bounce_case", "contact_modes_case", "arm_f1_case", "arm_rms_case"]


def _unit_overrides(kw: dict[str, Any], own: tuple[str, ...]) -> dict[str, Any]:
    return {k: v for k, v in kw.items() if k not in own}


_BOUNCE_OWN = ("speed_m_per_min", "revolutions", "n_segments", "step_s")


def bounce_case(speed_m_per_min: float, *, revolutions: float = 2.0, n_segments: int = 4, step_s: float = 1.0e-4,
                **params: Any) -> dict[str, Any]:
    """Print the default plate image at ``speed_m_per_min``: contact-loss share, margin and stripes.

    Parameters
    ----------
    speed_m_per_min
        Print speed.
    revolutions
        Plate revolutions simulated (default 2).
    n_segments
        Rigid bodies per roller (default 4).
    step_s
        Time step (default 1e-4 s).
    **params
        Parameter overrides (``nip_a1_n_per_m2=2e7``, ``press.KEY=...``).
    """
    from flexmbs.app.colour_unit import print_run
    from flexmbs.models.colour_unit import load_colour_unit_params
    from flexmbs.models.print_image import default_plate_image

    p = load_colour_unit_params(overrides=params or None)
    rep, width = float(p.unit["plate_repeat_m"]), float(p.unit["print_width_m"])
    image = default_plate_image(rep, width)
    v = float(speed_m_per_min) / 60.0
    run = print_run(p, image, v, float(revolutions) * rep / v, int(n_segments), float(step_s))
    st = run.stripes
    return {"loss_share": float(run.loss.loss_share_any), "margin_min": float(run.loss.margin_min),
            "stripe_count": int(st.stripe_count), "image_area_lost_share": float(st.image_area_lost_share),
            "widest_stripe_m": float(st.widest_stripe_m), "static_force_n": float(sum(run.static_force_n))}


def _check_bounce(kw: dict[str, Any]) -> None:
    from flexmbs.models.colour_unit import load_colour_unit_params

    load_colour_unit_params(overrides=_unit_overrides(kw, _BOUNCE_OWN) or None)


bounce_case.check_params = _check_bounce  # type: ignore[attr-defined]


_MODES_OWN = ("n_segments", "n_modes")


def contact_modes_case(*, n_segments: int = 4, n_modes: int = 16, **params: Any) -> dict[str, Any]:
    """In-contact modes along x (through the nip): all and the symmetric ones, Hz."""
    from flexmbs.app.colour_unit import unit_modes
    from flexmbs.models.colour_unit import load_colour_unit_params

    p = load_colour_unit_params(overrides=params or None)
    rows = unit_modes(p, "contact", "press", int(n_segments), n_modes=int(n_modes)).rows("x")
    return {"x_hz": [r["freq_hz"] for r in rows],
            "symmetric_x_hz": [r["freq_hz"] for r in rows if r["symmetry"] == "symmetric"],
            "plate_repeat_m": float(p.unit["plate_repeat_m"])}


def _check_modes(kw: dict[str, Any]) -> None:
    from flexmbs.models.colour_unit import load_colour_unit_params

    load_colour_unit_params(overrides=_unit_overrides(kw, _MODES_OWN) or None)


contact_modes_case.check_params = _check_modes  # type: ignore[attr-defined]


def _arm_params(params: Any, overrides: dict[str, Any] | None):
    from flexmbs.models.parameters import ParameterSet, load_parameter_set

    return params if isinstance(params, ParameterSet) else load_parameter_set(params, overrides or None)


def arm_f1_case(e_scale: float, *, params: Any = "arm_ti6al4v", overrides: dict[str, Any] | None = None,
                options: Any = None, n_modes: int = 2, interface: str = "craig_bampton") -> dict[str, Any]:
    """First elastic eigenfrequency of the arm (joints free) with Young's modulus scaled by ``e_scale``.

    ``params`` is a parameter-set name, file or :class:`~flexmbs.models.parameters.ParameterSet`.
    """
    from flexmbs.app.arm import arm_eigen
    from flexmbs.models.arm_common import ArmOptions

    pset = _arm_params(params, overrides)
    s = float(e_scale)
    p_s = pset.with_values(source=f"study: E x {s:g}", youngs_modulus_pa=float(pset["youngs_modulus_pa"]) * s)
    eig = arm_eigen(p_s, options or ArmOptions(), n_modes=int(n_modes), interface=interface)
    vals = [v for v in eig["arm_joints_free_hz"] if v > 1.0]
    return {"f1_hz": vals[0] if vals else None}


def arm_rms_case(density_scale: float, *, params: Any = "arm_ti6al4v", overrides: dict[str, Any] | None = None,
                 options: Any = None, settings: Any = None, end_time_s: float | None = None,
                 n_modes: int = 1) -> dict[str, Any]:
    """RMS of the elastic tip displacement u over [t1, t2] with the density scaled (geometry fixed)."""
    from flexmbs.app import metrics as mt
    from flexmbs.app.arm import simulate_arm_pair
    from flexmbs.models.arm_common import ArmOptions

    pset = _arm_params(params, overrides)
    s = float(density_scale)
    p_s = pset.with_values(source=f"study: density x {s:g}", density_kg_per_m3=float(pset["density_kg_per_m3"]) * s)
    t1, t2 = float(p_s["metric_window_start_s"]), float(p_s["metric_window_end_s"])
    t_end = float(end_time_s) if end_time_s is not None else max(t2, t1 + float(p_s["fft_window_s"])) + 0.5
    pair = simulate_arm_pair(p_s, n_modes=int(n_modes), options=options or ArmOptions(), settings=settings,
                             end_time_s=t_end)
    f = pair.flexible.signals
    return {"rms_u_m": mt.rms_in_window(f["time_s"], f["elastic_tip_displacement_m"], t1, t2)}

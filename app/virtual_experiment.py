"""Virtual experiment: synthetic "measured" FRFs with hidden true parameters, saved as UFF 58.

When no measurement exists, an impact-hammer test is imitated:

* the **truth** is a chosen model with chosen ("hidden") parameter values: the
  rigid-body chain at a finer discretisation (default N = 16; the same family
  as the identification model) or the stepped Timoshenko FE on damped bearing
  springs (:mod:`flexmbs.models.timoshenko_frf`; free and installed only);
* the **layout** is seed 000's: accelerometers at the model's 9 sensor positions
  along the press cylinder (nodes 1-9, centre 5) and the anilox roll
  (101-109), hammer at the press centre in +x (the drive point is node 5 +x);
* the **noise** (:class:`NoiseModel`, seeded) is that of an averaged H1 estimate:
  a multiplicative complex Gaussian error (force/sensor calibration scatter and
  leakage, ``relative``) plus an additive floor relative to the median
  magnitude of each FRF (sensor noise; it dominates at anti-resonances).

Everything written is labelled SYNTHETIC (UFF header dataset 151, id line 1 of
every FRF, the sidecar ``FILE.uff.json`` with the truth and noise settings).
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from flexmbs.app.measurements import MeasuredFRF, MeasurementSet, seed_layout, write_layout, write_uff
from flexmbs.models.colour_unit import ColourUnitParams

__all__ = ["NoiseModel", "DEFAULT_TRUTH", "ALL_TRUTH", "INFEED_TRUTH", "DEFAULT_INFEEDS_M", "TRUTH_MODELS", "synthesize",
           "synthesize_all", "write_virtual_experiment", "default_freq_hz", "infeed_name"]

TRUTH_MODELS = ("chain", "timoshenko")

DEFAULT_TRUTH: dict[str, dict[str, float]] = {
    "free": {"press.chain_damping_beta_s": 1.3e-5, "press.youngs_modulus_pa": 2.0e11},
    "installed": {"press_bearing_stiffness_x_n_per_m": 3.6e7, "press_bearing_damping_x_n_s_per_m": 3.1e3,
                  "press_bearing_stiffness_z_n_per_m": 4.4e7, "press_bearing_damping_z_n_s_per_m": 2.2e3},
    "contact": {"nip_a1_n_per_m2": 1.4e7, "bearing_stiffening_factor": 1.3},
}
"""Hidden true values per step (overrides of the packaged sets, ``press.KEY`` or a colour-unit KEY);
chosen away from the packaged values so that an identification has something to find."""

ALL_TRUTH: dict[str, float] = {k: v for step in DEFAULT_TRUTH.values() for k, v in step.items()}
"""One hidden truth for the whole unit (every configuration of a three-step virtual experiment)."""

INFEED_TRUTH: dict[str, float] = {"nip_a2_n_per_m3": 6.0e10, "nip_a3_n_per_m4": 1.0e15}
"""Hidden nonlinear contact-law terms for a virtual experiment at several infeeds (a tangent stiffness
a1 + 2 a2 d + 3 a3 d^2 that grows by about 40 % from 25 to 100 um)."""

DEFAULT_INFEEDS_M: tuple[float, ...] = (25.0e-6, 50.0e-6, 100.0e-6)
"""Infeeds of the contact measurements for a2, a3 (the nominal 50 um in the middle)."""


def infeed_name(infeed_m: float) -> str:
    """``contact_infeed_<X>um`` (the file stem; :func:`flexmbs.app.identify.measurement_infeed_m` reads it back)."""
    return f"contact_infeed_{1e6 * infeed_m:g}um"


@dataclass(frozen=True)
class NoiseModel:
    """Hammer-test-like noise of an averaged H1 FRF estimate.

    Parameters
    ----------
    relative
        Standard deviation of the multiplicative complex error (0.02 = 2 %).
    floor
        Additive complex noise, standard deviation relative to the median |H| of each FRF.
    seed
        Seed of the random generator (same seed, same noise).
    """

    relative: float = 0.02
    floor: float = 0.005
    seed: int = 0

    def apply(self, values: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        def cn(shape: tuple[int, ...]) -> np.ndarray:
            return (rng.standard_normal(shape) + 1j * rng.standard_normal(shape)) / np.sqrt(2.0)

        v = np.asarray(values, dtype=complex)
        if self.relative == 0 and self.floor == 0:
            return v.copy()
        scale = np.median(np.abs(v), axis=-1, keepdims=True)
        return v * (1.0 + self.relative * cn(v.shape)) + self.floor * scale * cn(v.shape)


def default_freq_hz(configuration: str) -> np.ndarray:
    """Measurement grid: 0.5 Hz steps (exact in the UFF's 6-digit abscissa) over the step's band."""
    lo, hi = {"free": (100.0, 500.0), "installed": (40.0, 300.0), "contact": (60.0, 300.0)}[configuration]
    return np.arange(lo, hi + 0.25, 0.5)


def _apply(params: ColourUnitParams, values: dict[str, float], source: str) -> ColourUnitParams:
    from flexmbs.app.identify import with_values

    return with_values(params, values, source)


def synthesize(params: ColourUnitParams, configuration: str = "installed", truth: dict[str, float] | None = None,
               truth_model: str = "chain", n_segments: int = 16, freq_hz: np.ndarray | None = None,
               noise: NoiseModel | None = None, direction: str | tuple[str, ...] | None = None,
               infeed_m: float | None = None) -> MeasurementSet:
    """Synthetic measured FRFs of one configuration (module docstring).

    Parameters
    ----------
    params
        Base parameters; ``truth`` (default :data:`DEFAULT_TRUTH`) replaces some.
    configuration
        ``free``, ``installed`` or ``contact``.
    truth_model
        ``chain`` (N = ``n_segments``) or ``timoshenko`` (free/installed, one plane).
    noise
        Default :class:`NoiseModel` (2 %, floor 0.5 %, seed 0); ``NoiseModel(0, 0)`` for noise-free.
    direction
        Hammer and sensor direction(s); default ``("x", "z")`` installed (the bearings are
        identified per direction), ``x`` otherwise. One drive point per direction.
    infeed_m
        Contact: the infeed of this test (``nip_infeed_m``, a known test condition, not hidden).
    """
    from flexmbs.app.colour_unit import CONFIGURATIONS, unit_model
    from flexmbs.models.base import ModelError

    if configuration not in CONFIGURATIONS:
        raise ModelError(f"configuration '{configuration}'; allowed: {', '.join(CONFIGURATIONS)}")
    if truth_model not in TRUTH_MODELS:
        raise ModelError(f"truth model '{truth_model}'; allowed: {', '.join(TRUTH_MODELS)}")
    if truth_model == "timoshenko" and configuration == "contact":
        raise ModelError("the Timoshenko truth covers one roller (free, installed); use truth_model='chain' in contact")
    t0 = time.perf_counter()
    truth = dict(DEFAULT_TRUTH[configuration] if truth is None else truth)
    noise = noise or NoiseModel()
    true_params = _apply(params, truth, "hidden truth of a virtual experiment")
    f = default_freq_hz(configuration) if freq_hz is None else np.asarray(freq_hz, dtype=float)
    sensor_y = unit_model(params, "installed", "press", 4).handles["sensor_y_m"]
    directions = (direction,) if isinstance(direction, str) else tuple(direction or (("x", "z") if configuration == "installed" else ("x",)))
    if configuration == "contact" and infeed_m is not None:
        if not (infeed_m >= 0):
            raise ModelError(f"infeed {infeed_m!r} m: must be >= 0")
        true_params = _apply(true_params, {"nip_infeed_m": float(infeed_m)}, "test condition of a virtual experiment")
    blocks, resp = [], []
    for dirn in directions:
        if truth_model == "chain":
            from flexmbs.app.identify import model_frf

            values, names = model_frf(true_params, configuration, n_segments, f, dirn)
            label_model = f"rigid-body chain N = {n_segments}"
        else:
            from flexmbs.models.roller_geometry import RollerGeometry
            from flexmbs.models.timoshenko_frf import roller_beam_frf

            u = true_params.unit
            springs = damp = None
            if configuration == "installed":
                fac = 1.0  # the stiffening is that under the nip preload (contact only), as in identify.model_frf
                springs = (float(u[f"press_bearing_stiffness_{dirn}_n_per_m"]) * fac,
                           float(u["press_bearing_tilt_stiffness_n_m_per_rad"]) * fac)
                damp = (float(u[f"press_bearing_damping_{dirn}_n_s_per_m"]), float(u["press_bearing_tilt_damping_n_m_s_per_rad"]))
            geo = RollerGeometry.from_params(true_params.press)
            values = roller_beam_frf(geo, f, 0.0, sensor_y, bearing_springs=springs, bearing_damping=damp or (0.0, 0.0),
                                     damping_beta_s=float(true_params.press["chain_damping_beta_s"]))
            names = [f"press_{i}_{dirn}" for i in range(len(sensor_y))]
            label_model = "stepped Timoshenko FE (200 elements)"
        blocks.append(values)
        resp.extend(names)
    values = np.concatenate(blocks, axis=0)
    rng = np.random.default_rng(noise.seed)
    noisy = noise.apply(values, rng)
    layout = seed_layout(sensor_y)  # triaxial accelerometers: the same layout file for every test
    by_sensor = {p.sensor: p for p in layout.points}
    frfs = []
    for name, v in zip(resp, noisy):
        p = by_sensor[name]
        drive = by_sensor[f"press_{len(sensor_y) // 2}_{name.rsplit('_', 1)[1]}"]
        frfs.append(MeasuredFRF(f, v, "accelerance", drive.node, drive.direction, p.node, p.direction,
                                f"{configuration} {name}"))
    drive = by_sensor[f"press_{len(sensor_y) // 2}_{directions[0]}"]
    meta = {
        "synthetic": True,
        "description": f"SYNTHETIC {configuration} hammer test, truth: {label_model}",
        "configuration": configuration,
        "truth_model": label_model,
        "truth": truth,
        "noise": asdict(noise),
        "drive_point": {"node": drive.node, "direction": drive.direction},
        "directions": list(directions),
        "wall_time_s": time.perf_counter() - t0,
    }
    if configuration == "contact":
        meta["infeed_m"] = float(true_params.unit["nip_infeed_m"])
    ms = MeasurementSet(frfs, meta, f"virtual experiment ({configuration}"
                        + (f", {infeed_name(float(infeed_m))}" if infeed_m is not None else "") + ")")
    ms.metadata["layout"] = layout
    return ms


def synthesize_all(params: ColourUnitParams, truth: dict[str, float] | None = None, truth_model: str = "chain",
                   n_segments: int = 16, noise: NoiseModel | None = None,
                   infeeds_m: tuple[float, ...] | None = None,
                   freq_hz: dict[str, np.ndarray] | None = None) -> dict[str, MeasurementSet]:
    """A three-step virtual experiment: one hidden truth for free, installed (x, z) and contact.

    ``truth`` default :data:`ALL_TRUTH` (plus :data:`INFEED_TRUTH` when ``infeeds_m`` is given).
    With ``infeeds_m`` the contact test is also made at each infeed (keys :func:`infeed_name`);
    ``"contact"`` is then the test at the middle infeed. The contact truth is always the
    chain (the Timoshenko truth covers one roller). Noise seeds: ``noise.seed + i`` per test.
    """
    noise = noise or NoiseModel()
    truth = dict(ALL_TRUTH if truth is None else truth)
    if infeeds_m and truth is not None:
        for k, v in INFEED_TRUTH.items():
            truth.setdefault(k, v)
    freq_hz = freq_hz or {}
    out: dict[str, MeasurementSet] = {}
    for i, cfg in enumerate(("free", "installed")):
        out[cfg] = synthesize(params, cfg, truth, truth_model, n_segments, freq_hz.get(cfg),
                              NoiseModel(noise.relative, noise.floor, noise.seed + i))
    if infeeds_m:
        infeeds = sorted(float(d) for d in infeeds_m)
        for j, d in enumerate(infeeds):
            out[infeed_name(d)] = synthesize(params, "contact", truth, "chain", n_segments, freq_hz.get("contact"),
                                             NoiseModel(noise.relative, noise.floor, noise.seed + 3 + j), infeed_m=d)
        out["contact"] = out[infeed_name(infeeds[len(infeeds) // 2])]
    else:
        out["contact"] = synthesize(params, "contact", truth, "chain", n_segments, freq_hz.get("contact"),
                                    NoiseModel(noise.relative, noise.floor, noise.seed + 2))
    return out


def write_virtual_experiment(out_dir: Path, sets: dict[str, MeasurementSet]) -> dict[str, str]:
    """Write each configuration's set as ``OUT/{configuration}.uff`` (+ sidecar) and the layout TOML."""
    out_dir = Path(out_dir)
    files: dict[str, str] = {}
    layout = None
    for cfg, ms in sets.items():
        meta = {k: v for k, v in ms.metadata.items() if k != "layout"}
        layout = ms.metadata.get("layout", layout)
        write_uff(out_dir / f"{cfg}.uff", ms.frfs, meta)
        files[cfg] = f"{cfg}.uff"
    if layout is not None:
        write_layout(out_dir / "layout.toml", layout)
        files["layout"] = "layout.toml"
    return files

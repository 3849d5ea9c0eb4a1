"""The ``flexmbs`` command line.

Commands: ``params`` (list parameters), ``arm`` (the rigid-vs-flexible arm
study), ``study NAME`` (any registered study), ``report`` (the default studies
into one HTML page), ``sweep`` (resumable parameter sweeps). Every user error ends in one line on stderr and exit
code 2; an output folder is only there when the command finished.
"""

from __future__ import annotations

import argparse
import os
import sys
from importlib.metadata import entry_points
from pathlib import Path
from typing import Sequence

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

__all__ = ["main", "CliError", "discover_studies", "DEFAULT_REPORT_STUDIES"]

DEFAULT_REPORT_STUDIES = ("arm_rigid_vs_flexible", "roller_modes", "colour_unit", "bouncing", "bounce_map", "identification", "dmbs_vs_cms")


class CliError(Exception):
    """A user error: printed as one line, exit code 2."""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line, exit 2
        print(f"{self.prog}: error: {message} (see {self.prog} --help)", file=sys.stderr)
        raise SystemExit(2)


def discover_studies() -> dict[str, object]:
    """Studies registered under the entry-point group ``flexmbs.studies``."""
    return {ep.name: ep for ep in entry_points(group="flexmbs.studies")}


def _load_study(name: str):
    studies = discover_studies()
    if name not in studies:
        import difflib

        close = difflib.get_close_matches(name, list(studies), n=3, cutoff=0.3)
        raise CliError(f"unknown study '{name}'; available: {', '.join(close or studies)}")
    return studies[name].load()  # type: ignore[attr-defined]


def _user_errors() -> tuple[type[BaseException], ...]:
    from flexmbs.app.outputs import OutputError
    from flexmbs.models.base import ModelError
    from flexmbs.models.parameters import ParameterError
    from flexmbs.models.solver import SolveError

    errors: list[type[BaseException]] = [CliError, ParameterError, ModelError, SolveError, OutputError]
    for mod, name in (("flexmbs.models.print_image", "PrintImageError"), ("flexmbs.app.linear", "LinearError"),
                      ("flexmbs.app.bouncing", "BouncingError"), ("flexmbs.models.beam_theory", "BeamTheoryError")):
        try:
            errors.append(getattr(__import__(mod, fromlist=[name]), name))
        except (ImportError, AttributeError):
            pass
    try:
        from flexmbs.app.metrics import MetricError

        errors.append(MetricError)
    except ImportError:
        pass
    return tuple(errors)


def _cmd_params(args: argparse.Namespace) -> int:
    from flexmbs.models.parameters import load_parameter_set, packaged_sets, parse_overrides

    pset = load_parameter_set(args.params, parse_overrides(args.set or []))
    print(f"# parameter set '{pset.name}' ({pset.origin}); packaged sets: {', '.join(packaged_sets())}")
    width = max(len(k) for k in pset.keys())
    print(f"{'key':<{width}}  {'value':>22}  {'unit':<10}  allowed        source")
    for key in pset.keys():
        p = pset.param(key)
        val = ", ".join(f"{v:g}" for v in p.value) if isinstance(p.value, tuple) else f"{p.value:g}"
        print(f"{key:<{width}}  {val:>22}  {p.unit:<10}  {p.check:<13}  {p.source}")
    return 0


def _run_study(name: str, out: Path, quick: bool, options: dict, what: str) -> object:
    from flexmbs.app.outputs import staged_output_dir

    module = _load_study(name)
    with staged_output_dir(out, what) as stage:
        result = module.run(stage, quick=quick, **options)
    return result


def _cmd_arm(args: argparse.Namespace) -> int:
    from flexmbs.app.progress import Progress
    from flexmbs.models.parameters import load_parameter_set, parse_overrides

    overrides = parse_overrides(args.set or [])
    load_parameter_set(args.params, overrides)  # fail before any work
    options = {"params": args.params, "overrides": overrides, "progress": Progress()}
    _run_study("arm_rigid_vs_flexible", Path(args.out), args.quick, options, "arm")
    print(f"wrote {Path(args.out).resolve()}")
    return 0


def _cmd_study(args: argparse.Namespace) -> int:
    from flexmbs.app.progress import Progress

    _run_study(args.name, Path(args.out), args.quick, {"progress": Progress()}, f"study {args.name}")
    print(f"wrote {Path(args.out).resolve()}")
    return 0


def _cmd_report(args: argparse.Namespace) -> int:
    from flexmbs.app.outputs import staged_output_dir
    from flexmbs.app.progress import Progress
    from flexmbs.app.report import ReportSection, write_report

    names = args.studies or list(DEFAULT_REPORT_STUDIES)
    modules = {n: _load_study(n) for n in names}
    with staged_output_dir(Path(args.out), "report") as stage:
        sections = []
        for name, module in modules.items():
            print(f"== study {name}", file=sys.stderr, flush=True)
            result = module.run(stage / name, quick=args.quick, progress=Progress())
            sections.append(ReportSection(getattr(module, "TITLE", name), name, result.report_items()))
        write_report(stage, sections)
    print(f"wrote {Path(args.out).resolve() / 'index.html'}")
    return 0


def _unit_params(args: argparse.Namespace):
    from flexmbs.models.colour_unit import load_colour_unit_params
    from flexmbs.models.parameters import parse_overrides

    if args.roller not in ("chain", "modal"):
        raise CliError(f"--roller {args.roller}: allowed: chain, modal")
    if args.roller != "modal" and (args.modes is not None or args.mode_kind is not None):
        raise CliError("--modes / --mode-kind: only with --roller modal")
    if args.modes is not None and args.modes < 1:
        raise CliError(f"--modes {args.modes}: must be >= 1")
    if args.n_segments < 1:
        raise CliError(f"--n-segments {args.n_segments}: must be >= 1")
    return load_colour_unit_params(args.press, args.anilox, args.params, parse_overrides(args.set or []))


def _roller_kw(args: argparse.Namespace) -> dict:
    """``roller_kind`` and ``roller_options`` for the app functions from --roller, --modes, --mode-kind."""
    if args.roller != "modal":
        return {}
    options = {k: v for k, v in (("n_modes", args.modes), ("mode_kind", args.mode_kind)) if v is not None}
    return {"roller_kind": "modal", "roller_options": options}


def _fe_quiet(args: argparse.Namespace):
    """Exudyn's FE helpers print progress on stdout: send it to stderr for modal rollers (stdout stays JSON)."""
    import contextlib

    return contextlib.redirect_stdout(sys.stderr) if args.roller == "modal" else contextlib.nullcontext()


def _emit(args: argparse.Namespace, payload: dict, name: str, extra_files: dict | None = None) -> None:
    """Print JSON (--json) or a short text; write OUT/name.json (+ extra files) when --out is given."""
    import json

    from flexmbs.app.outputs import staged_output_dir

    text = json.dumps(payload, indent=2, default=_json_default)
    if args.json:
        print(text)
    if args.out:
        with staged_output_dir(Path(args.out), name) as stage:
            (stage / f"{name}.json").write_text(text)
            for fname, writer in (extra_files or {}).items():
                writer(stage / fname)
        print(f"wrote {Path(args.out).resolve()}", file=sys.stderr)


def _json_default(o):
    import numpy as np

    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    return str(o)


def _cmd_modes(args: argparse.Namespace) -> int:
    from flexmbs.app.colour_unit import modes_summary

    params = _unit_params(args)
    if args.roller == "modal":
        from flexmbs.app.colour_unit import modes_summary_modal

        with _fe_quiet(args):
            summary = modes_summary_modal(params, _roller_kw(args)["roller_options"])
        if not args.json:
            print("colour unit modes, modal (Craig-Bampton FFRF) rollers (Hz; 3D FE of the same mesh on the same bearing springs)")
            for r in ("press", "anilox"):
                e = summary["installed"][r]
                print(f"  installed {r:<7} modal x {', '.join(f'{v:.1f}' for v in e['modal_x_hz'][:3])}   3D FE "
                      f"{', '.join(f'{v:.1f}' for v in e['fe3d_hz'][:3])}   Timoshenko {e['timoshenko_x_hz'][0]:.1f}   seed {e['seed_hz'][0]:g}")
            print("  in contact, x: " + ", ".join(f"{m['freq_hz']:.1f} ({m['phase']}, {m['symmetry']})" for m in summary["contact"]["modes_x"]))
            print("  in contact, x, 3D FE: " + ", ".join(f"{m['freq_hz']:.1f} ({m['phase']}, {m['symmetry']})"
                                                         for m in summary["contact"]["fe3d_modes_x"]))
        _emit(args, summary, "modes")
        return 0
    summary = modes_summary(params, args.n_segments)
    if not args.json:
        f = summary["free"]
        print(f"colour unit modes, rigid-body chain N = {args.n_segments} (Hz; seed 000 measured; Timoshenko FE reference)")
        for r in ("press", "anilox"):
            e = f[r]
            seed = f" seed {'/'.join(f'{v:g}' for v in e['seed_hz'])}" if "seed_hz" in e else ""
            print(f"  free-free {r:<7} chain {e['chain_hz'][0]:7.1f} {e['chain_hz'][1]:7.1f}   Timoshenko "
                  f"{e['timoshenko_hz'][0]:7.1f} {e['timoshenko_hz'][1]:7.1f}  {seed}")
        for r in ("press", "anilox"):
            e = summary["installed"][r]
            print(f"  installed {r:<7} chain x {e['chain_x_hz'][0]:7.1f} {e['chain_x_hz'][1]:7.1f}   Timoshenko "
                  f"{e['timoshenko_x_hz'][0]:7.1f} {e['timoshenko_x_hz'][1]:7.1f}   seed {e['seed_hz'][0]:g}")
        print("  in contact, x: " + ", ".join(f"{m['freq_hz']:.1f} ({m['phase']}, {m['symmetry']})" for m in summary["contact"]["modes_x"])
              + f"   seed {summary['contact']['seed_hz'][0]:g}")
    _emit(args, summary, "modes")
    return 0


def _cmd_frf(args: argparse.Namespace) -> int:
    import numpy as np

    from flexmbs.app.colour_unit import unit_frf
    from flexmbs.app.linear import frf_peaks

    params = _unit_params(args)
    if not (0 < args.f_min_hz < args.f_max_hz):
        raise CliError(f"--f-min-hz {args.f_min_hz} / --f-max-hz {args.f_max_hz}: need 0 < f_min < f_max")
    freq = np.linspace(args.f_min_hz, args.f_max_hz, args.n_freq)
    with _fe_quiet(args):
        res, names = unit_frf(params, args.configuration, args.roller_name, args.n_segments, freq, args.direction,
                              **_roller_kw(args))
    drive = names.index(f"{args.roller_name if args.configuration != 'contact' else 'press'}_{len(names) // (2 if args.configuration == 'contact' else 1) // 2}_{args.direction}")
    pk = frf_peaks(res, n=4, output=drive)
    payload = {"configuration": args.configuration, "input": f"{args.roller_name} centre, {args.direction}",
               "roller": args.roller, **({"roller_options": _roller_kw(args)["roller_options"]} if args.roller == "modal" else {}),
               "kind": res.kind, "unit": res.unit, "outputs": names, "drive_point_output": names[drive],
               "drive_point_peaks_hz": pk.freq_hz, "drive_point_peak_magnitudes": pk.magnitude,
               "freq_hz": res.freq_hz, "magnitude": res.magnitude, "phase_rad": res.phase_rad}
    if not args.json:
        print(f"{res.kind} [{res.unit}] {args.configuration}, drive point {names[drive]}: peaks "
              + ", ".join(f"{f:.1f} Hz ({m:.3g})" for f, m in zip(pk.freq_hz, pk.magnitude)))

    def _csv(path):
        cols = ["freq_hz"] + [f"{n}_{p}" for n in names for p in ("mag", "phase_rad")]
        rows = [",".join(cols)]
        for k, fk in enumerate(res.freq_hz):
            vals = [f"{fk:.6g}"] + [f"{v:.6g}" for i in range(len(names)) for v in (res.magnitude[i, k], res.phase_rad[i, k])]
            rows.append(",".join(vals))
        path.write_text("\n".join(rows) + "\n")

    _emit(args, {k: v for k, v in payload.items() if k not in ("magnitude", "phase_rad", "freq_hz")} | {"csv": "frf.csv"},
          "frf", {"frf.csv": _csv})
    return 0


def _cmd_print(args: argparse.Namespace) -> int:
    from flexmbs.app.colour_unit import print_run
    from flexmbs.models.print_image import default_plate_image, load_plate_image, speed_m_per_s_from_m_min

    params = _unit_params(args)
    v = speed_m_per_s_from_m_min(args.speed_m_min)
    rep, width = float(params.unit["plate_repeat_m"]), float(params.unit["print_width_m"])
    image = load_plate_image(args.image, rep, width) if args.image else default_plate_image(rep, width)
    if not (args.revolutions > 0):
        raise CliError(f"--revolutions {args.revolutions}: must be > 0")
    end = args.revolutions * rep / v
    if args.roller == "modal" and args.formulation != "chain":
        raise CliError(f"--formulation {args.formulation}: the linearised formulation is of the rigid-body chains; "
                       "use --formulation chain with --roller modal")
    with _fe_quiet(args):
        run = print_run(params, image, v, end, args.n_segments, args.step_s, formulation=args.formulation,
                        **_roller_kw(args))
    st = run.stripes
    payload = {"speed_m_per_min": args.speed_m_min, "end_time_s": end, "revolutions": args.revolutions,
               "contact_loss_share": run.loss.loss_share_any, "contact_loss_share_per_spring": run.loss.loss_share,
               "margin_min": run.loss.margin_min, "static_force_n": run.static_force_n,
               "min_force_n": run.loss.min_force_n,
               "stripes": {"image_area_lost_share": st.image_area_lost_share, "stripe_count": st.stripe_count,
                           "widest_stripe_m": st.widest_stripe_m, "stripes_s_m": st.stripes_s_m},
               "wall_time_s": run.result.provenance.get("wall_time_s"), "image": image.source,
               "roller": args.roller, "formulation": args.formulation,
               **({"roller_options": _roller_kw(args)["roller_options"]} if args.roller == "modal" else {})}
    if not args.json:
        print(f"print at {args.speed_m_min:g} m/min, {args.revolutions:g} revolutions: contact lost "
              f"{100 * run.loss.loss_share_any:.2f} % of the time, margin {run.loss.margin_min:.2f}, "
              f"{st.stripe_count} stripes, {100 * st.image_area_lost_share:.2f} % of image area lost")

    def _png(path):
        from flexmbs.app.plots import plot_plate_and_print, save_figure

        pred = run.predicted
        fig = plot_plate_and_print(pred.plate_coverage, pred.print_coverage, pred.repeat_m, pred.width_m, pred.ds_m,
                                   pred.s_start_m, lost_mask=pred.lost_mask, stripes_s_m=run.stripes.stripes_s_m,
                                   title=f"{args.speed_m_min:g} m/min: {run.stripes.stripe_count} stripes")
        save_figure(fig, path.parent, path.stem)

    def _forces(path):
        import numpy as np

        t = run.result.signals["time_s"]
        f = run.result.signals["nip_force_n"]
        np.savetxt(path, np.column_stack([t, f]), delimiter=",", header="time_s," + ",".join(f"nip_force_{i}_n" for i in range(f.shape[1])), comments="")

    _emit(args, payload, "print", {"predicted_print.png": _png, "nip_forces.csv": _forces})
    return 0


def _cmd_sweep(args: argparse.Namespace) -> int:
    """``flexmbs sweep STUDY --grid KEY=START:STOP:N ... --out DIR``: resumable, one file per case."""
    from flexmbs.app.sweep import (SweepDefinition, SweepError, SweepInterrupted, parse_grid_spec, parse_range_spec,
                                   run_sweep, sweep_function_name)
    from flexmbs.models.parameters import parse_overrides

    try:
        function = sweep_function_name(args.study)
        if args.lhs is not None and args.grid:
            raise SweepError("--grid and --lhs: give either a grid or a Latin hypercube (--lhs N with --range)")
        if args.lhs is None and args.range:
            raise SweepError("--range belongs to --lhs N (a Latin hypercube); a grid takes --grid")
        if args.lhs is None and not args.grid:
            raise SweepError("--grid: give at least one KEY=START:STOP:N (or KEY=V1,V2,...), or --lhs N with --range")
        if args.lhs is not None and (args.lhs < 1 or not args.range):
            raise SweepError(f"--lhs {args.lhs}: needs N >= 1 and at least one --range KEY=LOWER:UPPER[:log]")
        bounds: dict[str, tuple[float, float]] = {}
        log_keys: list[str] = []
        for spec in args.range or []:
            key, rng, log = parse_range_spec(spec)
            if key in bounds:
                raise SweepError(f"--range {key}: given twice")
            bounds[key] = rng
            if log:
                log_keys.append(key)
        axes: dict[str, list[float]] = {}
        for spec in args.grid or []:
            key, values = parse_grid_spec(spec)
            if key in axes:
                raise SweepError(f"--grid {key}: given twice")
            axes[key] = values
        fixed: dict[str, object] = {}
        for key, raw in parse_overrides(args.set or []).items():
            try:
                fixed[key] = float(raw)
            except ValueError:
                fixed[key] = raw
        if args.workers is not None and args.workers < 1:
            raise SweepError(f"--workers {args.workers}: must be >= 1")
        if args.scheduler and args.workers:
            raise SweepError("--workers does not apply to --scheduler (the scheduler's workers are used)")
        executor = args.scheduler or ("dask-local" if args.local_cluster else "process")
        if args.lhs is not None:
            definition = SweepDefinition.latin_hypercube(function, bounds, args.lhs, seed=args.seed, log=log_keys,
                                                         fixed=fixed, name=args.study)
        else:
            definition = SweepDefinition.grid(function, axes, fixed, name=args.study)
        res = run_sweep(definition, Path(args.out), executor=executor, workers=args.workers,
                        retry_failed=args.retry_failed)
    except SweepError as err:
        raise CliError(str(err)) from None
    except SweepInterrupted as err:
        print(f"flexmbs: {err}", file=sys.stderr)
        return 1
    print(f"wrote {res.table_path} ({res.n_ok} done, {res.n_failed} failed; {res.n_evaluated} computed now, "
          f"{res.n_skipped} from an earlier run)")
    if res.n_failed:
        print(f"flexmbs: {res.n_failed} case(s) failed (error column of results.csv); --retry-failed runs them again",
              file=sys.stderr)
        return 1
    return 0


# --- identification: synth and identify ---------------------------------------------------------


def _cmd_synth(args: argparse.Namespace) -> int:
    import json

    from flexmbs.app.measurements import MeasurementError
    from flexmbs.app.outputs import staged_output_dir
    from flexmbs.app.virtual_experiment import (ALL_TRUTH, DEFAULT_INFEEDS_M, DEFAULT_TRUTH, INFEED_TRUTH, NoiseModel,
                                                synthesize, synthesize_all, write_virtual_experiment)
    from flexmbs.models.colour_unit import load_colour_unit_params
    from flexmbs.models.parameters import parse_overrides

    params = load_colour_unit_params(args.press, args.anilox, args.params)
    try:
        truth_over = {k: float(v) for k, v in parse_overrides(args.truth or []).items()}
    except ValueError:
        raise CliError(f"--truth {args.truth}: values must be numbers") from None
    infeeds: tuple[float, ...] = ()
    if args.step == "all":
        if args.infeeds_um is None:
            infeeds = DEFAULT_INFEEDS_M
        elif args.infeeds_um.strip().lower() != "none":
            try:
                infeeds = tuple(float(v) * 1e-6 for v in args.infeeds_um.split(",") if v.strip())
            except ValueError:
                raise CliError(f"--infeeds-um {args.infeeds_um}: expected comma-separated numbers (um) or 'none'") from None
            if len(infeeds) < 2 or len(set(infeeds)) != len(infeeds) or min(infeeds) <= 0:
                raise CliError(f"--infeeds-um {args.infeeds_um}: need >= 2 different infeeds > 0")
        allowed = dict(ALL_TRUTH) | (INFEED_TRUTH if infeeds else {})
        stray = [k for k in truth_over if k not in allowed]
        if stray:
            raise CliError(f"--truth {stray[0]}: with --step all only the steps' parameters ({', '.join(allowed)})")
    elif args.infeeds_um is not None:
        raise CliError("--infeeds-um: only with --step all")
    if not (args.noise >= 0 and args.noise_floor >= 0):
        raise CliError("--noise and --noise-floor must be >= 0")
    try:
        noise = NoiseModel(args.noise, args.noise_floor, args.seed)
        if args.step == "all":
            truth = dict(ALL_TRUTH) | (dict(INFEED_TRUTH) if infeeds else {}) | truth_over
            sets = synthesize_all(params, truth, args.truth_model, args.n_segments, noise, infeeds or None)
        else:
            truth = dict(DEFAULT_TRUTH[args.step]) | truth_over
            sets = {args.step: synthesize(params, args.step, truth, args.truth_model if args.step != "contact" else "chain",
                                          args.n_segments, noise=noise)}
    except (MeasurementError, ValueError) as err:
        raise CliError(str(err)) from None
    with staged_output_dir(Path(args.out), "synth") as stage:
        files = write_virtual_experiment(stage, sets)
        summary = {s: {k: v for k, v in ms.metadata.items() if k != "layout"} for s, ms in sets.items()}
        (stage / "synth.json").write_text(json.dumps({"files": files, "sets": summary}, indent=2, default=_json_default))
    for s, ms in sets.items():
        print(f"SYNTHETIC {s}: {len(ms.frfs)} FRFs, truth {ms.metadata['truth_model']}: "
              + ", ".join(f"{k} = {v:g}" for k, v in ms.metadata["truth"].items()))
    print(f"wrote {Path(args.out).resolve()}")
    return 0


def _read_procedure_measurements(folder: Path, kw: dict) -> dict:
    """``free.uff``, ``installed.uff``, ``contact.uff`` and ``contact_infeed_<X>um.uff`` of a folder (``flexmbs synth --step all``)."""
    from flexmbs.app.measurements import read_measurements

    found: dict = {}
    for cfg in ("free", "installed", "contact"):
        for ext in (".uff", ".unv"):
            if (folder / f"{cfg}{ext}").is_file():
                found[cfg] = read_measurements(folder / f"{cfg}{ext}", **kw)
                break
    infeeds = sorted(p for p in folder.iterdir() if p.suffix.lower() in (".uff", ".unv") and p.stem.startswith("contact_infeed_"))
    if infeeds:
        found["contact_infeeds"] = [read_measurements(p, **kw) for p in infeeds]
    if not found:
        raise CliError(f"--measured {folder}: no free.uff, installed.uff, contact.uff or contact_infeed_<X>um.uff in it")
    return found


def _plot_drive(result, out: Path, name: str, synthetic: bool) -> None:
    from flexmbs.app.plots import plot_frf_overlay, save_figure

    d = result.drive_frf
    curves = {"measured" + (" (SYNTHETIC)" if synthetic else ""): d["measured"], "fitted": d["fitted"]}
    fig = plot_frf_overlay(d["freq_hz"], curves, title=f"{name}: drive point {result.info['drive_sensor']}")
    save_figure(fig, out, f"frf_overlay_{name}")


def _print_rows(rows) -> None:
    for row in rows:
        true = "" if row["true"] is None else f"  true {row['true']:.6g}  error {row['error_pct']:+.3f} %"
        step = f"{row['step']:<16} " if "step" in row else ""
        print(f"  {step}{row['parameter']:<40} {row['identified']:.6g}{true}")


def _cmd_identify_all(args: argparse.Namespace, params, kw: dict) -> int:
    import json

    from flexmbs.app.identify import IdentifyError, identify_all, write_procedure
    from flexmbs.app.measurements import MeasurementError, read_layout, read_measurements
    from flexmbs.app.outputs import MARKER

    if args.fit or args.f_min_hz is not None or args.f_max_hz is not None:
        raise CliError("--step all uses each step's parameters and band; --fit, --f-min-hz, --f-max-hz are for one step")
    src = Path(args.measured)
    out = Path(args.out)
    try:
        if src.is_dir():
            measured = _read_procedure_measurements(src, kw)
            layout_path = args.layout or (src / "layout.toml" if (src / "layout.toml").is_file() else None)
        else:
            ms = read_measurements(src, **kw)
            cfg = ms.metadata.get("configuration")
            if cfg not in ("free", "installed", "contact"):
                raise CliError(f"--measured {src}: --step all needs a folder with free.uff, installed.uff, contact.uff "
                               "(and contact_infeed_<X>um.uff), or a file whose sidecar names its configuration")
            measured = {cfg: ms}
            layout_path = args.layout
        layout = read_layout(layout_path) if layout_path else None
        if out.exists() and not out.is_dir():
            raise CliError(f"--out {out}: exists and is not a directory")
        proc = out / "procedure.json"
        config = {"command": "identify --step all", "measured": str(src.resolve()), "seed": args.seed,
                  "population": args.population, "generations": args.generations, "n_segments": args.n_segments,
                  "weights": [args.w_mag, args.w_phase], "params": params.to_dict()}
        if proc.exists():
            if json.loads(proc.read_text(encoding="utf-8")) != json.loads(json.dumps(config, default=str)):
                raise CliError(f"--out {out}: holds another identification (procedure.json differs); choose another folder")
        elif out.exists() and any(out.iterdir()):
            raise CliError(f"--out {out}: not empty and not an identification run folder; choose another")
        out.mkdir(parents=True, exist_ok=True)
        (out / MARKER).unlink(missing_ok=True)
        proc.write_text(json.dumps(config, indent=2, default=str))
        result = identify_all(measured, params, out, seed=args.seed, population=args.population,
                              generations=args.generations, n_segments=args.n_segments, layout=layout,
                              weights=(args.w_mag, args.w_phase), workers=args.workers,
                              callback=lambda s, g, f: print(f"  {s} generation {g}: best objective {f:.4g}",
                                                              file=sys.stderr, flush=True))
    except (MeasurementError, IdentifyError) as err:
        raise CliError(str(err)) from None
    write_procedure(result, out)
    synthetic = any(getattr(m, "synthetic", False) for m in measured.values() if not isinstance(m, list))
    for s, res in list(result.steps.items()) + [(f"hypothesis_{h}", r) for h, r in result.hypotheses.items()]:
        _plot_drive(res, out, s, synthetic)
    (out / MARKER).write_text('{"command": "identify --step all"}')
    print(f"{result.run_id}: {len(result.steps)} steps chained ({' -> '.join(result.steps)}), "
          f"{result.wall_time_s['total']:.1f} s")
    for s, res in result.steps.items():
        print(f"  {s:<16} {res.run_id}: objective {res.objective:.3g}, {res.n_evaluations} evaluations, "
              f"{res.wall_time_s['total']:.1f} s")
    for s, why in result.skipped.items():
        print(f"  {s:<16} skipped: {why}")
    _print_rows(result.recovered_vs_true())
    if result.hypotheses:
        print("  coupled-mode hypotheses (contact data, a1 fitted, bearing stiffening held):")
        for row in result.hypothesis_table():
            print(f"    {row['hypothesis']:<9} stiffening {row['bearing_stiffening_factor']:.3g}  a1 {row['nip_a1_n_per_m2']:.4g} N/m^2  "
                  f"objective {row['objective']:.4g}")
        print(f"  better hypothesis: {result.better_hypothesis}")
    print(f"wrote {out.resolve()}")
    return 0


def _cmd_identify(args: argparse.Namespace) -> int:
    from flexmbs.app.identify import IdentifyError, identify_step, parse_fit, write_identification
    from flexmbs.app.measurements import MeasurementError, read_layout, read_measurements
    from flexmbs.app.outputs import MARKER
    from flexmbs.models.colour_unit import load_colour_unit_params
    from flexmbs.models.parameters import parse_overrides

    params = load_colour_unit_params(args.press, args.anilox, args.params, parse_overrides(args.set or []))
    kw = {"kind": args.kind, "assume_si": args.assume_si} if not str(args.measured).lower().endswith(".csv") else {}
    if args.step == "all":
        return _cmd_identify_all(args, params, kw)
    if args.step == "contact_infeeds":
        raise CliError("--step contact_infeeds runs as part of --step all (a folder with contact_infeed_<X>um.uff files)")
    try:
        measured = read_measurements(args.measured, **kw)
        layout = read_layout(args.layout) if args.layout else None
        fit = parse_fit(args.fit, params) if args.fit else None
        band = None
        if args.f_min_hz is not None or args.f_max_hz is not None:
            from flexmbs.app.identify import STEPS

            lo, hi = STEPS[args.step].band_hz
            band = (args.f_min_hz if args.f_min_hz is not None else lo, args.f_max_hz if args.f_max_hz is not None else hi)
        out = Path(args.out)
        if out.exists() and not out.is_dir():
            raise CliError(f"--out {out}: exists and is not a directory")
        result = identify_step(measured, args.step, params, out, seed=args.seed, population=args.population,
                               generations=args.generations, fit=fit, band_hz=band, weights=(args.w_mag, args.w_phase),
                               n_segments=args.n_segments, layout=layout, polish=not args.no_polish, workers=args.workers,
                               callback=lambda g, f: print(f"  generation {g}: best objective {f:.4g}", file=sys.stderr, flush=True))
    except (MeasurementError, IdentifyError) as err:
        raise CliError(str(err)) from None
    write_identification(result, out)
    _plot_drive(result, out, args.step, measured.synthetic)
    (out / MARKER).write_text('{"command": "identify"}')
    print(f"{result.run_id}: objective {result.objective:.3g} after {result.n_evaluations} evaluations "
          f"({result.wall_time_s['total']:.1f} s, {1e3 * result.wall_time_s['per_evaluation']:.1f} ms per evaluation)")
    _print_rows(result.recovered_vs_true())
    print(f"wrote {out.resolve()}")
    return 0


def _add_unit_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--roller", default="chain",
                   help="roller model: chain (rigid-body chain, default) or modal (FFRF body of Craig-Bampton modes "
                        "from a netgen mesh; the first build meshes and caches, about 15 s)")
    p.add_argument("--modes", type=int, default=None, help="modal roller: retained modes (default 8)")
    p.add_argument("--mode-kind", choices=["craig_bampton", "free"], default=None,
                   help="modal roller: Craig-Bampton with the bearing seats as boundaries (default) or free-free modes")
    p.add_argument("--press", default="roller_press_cylinder", help="press cylinder set or TOML file")
    p.add_argument("--anilox", default="roller_anilox", help="anilox roll set or TOML file")
    p.add_argument("--params", default="colour_unit", help="colour unit set (bearings, nip, print) or TOML file")
    p.add_argument("--set", action="append", metavar="KEY=VALUE",
                   help="override: press.KEY, anilox.KEY or a colour-unit KEY (repeatable)")
    p.add_argument("--n-segments", type=int, default=4, help="rigid body segments per roller body (default 4)")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.add_argument("--out", help="write the result files into this folder")


def build_parser() -> argparse.ArgumentParser:
    """The argument parser (for --help and tests)."""
    p = _Parser(prog="flexmbs", description="Exudyn-based flexible multibody studies (colour units, lightweight arms).")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)

    pp = sub.add_parser("params", help="list every valid parameter key with unit, default and source")
    pp.add_argument("--params", default="arm_ti6al4v", help="packaged set name or TOML file (default: arm_ti6al4v)")
    pp.add_argument("--set", action="append", metavar="KEY=VALUE", help="override a value (repeatable)")
    pp.set_defaults(func=_cmd_params)

    pa = sub.add_parser("arm", help="two-link arm, rigid vs flexible (seed 001): metrics, eigenfrequencies, claims, figures")
    pa.add_argument("--quick", action="store_true", help="reduced sweeps and convergence checks (under two minutes)")
    pa.add_argument("--params", default="arm_ti6al4v", help="packaged set name or TOML file (default: arm_ti6al4v)")
    pa.add_argument("--set", action="append", metavar="KEY=VALUE", help="override a parameter value (repeatable)")
    pa.add_argument("--out", required=True, help="output folder (written only when the run finishes)")
    pa.set_defaults(func=_cmd_arm)

    ps = sub.add_parser("study", help="run one registered study")
    ps.add_argument("name", help="study name (entry point group flexmbs.studies)")
    ps.add_argument("--quick", action="store_true", help="quick mode")
    ps.add_argument("--out", required=True, help="output folder")
    ps.set_defaults(func=_cmd_study)

    pm = sub.add_parser("modes", help="colour unit: free-free, installed and in-contact modes beside Timoshenko and the seed")
    _add_unit_options(pm)
    pm.set_defaults(func=_cmd_modes)

    pf = sub.add_parser("frf", help="colour unit: drive-point and transfer FRFs (accelerance) from M, K, D")
    _add_unit_options(pf)
    pf.add_argument("--configuration", choices=["free", "installed", "contact"], default="contact", help="default contact")
    pf.add_argument("--roller-name", choices=["press", "anilox"], default="press", help="excited roller (free/installed)")
    pf.add_argument("--direction", choices=["x", "z"], default="x", help="force and response direction (default x)")
    pf.add_argument("--f-min-hz", type=float, default=20.0)
    pf.add_argument("--f-max-hz", type=float, default=400.0)
    pf.add_argument("--n-freq", type=int, default=1901)
    pf.set_defaults(func=_cmd_frf)

    pq = sub.add_parser("print", help="colour unit: simulate printing an image at a speed; nip forces, bounce, predicted print")
    _add_unit_options(pq)
    pq.add_argument("--speed-m-min", type=float, default=700.0, help="print speed [m/min] (default 700)")
    pq.add_argument("--image", help="plate image PNG (dark = image); default: the shipped plate image")
    pq.add_argument("--revolutions", type=float, default=2.0, help="plate revolutions to simulate (default 2)")
    pq.add_argument("--step-s", type=float, default=1.0e-4, help="time step [s] (default 1e-4)")
    pq.add_argument("--formulation", choices=["chain", "linearised"], default="chain",
                    help="chain (default) or linearised: the chain's M, K, D about the reference with the nip as "
                         "coordinate springs (validated to 1e-6 against the chain, about 7x faster)")
    pq.set_defaults(func=_cmd_print)

    pw = sub.add_parser("sweep", help="parameter sweep of a case function, resumable (local pool or Dask)")
    pw.add_argument("study", help="bounce, contact_modes, arm_f1, arm_rms, or module:function")
    pw.add_argument("--grid", action="append", metavar="KEY=START:STOP:N",
                    help="a grid axis (repeatable): START:STOP:N, START:STOP:N:log or V1,V2,...")
    pw.add_argument("--lhs", type=int, metavar="N", help="N cases of a seeded Latin hypercube over the --range bounds")
    pw.add_argument("--range", action="append", metavar="KEY=LOWER:UPPER[:log]",
                    help="a Latin-hypercube dimension (with --lhs; repeatable)")
    pw.add_argument("--seed", type=int, default=0, help="seed of the Latin hypercube (default 0)")
    pw.add_argument("--set", action="append", metavar="KEY=VALUE", help="a fixed argument of every case (repeatable)")
    where = pw.add_mutually_exclusive_group()
    where.add_argument("--scheduler", metavar="ADDRESS", help="run on an existing Dask scheduler, tcp://HOST:PORT")
    where.add_argument("--local-cluster", action="store_true", help="run on a Dask LocalCluster (127.0.0.1, no dashboard)")
    pw.add_argument("--workers", type=int, help="worker processes of the local pool or cluster (default: CPU count)")
    pw.add_argument("--retry-failed", action="store_true", help="also run again the cases recorded as failed")
    pw.add_argument("--out", required=True, help="sweep folder; re-running the same sweep into it resumes")
    pw.set_defaults(func=_cmd_sweep)

    py = sub.add_parser("synth", help="virtual experiment: SYNTHETIC hammer-test FRFs (UFF 58) with hidden true parameters")
    py.add_argument("--step", choices=["free", "installed", "contact", "all"], default="installed")
    py.add_argument("--truth-model", choices=["chain", "timoshenko"], default="chain", help="truth: chain (N = --n-segments) or Timoshenko FE")
    py.add_argument("--n-segments", type=int, default=16, help="chain segments of the truth (default 16)")
    py.add_argument("--truth", action="append", metavar="KEY=VALUE", help="hidden true value (press.KEY or colour-unit KEY)")
    py.add_argument("--noise", type=float, default=0.02, help="relative complex noise (default 0.02)")
    py.add_argument("--noise-floor", type=float, default=0.005, help="additive noise relative to the median |H| (default 0.005)")
    py.add_argument("--seed", type=int, default=0, help="noise seed")
    py.add_argument("--infeeds-um", help="with --step all: contact tests at these infeeds, um (default 25,50,100; 'none')")
    py.add_argument("--press", default="roller_press_cylinder")
    py.add_argument("--anilox", default="roller_anilox")
    py.add_argument("--params", default="colour_unit")
    py.add_argument("--out", required=True, help="output folder")
    py.set_defaults(func=_cmd_synth)

    pi = sub.add_parser("identify", help="identify bearing/contact/chain parameters from measured FRFs (GA + Nelder-Mead)")
    pi.add_argument("--measured", required=True,
                    help="UFF 58 (.uff/.unv) or CSV file; with --step all a folder of free.uff, installed.uff, "
                         "contact.uff, contact_infeed_<X>um.uff (as flexmbs synth --step all writes)")
    pi.add_argument("--step", choices=["free", "installed", "installed_z", "contact", "all"], default="installed",
                    help="one step, or all: free -> installed (x, z) -> contact (-> a1..a3 from several infeeds), "
                         "each from the previous result, with the coupled-mode hypotheses tested")
    pi.add_argument("--seed", type=int, default=0)
    pi.add_argument("--population", type=int, default=24)
    pi.add_argument("--generations", type=int, default=12)
    pi.add_argument("--fit", action="append", metavar="NAME=LO:HI[:lin]", help="parameter and bounds (default: the step's)")
    pi.add_argument("--f-min-hz", type=float)
    pi.add_argument("--f-max-hz", type=float)
    pi.add_argument("--w-mag", type=float, default=1.0, help="weight of the log-magnitude error")
    pi.add_argument("--w-phase", type=float, default=1.0, help="weight of the phase error")
    pi.add_argument("--n-segments", type=int, default=4)
    pi.add_argument("--layout", help="measurement layout TOML (default: seed 000's)")
    pi.add_argument("--kind", choices=["accelerance", "mobility", "receptance"], help="FRF type if the file does not say")
    pi.add_argument("--assume-si", action="store_true", help="unit labels NONE mean SI")
    pi.add_argument("--workers", type=int, default=1, help="processes for the GA evaluations")
    pi.add_argument("--no-polish", action="store_true")
    pi.add_argument("--press", default="roller_press_cylinder")
    pi.add_argument("--anilox", default="roller_anilox")
    pi.add_argument("--params", default="colour_unit", help="starting colour-unit set (earlier steps' result)")
    pi.add_argument("--set", action="append", metavar="KEY=VALUE")
    pi.add_argument("--out", required=True, help="run folder (resumed if it holds this run's checkpoint)")
    pi.set_defaults(func=_cmd_identify)

    pr = sub.add_parser("report", help="run the default studies and write OUT/index.html")
    pr.add_argument("--quick", action="store_true", help="quick mode of every study")
    pr.add_argument("--out", required=True, help="output folder")
    pr.add_argument("--study", dest="studies", action="append", help="only these studies (repeatable)")
    pr.set_defaults(func=_cmd_report)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``flexmbs`` console script."""
    parser = build_parser()
    args = parser.parse_args(argv)
    errors = _user_errors()
    try:
        return int(args.func(args) or 0)
    except errors as err:
        msg = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
        print(f"flexmbs: error: {msg}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # e.g. `flexmbs params | head`
        sys.stderr.close()
        return 0
    except KeyboardInterrupt:
        print("flexmbs: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    raise SystemExit(main())

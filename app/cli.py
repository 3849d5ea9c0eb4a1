"""The ``flexmbs`` command line.

Commands: ``params`` (list parameters), ``arm`` (the rigid-vs-flexible arm
study), ``study NAME`` (any registered study), ``report`` (the default studies
into one HTML page). Every user error ends in one line on stderr and exit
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

DEFAULT_REPORT_STUDIES = ("arm_rigid_vs_flexible",)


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

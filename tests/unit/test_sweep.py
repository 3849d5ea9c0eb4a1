"""The sweep runner: definitions, process pool vs Dask, resume after a dead worker, failures, refusals, CLI."""

import csv
import math
import json
import os
import signal
import socket
import subprocess
import sys
import time
from collections import Counter

import pytest

from flexmbs.app.cli import main
from flexmbs.app.sweep import (
    SweepDefinition,
    SweepError,
    SweepInterrupted,
    load_sweep,
    parse_grid_spec,
    run_sweep,
)

QUAD = "flexmbs.app.sweep_testing:quadratic"
COUNT = "flexmbs.app.sweep_testing:counting"


def _quiet(msg):
    pass


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _evaluations(log_dir) -> Counter:
    return Counter(p.name.split("-")[1] for p in log_dir.glob("eval-*"))


def test_definitions_grid_list_latin_hypercube_and_hash():
    d = SweepDefinition.grid(QUAD, {"x": [1.0, 2.0], "y": [0.0, 0.5, 1.0]})
    assert [c["x"] for c in d.cases] == [1.0] * 3 + [2.0] * 3  # first axis slowest
    assert d.param_keys == ["x", "y"] and len(d) == 6
    assert d.hash == SweepDefinition.grid(QUAD, {"x": [1.0, 2.0], "y": [0.0, 0.5, 1.0]}).hash
    assert d.hash != SweepDefinition.grid(QUAD, {"x": [1.0, 2.0], "y": [0.0, 0.5, 1.5]}).hash
    assert d.hash != SweepDefinition.grid(QUAD, {"x": [1.0, 2.0], "y": [0.0, 0.5, 1.0]}, {"fail_above": 9.0}).hash
    assert d.case_id(3).startswith("0003-") and len({d.case_id(i) for i in range(6)}) == 6
    lst = SweepDefinition.from_list(QUAD, [{"x": 3.0}, {"x": 1.0, "y": 2.0}])
    assert lst.cases == [{"x": 3.0}, {"x": 1.0, "y": 2.0}]

    lhs = SweepDefinition.latin_hypercube(QUAD, {"x": (0.0, 1.0), "y": (1e-3, 1e3)}, n=8, seed=3, log=["y"])
    again = SweepDefinition.latin_hypercube(QUAD, {"x": (0.0, 1.0), "y": (1e-3, 1e3)}, n=8, seed=3, log=["y"])
    other = SweepDefinition.latin_hypercube(QUAD, {"x": (0.0, 1.0), "y": (1e-3, 1e3)}, n=8, seed=4, log=["y"])
    assert lhs.cases == again.cases and lhs.hash == again.hash and lhs.cases != other.cases
    xs = sorted(c["x"] for c in lhs.cases)
    assert all(k / 8 <= x < (k + 1) / 8 for k, x in enumerate(xs))  # one sample per stratum
    assert all(1e-3 <= c["y"] <= 1e3 for c in lhs.cases)

    with pytest.raises(SweepError, match="empty"):
        SweepDefinition.from_list(QUAD, [])
    with pytest.raises(SweepError, match="module:function"):
        SweepDefinition.from_list("no_colon", [{"x": 1.0}])
    with pytest.raises(SweepError, match="both fixed and varied"):
        SweepDefinition.grid(QUAD, {"x": [1.0]}, {"x": 2.0})


def test_parse_grid_spec():
    assert parse_grid_spec("a=1:3:3") == ("a", [1.0, 2.0, 3.0])
    key, vals = parse_grid_spec("k=1e6:1e8:3:log")
    assert key == "k" and vals == pytest.approx([1e6, 1e7, 1e8]) and vals[-1] == 1e8
    assert parse_grid_spec("v=100,400,700") == ("v", [100.0, 400.0, 700.0])
    assert parse_grid_spec("v=5:9:1") == ("v", [5.0])
    for bad, msg in (("a=1:2:0", "empty grid"), ("a=", "empty grid"), ("a1:2:3", "expected KEY"),
                     ("a=x:2:3", "numbers"), ("a=1:2", "expected START:STOP:N"), ("a=0:1:3:log", "log spacing")):
        with pytest.raises(SweepError, match=msg):
            parse_grid_spec(bad)


def test_process_pool_and_dask_local_cluster_give_identical_columns(tmp_path):
    d = SweepDefinition.grid(QUAD, {"x": [0.0, 1.0, 2.0, 3.0], "y": [0.0, 0.25, 0.5]}, {"fail_above": 2.5})
    pool = run_sweep(d, tmp_path / "pool", executor="process", workers=2, progress=_quiet)
    dask = run_sweep(d, tmp_path / "dask", executor="dask-local", workers=2, progress=_quiet)
    assert "LocalCluster" in dask.backend and "process pool" in pool.backend
    assert pool.n_ok == dask.n_ok == 9 and pool.n_failed == dask.n_failed == 3
    assert pool.rows() == dask.rows()  # provenance aside

    def table(path):
        with open(path / "results.csv", newline="") as fh:
            return [{k: v for k, v in r.items() if k != "wall_time_s"} for r in csv.DictReader(fh)]

    assert table(tmp_path / "pool") == table(tmp_path / "dask")
    pids = {r["provenance"]["pid"] for r in dask.records} | {r["provenance"]["pid"] for r in pool.records}
    assert len(pids) >= 2  # really ran in workers
    rec = json.loads((tmp_path / "dask" / "cases" / f"{d.case_id(4)}.json").read_text())
    assert rec["params"] == {"x": 1.0, "y": 0.25} and rec["result"]["f"] == pytest.approx(1.0 + 0.24740395925452294)
    for key in ("flexmbs_commit", "exudyn_version", "host", "wall_time_s", "definition_hash"):
        assert key in rec["provenance"]


def test_worker_that_exits_mid_sweep_resumes_without_recomputing(tmp_path):
    log = tmp_path / "log"
    d = SweepDefinition.grid(COUNT, {"x": [float(i) for i in range(10)]}, {"log_dir": str(log), "die_at": 5.0})
    out = tmp_path / "sweep"
    with pytest.raises(SweepInterrupted, match="re-run"):
        run_sweep(d, out, executor="process", workers=2, progress=_quiet)
    finished = {p.stem for p in (out / "cases").glob("*.json")}
    assert 1 <= len(finished) < 10
    first = _evaluations(log)
    res = run_sweep(d, out, executor="process", workers=2, progress=_quiet)
    assert res.complete and res.n_ok == 10 and res.n_skipped == len(finished)
    assert res.n_evaluated == 10 - len(finished)
    evals = _evaluations(log)
    for i in range(10):
        if d.case_id(i) in finished:  # finished in the first run: not computed again
            assert evals[f"{float(i):g}"] == first[f"{float(i):g}"] == 1, i
        else:
            assert evals[f"{float(i):g}"] >= 1
    assert res.value("f") == [2.0 * i for i in range(10)]
    # A third run computes nothing.
    assert run_sweep(d, out, executor="process", workers=2, progress=_quiet).n_evaluated == 0
    assert _evaluations(log) == evals


def test_raising_case_is_recorded_and_the_others_finish(tmp_path):
    d = SweepDefinition.grid(QUAD, {"x": [1.0, 2.0, 3.0, 4.0]}, {"fail_above": 2.5})
    lines = []
    res = run_sweep(d, tmp_path / "s", executor="serial", progress=lines.append)
    assert res.n_ok == 2 and res.n_failed == 2 and res.complete
    assert res.errors()[d.case_id(2)] == "ValueError: x = 3 is above 2.5 (test failure)"
    rec = json.loads((tmp_path / "s" / "cases" / f"{d.case_id(3)}.json").read_text())
    assert rec["status"] == "error" and "Traceback" in rec["traceback"] and rec["params"] == {"x": 4.0}
    assert res.value("f")[:2] == [1.0, 4.0]
    with open(tmp_path / "s" / "results.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert [r["status"] for r in rows] == ["ok", "ok", "error", "error"] and "above 2.5" in rows[3]["error"]
    assert any("2 done, 2 failed, 0 remaining" in line for line in lines) and "ETA" in lines[-1]
    assert run_sweep(d, tmp_path / "s", executor="serial", progress=_quiet).n_evaluated == 0  # failures are kept
    assert run_sweep(d, tmp_path / "s", executor="serial", progress=_quiet, retry_failed=True).n_evaluated == 2
    assert load_sweep(tmp_path / "s").rows() == res.rows()


def test_refuses_a_folder_of_another_sweep_or_a_foreign_folder(tmp_path):
    d = SweepDefinition.grid(QUAD, {"x": [1.0, 2.0]})
    run_sweep(d, tmp_path / "s", executor="serial", progress=_quiet)
    before = sorted(p.name for p in (tmp_path / "s" / "cases").iterdir())
    with pytest.raises(SweepError, match="different sweep"):
        run_sweep(SweepDefinition.grid(QUAD, {"x": [1.0, 2.5]}), tmp_path / "s", executor="serial", progress=_quiet)
    assert sorted(p.name for p in (tmp_path / "s" / "cases").iterdir()) == before
    (tmp_path / "other").mkdir()
    (tmp_path / "other" / "notes.txt").write_text("mine")
    with pytest.raises(SweepError, match="not a sweep folder"):
        run_sweep(d, tmp_path / "other", executor="serial", progress=_quiet)


def test_bad_keys_and_unreachable_scheduler_fail_before_any_work(tmp_path):
    with pytest.raises(SweepError, match="unknown parameter 'z'.*valid"):
        run_sweep(SweepDefinition.grid(QUAD, {"z": [1.0]}), tmp_path / "a", executor="serial", progress=_quiet)
    with pytest.raises(SweepError, match="needs x"):
        run_sweep(SweepDefinition.grid(QUAD, {"y": [1.0]}), tmp_path / "a", executor="serial", progress=_quiet)
    from flexmbs.models.parameters import ParameterError

    with pytest.raises(ParameterError, match="closest valid names: nip_a1_n_per_m2"):
        run_sweep(SweepDefinition.grid("flexmbs.app.sweep_cases:bounce_case", {"speed_m_per_min": [100.0], "nip_a1": [1e7]}),
                  tmp_path / "a", executor="serial", progress=_quiet)
    address = f"tcp://127.0.0.1:{_free_port()}"
    with pytest.raises(SweepError, match=f"cannot reach Dask scheduler {address}"):
        run_sweep(SweepDefinition.grid(QUAD, {"x": [1.0]}), tmp_path / "a", executor=address, progress=_quiet)
    assert not (tmp_path / "a").exists()


def test_cli_sweep_runs_resumes_and_rejects_bad_input(tmp_path, capsys):
    out = tmp_path / "cli"
    args = ["sweep", QUAD, "--grid", "x=1:3:3", "--grid", "y=0,1", "--set", "fail_above=10", "--workers", "1",
            "--out", str(out)]
    assert main(args) == 0
    assert "6 done, 0 failed; 6 computed now" in capsys.readouterr().out
    assert main(args) == 0
    assert "0 computed now, 6 from an earlier run" in capsys.readouterr().out
    with open(out / "results.csv", newline="") as fh:
        assert len(list(csv.DictReader(fh))) == 6
    bad = [
        (["sweep", "bounc", "--grid", "speed_m_per_min=100:700:3", "--out", str(tmp_path / "b")], "unknown sweep study 'bounc'"),
        (["sweep", "bounce", "--grid", "speed_m_per_min=100:700:0", "--out", str(tmp_path / "b")], "empty grid"),
        (["sweep", "bounce", "--grid", "speed_m_per_min=100", "--grid", "nip_a=1e7", "--out", str(tmp_path / "b")],
         "unknown parameter 'nip_a'"),
        (["sweep", "bounce", "--grid", "speed_m_per_min=100", "--scheduler", f"tcp://127.0.0.1:{_free_port()}",
          "--out", str(tmp_path / "b")], "cannot reach Dask scheduler tcp://127.0.0.1:"),
        (["sweep", QUAD, "--grid", "x=1:2:2", "--out", str(out)], "different sweep"),
    ]
    for argv, msg in bad:
        assert main(argv) == 2, argv
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and msg in err[0], (argv, err)
    assert not (tmp_path / "b").exists()


def test_cli_sweep_killed_mid_way_resumes_without_recomputing(tmp_path, capsys):
    log, out = tmp_path / "log", tmp_path / "killed"
    args = ["sweep", COUNT, "--grid", "x=0:7:8", "--set", f"log_dir={log}", "--set", "sleep_s=0.4", "--workers", "2",
            "--out", str(out)]
    proc = subprocess.Popen([sys.executable, "-m", "flexmbs.app.cli", *args], start_new_session=True,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 60
        while len(list((out / "cases").glob("*.json"))) < 2 and time.monotonic() < deadline and proc.poll() is None:
            time.sleep(0.05)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)  # the sweep and its workers, as a kill -9 or a lost machine would
        proc.wait()
    finished = {p.stem for p in (out / "cases").glob("*.json")}
    assert 2 <= len(finished) < 8
    first = _evaluations(log)
    assert main(args) == 0
    assert f"{8 - len(finished)} computed now, {len(finished)} from an earlier run" in capsys.readouterr().out
    evals = _evaluations(log)
    for i, key in enumerate(f"{float(i):g}" for i in range(8)):
        if f"{i:04d}" in {f.split("-")[0] for f in finished}:
            assert evals[key] == first[key] == 1, key


def test_cli_latin_hypercube_is_seeded_inside_its_bounds_and_resumes(tmp_path, capsys):
    out = tmp_path / "lhs"
    args = ["sweep", QUAD, "--lhs", "8", "--range", "x=1:3", "--range", "y=0.1:10:log", "--seed", "3",
            "--set", "fail_above=1000", "--workers", "1", "--out", str(out)]
    assert main(args) == 0
    assert "8 done, 0 failed; 8 computed now" in capsys.readouterr().out
    with open(out / "results.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    x = sorted(float(r["x"]) for r in rows)
    y = sorted(float(r["y"]) for r in rows)
    assert len(rows) == 8 and 1 <= x[0] and x[-1] <= 3 and 0.1 <= y[0] and y[-1] <= 10
    # Latin hypercube: one sample in each of the 8 equal strata of x, and of log10(y)
    assert sorted(int((v - 1) / 2 * 8) for v in x) == list(range(8))
    assert sorted(int((math.log10(v) + 1) / 2 * 8) for v in y) == list(range(8))
    assert main(args) == 0 and "0 computed now, 8 from an earlier run" in capsys.readouterr().out
    other = tmp_path / "lhs_seed4"
    assert main(["sweep", QUAD, "--lhs", "8", "--range", "x=1:3", "--range", "y=0.1:10:log", "--seed", "4",
                 "--set", "fail_above=1000", "--workers", "1", "--out", str(other)]) == 0
    capsys.readouterr()
    with open(other / "results.csv", newline="") as fh:
        assert sorted(float(r["x"]) for r in csv.DictReader(fh)) != x  # another seed, other cases
    bad = [
        (["sweep", QUAD, "--lhs", "4", "--out", str(tmp_path / "b")], "at least one --range"),
        (["sweep", QUAD, "--lhs", "4", "--range", "x=3:1", "--out", str(tmp_path / "b")], "LOWER < UPPER"),
        (["sweep", QUAD, "--lhs", "4", "--range", "x=0:1:log", "--out", str(tmp_path / "b")], "log spacing"),
        (["sweep", QUAD, "--lhs", "4", "--range", "x=1:2", "--grid", "y=0,1", "--out", str(tmp_path / "b")],
         "either a grid or a Latin hypercube"),
        (["sweep", QUAD, "--range", "x=1:2", "--grid", "y=0,1", "--out", str(tmp_path / "b")], "--range belongs to --lhs"),
    ]
    for argv, msg in bad:
        assert main(argv) == 2, argv
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and msg in err[0], (argv, err)
    assert not (tmp_path / "b").exists()

"""mavquad batch on a 2-process LocalCluster (127.0.0.1, no dashboard): rows identical to the
single-log command, a corrupt log failing alone with its reason, reruns skipping what is done."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("distributed")

from ground.flightlog import FlightLog  # noqa: E402
from models.experiment import fly, validation_experiment  # noqa: E402
from tests.batch_support import run_cli, scheduler  # noqa: E402,F401

PM_ONLY = ["--roll", "pm", "--pitch", "pm", "--yaw-rate", "pm", "--thrust", "pm"]
CLUSTER = ["--workers", "2", "--dashboard", "none", "--quiet"]  # the embedded LocalCluster


@pytest.fixture(scope="module")
def logs(tmp_path_factory) -> list[Path]:
    """Three flights exciting all four subsystems (so every fit is supported by its data),
    100 Hz, 12 s, and a truncated copy of a fourth: a corrupt file."""
    d = tmp_path_factory.mktemp("logs")
    out = []
    for seed in range(4):
        rng = np.random.default_rng(seed)
        p = d / f"flight_s{seed}.npz"
        FlightLog.from_columns(*fly(validation_experiment(12.0, 100.0, rng), rng=rng)).save_npz(p)
        out.append(p)
    bad = d / "corrupt.npz"
    whole = out.pop()
    bad.write_bytes(whole.read_bytes()[:2000])  # a truncated download
    whole.unlink()
    return out + [bad]


def test_batch_fit_matches_single_fits_and_reruns_skip(logs, tmp_path, scheduler):  # noqa: F811
    out = tmp_path / "out"
    rc, text = run_cli(["batch", "fit", str(logs[0].parent / "*.npz"), "--out", str(out), "--json",
                        *CLUSTER, *PM_ONLY, "--mass-kg", "1.0"])
    assert rc == 1  # one task failed: said, and the others are all there
    summary = json.loads(text)
    rows = {r["task"]: r for r in summary["tasks"]}
    assert sorted(rows) == ["corrupt", "flight_s0", "flight_s1", "flight_s2"]
    assert rows["corrupt"]["status"] == "failed" and "zip" in rows["corrupt"]["error"].lower()
    for log in logs[:3]:
        row = rows[log.stem]
        assert row["status"] == "ok", row["error"]
        hand_yaml = tmp_path / f"hand_{log.stem}.yaml"
        rc1, hand = run_cli(["fit", str(log), "--out", str(hand_yaml), "--json", "--quiet", *PM_ONLY,
                             "--mass-kg", "1.0"])
        assert rc1 == 0
        hand_json = json.loads(hand)
        batch_yaml = out / "models" / f"{log.stem}.yaml"
        assert row["result"]["out"] == str(batch_yaml)  # the path the command by hand would print
        assert {k: v for k, v in row["result"].items() if k != "out"} == {k: v for k, v in hand_json.items()
                                                                          if k != "out"}
        assert batch_yaml.read_bytes() == hand_yaml.read_bytes()
    with open(out / "table.csv", newline="") as f:
        table = {r["task"]: r for r in csv.DictReader(f)}
    assert table["corrupt"]["status"] == "failed" and table["corrupt"]["error"] == rows["corrupt"]["error"]
    assert float(table["flight_s0"]["subsystems.roll.pm.fit_pct"]) == rows["flight_s0"]["result"]["subsystems"][
        "roll"]["pm"]["fit_pct"]

    # rerun: the three stored results are skipped, the failed task is tried again
    remote = ["--scheduler", scheduler, "--quiet"]  # a running cluster: nothing else changes
    rc, text = run_cli(["batch", "fit", *map(str, logs), "--out", str(out), "--json", *remote, *PM_ONLY,
                        "--mass-kg", "1.0"])
    again = {r["task"]: r for r in json.loads(text)["tasks"]}
    assert [again[log.stem]["status"] for log in logs] == ["skipped"] * 3 + ["failed"]
    assert again["flight_s0"]["result"] == rows["flight_s0"]["result"]
    # another option value is another input: nothing skipped
    rc, text = run_cli(["batch", "fit", *map(str, logs[:1]), "--out", str(out), "--json", *remote, *PM_ONLY,
                        "--mass-kg", "1.0", "--seed", "7"])
    assert [r["status"] for r in json.loads(text)["tasks"]] == ["ok"], text


def test_batch_validate_manifest_per_log_options(logs, tmp_path, scheduler):  # noqa: F811
    """A manifest row's cells are that log's options; validate runs per model x log pair,
    each row equal to `mavquad validate MODEL LOG --json` by hand with the same options."""
    model = tmp_path / "m.yaml"
    assert run_cli(["fit", str(logs[0]), "--out", str(model), "--quiet", *PM_ONLY])[0] == 0
    man = tmp_path / "manifest.csv"
    man.write_text("log,airframe,window,no_table2\n"
                   f"{logs[1]},quadA,1:9,true\n"
                   f"{logs[2]},quadB,,\n")
    out = tmp_path / "out"
    rc, text = run_cli(["batch", "validate", "--manifest", str(man), "--models", str(model), "--out", str(out),
                        "--json", "--scheduler", scheduler, "--quiet"])
    assert rc == 0, text
    rows = {r["log"]: r for r in json.loads(text)["tasks"]}
    assert {r["airframe"] for r in rows.values()} == {"quadA", "quadB"}
    for log, extra in ((logs[1], ["--window", "1:9", "--no-table2"]), (logs[2], [])):
        rc, hand = run_cli(["validate", str(model), str(log), "--json", *extra])
        assert rows[str(log)]["result"] == json.loads(hand)
    assert rows[str(logs[1])]["result"]["duration_s"] < 9.0
    summary = json.loads((out / "summary.json").read_text())
    assert set(summary["groups"]["airframe"]) == {"quadA", "quadB"}
    # a cell that is not an option of validate is refused, naming the row and the column
    man.write_text(f"log,massx\n{logs[1]},1\n")
    rc, _ = run_cli(["batch", "validate", "--manifest", str(man), "--models", str(model), "--out", str(out),
                     "--scheduler", scheduler, "--quiet"])
    assert rc == 1


def test_task_namespace_is_the_single_commands():
    """The Namespace a batch task gets is the one `mavquad fit` builds for the same words."""
    import argparse

    from ground.batch.command import single_parser, task_namespace
    from ground.batch_cli import add_arguments

    p = argparse.ArgumentParser()
    add_arguments(p)
    args = p.parse_args(["fit", "a.npz", "--out", "D", "--mode", "MANUAL", "--gp-n-max", "50", "--airborne"])
    ns = task_namespace("fit", single_parser("fit"), args, "a.npz", None, {"out": "D/models/a.yaml"},
                        {"mass_kg": "0.4", "mode": "STABILIZE;ALT_HOLD", "airborne": "no"})
    hand = single_parser("fit").parse_args(["a.npz", "--out", "D/models/a.yaml", "--json", "--quiet", "--mode",
                                            "STABILIZE", "--mode", "ALT_HOLD", "--gp-n-max", "50",
                                            "--mass-kg", "0.4"])
    assert vars(ns) == vars(hand)


def test_table_csv_and_parquet_hold_the_same_rows(tmp_path):
    """One row per task, one column per figure (nested results flattened), failures with their
    reason; the Parquet copy (where pyarrow is installed) holds the same cells."""
    from ground.batch.table import write_table

    rows = [{"task": "a", "command": "fit", "status": "ok", "error": "", "elapsed_s": 1.0, "airframe": "x",
             "result": {"subsystems": {"roll": {"pm": {"fit_pct": 91.5}}}, "named": [{"effect": "wind"},
                                                                                      {"effect": "linear_drag"}]}},
            {"task": "b", "command": "fit", "status": "failed", "error": "b.npz: not a log", "elapsed_s": 0.1,
             "airframe": "y", "result": None}]
    written = write_table(rows, tmp_path)
    with open(tmp_path / "table.csv", newline="") as f:
        table = list(csv.DictReader(f))
    assert [r["task"] for r in table] == ["a", "b"]
    assert table[0]["subsystems.roll.pm.fit_pct"] == "91.5" and table[0]["named"] == "wind;linear_drag"
    assert table[1]["error"] == "b.npz: not a log" and table[1]["subsystems.roll.pm.fit_pct"] == ""
    pq = pytest.importorskip("pyarrow.parquet")
    assert str(tmp_path / "table.parquet") in written
    t = pq.read_table(tmp_path / "table.parquet").to_pylist()
    assert t[0]["subsystems.roll.pm.fit_pct"] == 91.5 and t[1]["subsystems.roll.pm.fit_pct"] is None
    assert t[1]["error"] == "b.npz: not a log" and t[0]["named"] == "wind;linear_drag"


@pytest.mark.parametrize("command,hand", [
    ("validate", ["m.yaml", "a.npz", "--json", "--no-table2"]),
    ("discrepancy", ["--model", "m.yaml", "--flight", "a.npz", "--out", "D/discrepancy/m__a", "--json",
                     "--no-plots", "--max-effects", "2"]),
])
def test_task_namespace_validate_discrepancy(command, hand):
    import argparse

    from ground.batch.command import single_parser, task_namespace
    from ground.batch_cli import add_arguments

    p = argparse.ArgumentParser()
    add_arguments(p)
    words = {"validate": ["--no-table2"], "discrepancy": ["--no-plots"]}[command]
    args = p.parse_args([command, "a.npz", "--models", "m.yaml", "--out", "D", *words])
    outputs = {"validate": {"plots": ""}, "discrepancy": {"out": "D/discrepancy/m__a"}}[command]
    cells = {"discrepancy": {"max_effects": "2"}}.get(command, {})
    ns = task_namespace(command, single_parser(command), args, "a.npz", "m.yaml", outputs, cells)
    assert vars(ns) == vars(single_parser(command).parse_args(hand))


def test_dask_only_for_batch_and_a_one_line_error_without_it(monkeypatch, tmp_path, capsys):
    import subprocess
    import sys

    code = ("import sys, ground.cli, ground.batch_cli, ground.campaign_cli; ground.cli.build_parser(); "
            "print('distributed' in sys.modules or 'dask' in sys.modules)")
    assert subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=120).stdout.strip() == "False"
    monkeypatch.setitem(sys.modules, "distributed", None)  # as if the batch extra were not installed
    log = tmp_path / "a.npz"
    log.write_bytes(b"x")
    rc = run_cli(["batch", "fit", str(log), "--out", str(tmp_path / "o"), "--quiet"])[0]
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 1 and err[-1] == "mavquad batch: error: needs Dask: pip install 'mavquad[batch]' (dask[distributed])"


def test_scheduler_without_workers_is_a_one_line_error(tmp_path, monkeypatch, capsys):
    """A running scheduler nobody has joined: the run says so instead of waiting forever."""
    from ground.batch import runner

    distributed = pytest.importorskip("distributed")
    monkeypatch.setattr(runner, "WORKER_WAIT_S", 1.0)
    log = tmp_path / "a.npz"
    log.write_bytes(b"x")
    with distributed.LocalCluster(n_workers=0, host="127.0.0.1", dashboard_address=None, processes=True,
                                  scheduler_kwargs={"dashboard_address": "127.0.0.1:0"}) as c:
        rc = run_cli(["batch", "fit", str(log), "--out", str(tmp_path / "o"), "--quiet",
                      "--scheduler", c.scheduler_address])[0]
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert rc == 1 and "no Dask worker joined" in err and c.scheduler_address in err


def test_send_inputs_ships_the_log_bytes(logs, tmp_path, scheduler):  # noqa: F811
    """--send-inputs: the worker fits the bytes sent from here (its own staged copy), with the
    same result as the command by hand on the original path."""
    out = tmp_path / "out"
    rc, text = run_cli(["batch", "fit", str(logs[0]), "--out", str(out), "--json", "--send-inputs",
                        "--scheduler", scheduler, "--quiet", *PM_ONLY])
    assert rc == 0, text
    (row,) = json.loads(text)["tasks"]
    rc, hand = run_cli(["fit", str(logs[0]), "--out", str(tmp_path / "hand.yaml"), "--json", "--quiet", *PM_ONLY])
    assert row["result"]["subsystems"] == json.loads(hand)["subsystems"]
    notes = (out / "models" / f"{logs[0].stem}.yaml").read_text()
    assert "mavquad-batch-" in notes and str(logs[0]) not in notes  # it read the sent copy


def test_embedded_workers_run_with_the_measured_settings(scheduler):  # noqa: F811
    """The embedded cluster's workers use WORKER_CONFIG (not Dask's defaults, which cost a fit
    15-25 % more CPU: tools/bench_batch.py): glibc's own malloc trimming, a quiet event loop."""
    import os

    import dask
    import distributed

    def settings():
        return (os.environ.get("MALLOC_TRIM_THRESHOLD_"), dask.config.get("distributed.worker.profile.enabled"),
                dask.config.get("distributed.admin.tick.interval"), os.environ.get("OPENBLAS_NUM_THREADS"))

    with distributed.Client(scheduler) as c:
        seen = set(c.run(settings).values())
    assert seen == {(os.environ.get("MALLOC_TRIM_THRESHOLD_"), False, "1s", "1")}, seen

"""The mavquad console script: demo flight, help, one-line errors."""

import json
import subprocess
import sys

from ground.cli import main


def test_demo_json_flies_and_lands(capsys):
    assert main(["demo", "--json"]) == 0
    out = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    legs = {leg["leg"]: leg for leg in out["legs"]}
    assert legs["take off"]["error_m"] < 0.1
    assert legs["north 5 m"]["error_m"] < 0.1 and legs["east 5 m"]["error_m"] < 0.1
    assert legs["land"]["on_ground"] and legs["land"]["error_m"] < 0.1
    assert all(leg["max_tilt_deg"] <= 32.0 for leg in out["legs"])


def test_demo_table(capsys):
    assert main(["demo"]) == 0
    out = capsys.readouterr().out
    assert "take off" in out and "landed" in out


def test_bad_model_one_line_error(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text("kind: physics\nschema_version: 1\n")
    assert main(["demo", "--model", str(bad)]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "missing key" in err[0] and str(bad) in err[0]


def test_help_lists_commands():
    r = subprocess.run([sys.executable, "-m", "ground.cli", "--help"], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0 and "demo" in r.stdout

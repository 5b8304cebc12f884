"""A short soak (tools/soak.py) as a smoke test: the same floors as the long run."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tools"))
import soak  # noqa: E402


@pytest.mark.timeout(120)
def test_short_soak_meets_the_floors(capsys):
    rc = soak.main(["--seconds", "15", "--flood-hz", "1500"])
    r = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert r["crashes"] == 0 and r["clean_exit"] and r["gaps"] == 0, r
    assert r["mission_error"] is None and r["missions"] >= 1, r
    assert r["telemetry_samples"] > 1000  # the gap check really watched a stream
    assert r["rss_growth_mb"] < soak.MEMORY_FLOOR_MB
    assert r["emulator"]["handler_errors"] == 0 and r["emulator"]["nonfinite_steps"] == 0
    # the flood's garbage was seen and counted, and the count reached the GCS in SYS_STATUS
    assert r["flood_garbage"] > 1000 and r["rejects"]["errors_comm"] > 1000 and r["rejects"]["bad_crc"] > 0
    assert r["rejects"]["wrong_target"] > 0
    assert rc == 0 and r["floors_ok"]

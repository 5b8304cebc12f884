"""The discrepancy workflow on the real PX4 S250AQ flight (skipped without ../shared/data).

What it finds is reported, not prescribed; what must hold is honesty: drag is declared not
identifiable (the log has no horizontal velocity), the ground height is flagged as assumed,
and whatever is named does not make the held-out flight worse.
"""

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tools"))
import discrepancy_real  # noqa: E402

from ground.discrepancy import report  # noqa: E402


def test_px4_s250aq_flight(shared_data):
    log = shared_data / "real" / "px4_s250aq_2016-12-13.csv.gz"
    if not log.is_file():
        pytest.skip("PX4 S250AQ flight not in shared data")
    # a 120 s stretch keeps this fast: identification 60 s, held out the next 60 s
    res, base_fit = discrepancy_real.run(log, 20.0, 140.0, 0.5, 50.0, None)
    sel = res.selection
    assert "velocity" in sel.not_identifiable["linear_drag"]
    assert "velocity" in sel.not_identifiable["quadratic_drag"]
    assert not res.id_data.ground_known
    assert 0.02 < base_fit["roll"]["td_s"] < 0.25  # a sane identified base (PX4 lag ≈ 0.1 s)
    if sel.named:
        assert res.cut() >= 0.0
        assert all(g > 0 for g in sel.verified_gain.values())
    text = report.text(res)
    assert sel.outcome in text

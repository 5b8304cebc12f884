"""The real PX4 S250 flight (../shared/data): identify on the first half of MANUAL, validate
on the second. Process models and the ARX baseline (the GP numbers are in
tools/ident_report.py: they take minutes)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from ground.flight_select import Selection, load
from ground.identify import derive_signals, fit_arx, fit_fopdt, fit_percent, subsystem_io

PX4 = "real/px4_s250aq_2016-12-13.csv.gz"


# the same place tests/conftest.py's shared_data fixture looks (module scope: read once)
SHARED_DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"


@pytest.fixture(scope="module")
def halves():
    if not (SHARED_DATA / "real").is_dir():
        pytest.skip("reference data ../shared/data is absent")
    path = SHARED_DATA / PX4
    sel = dict(rate_hz=100.0, modes=("MANUAL",), airborne=True, window_s=(0.0, 278.8))
    a = [derive_signals(u, 0.5) for u in load([path], Selection(**sel, half="first"))]
    b = [derive_signals(u, 0.5) for u in load([path], Selection(**sel, half="second"))]
    return a, b


# free-run fit % floors on the validation half; measured reference (ARX): ~95 / 82 / 89
FLOORS = {"roll": (93.0, 90.0), "pitch": (78.0, 78.0), "yaw_rate": (85.0, 78.0)}


@pytest.mark.parametrize("sub", ["roll", "pitch", "yaw_rate"])
def test_pm_and_arx_fit_on_held_out_half(halves, sub):
    a, b = halves
    assert a[-1].t_s[-1] <= b[0].t_s[0]  # split in time, no overlap
    ident, val = subsystem_io(a, sub), subsystem_io(b, sub)
    pm = fit_fopdt(ident, 0.01).model
    arx = fit_arx(ident, 0.01).model
    y = np.concatenate([y for _, y in val])
    y_pm = np.concatenate([pm.simulate(u, 0.01, y[0]) for u, y in val])
    y_arx = np.concatenate([arx.simulate(u, y[0], y[1]) for u, y in val])
    pm_floor, arx_floor = FLOORS[sub]
    assert fit_percent(y_pm, y) >= pm_floor
    assert fit_percent(y_arx, y) >= arx_floor
    # a real 250 quad's attitude loop: near-unit gain, tens of ms of lag and dead time
    assert 0.85 < pm.k < 1.15 and 0.0 < pm.td_s < 0.2 and pm.tp_s < 0.3


def test_bundled_default_reproduces_the_flight(halves):
    from ground.validate import validate
    from models.hybrid import HybridVehicle
    from models.loader import DATA_DIR, load_model

    model = load_model(DATA_DIR / "hybrid_default.yaml")
    assert isinstance(model, HybridVehicle) and model.config.mass_kg == 0.5
    # PX4 hover throttle of this quad: thrust_ref_norm in steady flight sits near 0.37
    assert 0.3 < model.hover_thrust_norm < 0.42
    rep = validate(model, halves[1], table2=False)
    assert rep.table1["roll"]["pm"]["fit_pct"] > 90 and rep.table1["yaw_rate"]["pm"]["fit_pct"] > 80


def test_the_bundled_default_is_what_its_tool_makes(halves, tmp_path):
    # the model file's notes name the command that made it: running it again gives the same
    # model (the airborne time, the fits and the flags all come from the data alone)
    import sys

    import yaml

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tools"))
    import make_default_model
    from models.loader import DATA_DIR

    out = tmp_path / "default.yaml"
    assert make_default_model.main([str(SHARED_DATA / PX4), "--out", str(out)]) == 0
    made, shipped = yaml.safe_load(out.read_text()), yaml.safe_load((DATA_DIR / "hybrid_default.yaml").read_text())
    assert made["notes"] == shipped["notes"]

    def numbers(d, at=""):
        if isinstance(d, dict):
            return {k: v for key, sub in d.items() for k, v in numbers(sub, f"{at}.{key}").items()}
        return {at: d}

    got, want = numbers(made), numbers(shipped)
    assert got.keys() == want.keys()
    for k, v in want.items():
        assert got[k] == (pytest.approx(v, rel=1e-9, abs=1e-12) if isinstance(v, float) else v), k

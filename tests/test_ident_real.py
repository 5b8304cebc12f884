"""Every shipped real flight the readers can read through inspect -> fit -> validate -> fly
in the emulator (take off to 3 m, hold 20 s within 0.5 m), or a refusal with its reason
where the log cannot give a flyable model (tools/ident_real.py FLIGHTS: one line a flight)."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tools"))
import ident_real  # noqa: E402


@pytest.mark.parametrize("case", ident_real.FLIGHTS, ids=[c.name for c in ident_real.FLIGHTS])
def test_real_flight_end_to_end(case, shared_data, tmp_path):
    try:
        r = ident_real.run_case(case, tmp_path, gp_n_max=150, real=shared_data / "real")
    except ident_real.Unreadable as e:
        pytest.skip(f"{case.name}: not readable yet ({str(e).splitlines()[-1][:120]})")
    if case.refuse:
        assert r["fit_rc"] == 1 and case.refuse in r["fit_err"] and not r["model_written"], r
        return
    assert r["fit_rc"] == 0, r["fit_err"]
    assert r["validate_rc"] == 0, r.get("validate_err")
    assert 0.0 < r["fit"]["hover_thrust_norm"] < 1.0
    # what the model flies beats output = reference and output = mean on the held-out flight
    # (attitude); a thrust map may not carry over to another flight (the Crazyflie's moves
    # with its battery: fitted on one flight, its GP can lose to the mean on the next), but
    # then validate flags it
    for sub, method in r["fit"]["flies"].items():
        if method in ("pm", "gp") and sub in r["table1"]:
            floor = min(v["rmse"] for v in r["trivial"][sub].values())
            beats = r["table1"][sub][method]["rmse"] < floor
            if sub == "thrust":
                assert beats or f"{sub}/{method}" in r["not_beating"], r
            else:
                assert beats, (sub, method, r["table1"][sub], r["trivial"][sub])
    assert r["hover"]["ok"], r["hover"]


def test_a_thrust_map_hovering_where_the_vehicle_never_flew_is_not_flown(shared_data, tmp_path):
    """nanobench figure-8 with the rotors' spool-up on the ground kept in (--no-airborne from
    2 s, where the command jumps to 0.55 with the vehicle still resting): a FOPDT thrust
    fitted through it hovers at ~0.69, far from the command the vehicle flew at (median
    0.933). Forced (--thrust pm) fit refuses with the reason; by default the base's thrust
    shape is kept, stretched to hover at the flown command. Airborne time found from the
    data leaves the spool-up out (lift-off from the height), and the same fit hovers where
    the vehicle flew."""
    from models.loader import load_model

    log = str(shared_data / "real" / "nanobench_raw" / "B3_figure8_fast_rep1.csv.gz")
    fopdt = ["--thrust-pm", "fopdt", "--roll", "pm", "--pitch", "pm", "--quiet"]
    args = [log, "--no-airborne", "--window", "2:12", *fopdt]
    forced = tmp_path / "forced.yaml"
    rc, so, se = ident_real._cli(["fit", *args, "--thrust", "pm", "--out", str(forced)])
    assert rc == 1 and "refused" in se and "the vehicle flew at 0.93" in se, se
    assert not forced.exists()
    auto = tmp_path / "auto.yaml"
    rc, so, se = ident_real._cli(["fit", *args, "--out", str(auto), "--json"])
    assert rc == 0, se
    js = json.loads(so.strip().splitlines()[-1])
    assert "thrust" in js["kept_from_base"] and "the flown 0.93" in js["kept_from_base"]["thrust"]["source"]
    assert load_model(auto).hover_thrust_norm == pytest.approx(0.933, abs=0.005)
    airborne = tmp_path / "airborne.yaml"
    rc, so, se = ident_real._cli(["fit", log, "--airborne", "--half", "first", *fopdt, "--thrust", "pm",
                                  "--out", str(airborne)])
    assert rc == 0, se
    assert load_model(airborne).hover_thrust_norm == pytest.approx(0.935, abs=0.01)

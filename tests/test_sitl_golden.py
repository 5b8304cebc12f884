"""The autopilot's safety net: scripted lockstep missions (tests/sitl_scripts.py) give the
same tlog bytes as when the hashes below were recorded, and each did what it says.

Re-record (`python tests/sitl_scripts.py`) only in a commit that changes behaviour on
purpose, and say why in it.
"""

from __future__ import annotations

import pytest
from pymavlink import mavutil

import sitl_scripts
from sitl.statustext import join_chunks

# re-recorded when the battery monitor started sampling at 10 Hz (#14; AP_BattMonitor reads at 10 Hz):
# consumed mAh integrates the current sampled every 0.1 s, so BATTERY_STATUS and SYS_STATUS differ in
# the last digits of consumed charge and voltage, and battery_failsafe's low-battery warning comes at
# 4.8 s instead of 4.9 s (the climb's current held over each 0.1 s); every other STATUSTEXT is the same.
# Before that, re-recorded when every telemetry stream got phase 0 (#14: the messages due on a tick are built back
# to back, 12 % faster lockstep): each message keeps its rate, only its tick within the interval moved
# (ATTITUDE at ticks 0, 8, 16, ... instead of 6, 14, ...); the vehicle's flight is the same (the
# STATUSTEXTs and their times were compared equal).
# Before that, re-recorded when the failsafe and battery checks moved from every tick to 10 Hz (#14, vehicle logic
# at its own rate): each failsafe now fires at the next 0.1 s boundary, up to 55 ms later than before
# (rc_failsafe 10.8975 -> 10.9 s, gcs_failsafe 11.9975 -> 12.0 s, battery 4.845 -> 4.9 s, setpoint
# timeouts 26.95 -> 27.0 s and 12.95 -> 13.0 s); the STATUSTEXTs, modes and landings are the same.
# Before that, re-recorded when the vehicle started sending a HEARTBEAT on its first tick (#14: the first
# one came 1 s after start, its 1 Hz slot): one more HEARTBEAT at 2.5 ms in each tlog, every
# other message the same in content and time (compared).
# Before that, re-recorded when the MAVLink sequence number started advancing (#14: every packet carried
# seq 0): each frame's seq byte and CRC changed, nothing else -- the decoded messages and
# their timestamps of every scenario were compared equal before and after.
# Before that, re-recorded when STATUSTEXT got ArduPilot's arming words and PX4 its own mode names in
# "Mode ..." (#13 item 2): the PX4 scenarios' texts changed ("Mode OFFBOARD", "Mode POSCTL").
# Before that, re-recorded when the simulated RC receiver came (#13 item 1): every tlog changes because
# RC_CHANNELS now carries the receiver's 16 channels and SYS_STATUS a healthy receiver; the
# RC-loss scenarios fail the receiver (SIM_RC_FAIL) instead of relying on there being none.
# The flights are the ones recorded on c222ca6 before the refactor (the same STATUSTEXTs).
HASHES = {
    "guided_goto_land": "c13c2d62eee34db706e26750c98bb76bb742f10d62ca3a7a038b978129148aa2",
    "auto_mission": "74f3a3d381d685837e5dc7b2f53369284c2678d71b87501a5a1909042f177033",
    "rtl_phases": "04d5b84492f33ab2228f92c53d21f54ce8dae52b9ca28d24f562c78c0188d452",
    "stick_modes": "b17891956f002fbd6ae0039b08ade70ba3088d5edcdc08d3c163aa2dadecdef8",
    "rc_failsafe": "e9111a49208c9c88637374e4aa7e8c7294144fe41e7c6b750a42efa91d53d4e8",
    "rc_receiver_fallback": "592f5f43ed4a9f6cdd7bcca72cff1eddee347d771198d43b0c35eea8ec59b964",
    "gcs_failsafe": "5e8206098fbce790083b5c9e4647784de19cb589020ad53ccf89985a59705de9",
    "battery_failsafe": "13c1727cf46f15bd0b6372264d1ffc2c2854105dc8948c1b56447b9300a17d4f",
    "nogps_attitude": "4eb2863709f2475a59f5dce0a42c1de717d4a7930a3643a9ea9038456ccc1958",
    "px4_offboard": "968baf935f40be80461eae92182b250483228d0b59bbee25f867818b113ccd0c",
    "px4_takeoff_mission_rtl": "36ebf7490574da779933aa296142e3e54ca4568a0923bbbd6592705c6565e8ef",
    "px4_sticks": "849e339bbfd9de70c3f801b09cc17412def283421e1e40ec3806b3cd411fb26f",
}

# what each scenario must show, in order, among the vehicle's STATUSTEXTs; and whether it
# ends disarmed (landed) -- so a re-recorded hash still stands for the flight it names
EXPECT = {
    "guided_goto_land": (["Arming motors", "Failsafe: setpoint timeout", "Mode LAND", "Disarming motors (landed)"], True),
    "auto_mission": (["Arming motors", "Mode AUTO", "Disarming motors (landed)"], True),
    "rtl_phases": (["Mode RTL", "Disarming motors (landed)"], True),
    "stick_modes": (["Mode ALT_HOLD", "Mode LOITER", "Mode STABILIZE", "Disarming motors (landed, idle)"], True),
    "rc_failsafe": (["Failsafe: RC lost", "Mode RTL (failsafe)", "Disarming motors (landed)"], True),
    "rc_receiver_fallback": (["Arming motors", "Failsafe: RC lost", "Disarming motors (RC failsafe on ground)"], True),
    "gcs_failsafe": (["Failsafe: GCS heartbeat lost", "Mode LAND (failsafe)", "Disarming motors (landed)"], True),
    "battery_failsafe": (["Failsafe: battery low", "Mode LAND", "Disarming motors (landed)"], True),
    "nogps_attitude": (["Mode GUIDED_NOGPS", "Arming motors", "Failsafe: setpoint timeout", "Mode LAND"], False),
    "px4_offboard": (["Arming motors", "Failsafe: setpoint timeout", "Mode HOLD", "Mode LAND", "Disarming motors (landed)"],
                     True),
    "px4_takeoff_mission_rtl": (["Mode TAKEOFF", "Mode HOLD", "Mode MISSION", "Mode RTL", "Disarming motors (landed)"],
                                True),
    "px4_sticks": (["Mode POSCTL", "Failsafe: RC lost", "Mode LAND (failsafe)", "Disarming motors (landed)"], True),
}


def _texts(path) -> list[str]:
    """The vehicle's STATUSTEXTs in the tlog, chunks joined; each one fits the wire."""
    m = mavutil.mavlink_connection(str(path), dialect="ardupilotmega")
    raw = []
    while (msg := m.recv_match(type="STATUSTEXT")) is not None:
        if msg.get_srcSystem() == 1:
            assert len(msg.text) <= 50 and (msg.id != 0 or msg.chunk_seq == 0), msg
            raw.append((msg.text, msg.id, msg.chunk_seq))
    return join_chunks(raw)


@pytest.mark.parametrize("name", sorted(HASHES))
def test_scripted_mission_tlog_is_unchanged(name, tmp_path):
    digest, emu = sitl_scripts.fly(name, tmp_path)
    texts = _texts(tmp_path / f"{name}.tlog")
    want, ends_disarmed = EXPECT[name]
    i = 0
    for t in texts:
        if i < len(want) and t.startswith(want[i]):
            i += 1
    assert i == len(want), f"{name}: expected {want[i]!r} after {want[:i]} in {texts}"
    assert emu.vehicle.armed is not ends_disarmed
    assert emu.handler_errors == 0
    assert digest == HASHES[name], f"{name}: the tlog changed (behaviour changed)"

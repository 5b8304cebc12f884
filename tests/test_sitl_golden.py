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

# re-recorded when the telemetry phase became 1 (tick 1 sends every stream once, as at boot; phase 0
# had put the first 0.2 Hz HOME_POSITION 5 s in): every message moved one tick earlier in its interval.
# Before that, re-recorded when the battery monitor started sampling at 10 Hz (#14; AP_BattMonitor reads at 10 Hz):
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
    "guided_goto_land": "29768deead91b756eadca5b14b0eb468f3af63308b6dce776c8bbe9d248e3c2f",
    "auto_mission": "29c504fa8f99684c3b8bc2b85d38134c649b6f8a98341659db3e3736b6b45cdf",
    "rtl_phases": "c3b353a8eff9c5e142e9b880a9657630895161ff6455bd0b1eb477787c780b97",
    "stick_modes": "052bbe48f23269e5156c1c5a13164411443167da5682e8348eee1f7bb1760201",
    "rc_failsafe": "754cad2e4072302c168c84d9295f0f675186cf571dc1d2557c3af4ef98fb27b8",
    "rc_receiver_fallback": "bb476d5d4e8b30b5953aa55f73021be133c17368021cf1336ed8568dbc17c337",
    "gcs_failsafe": "f0d92469605c01a31036fd928f87e1dbb96f8cc14e6f6a493ae68cec1c9f32da",
    "battery_failsafe": "5b2167d6eefbe13d5098e14672b23a0e35aa2c7d314192562da674602e8b7988",
    "nogps_attitude": "29628cffb79b2928d57f47499b867aa2816c019f9e3054e1911e724af371e484",
    "px4_offboard": "248b7faa6f36a88332ed19cfd492fccee134f17cf3056d91cc3b683489059215",
    "px4_takeoff_mission_rtl": "3dc0f7fc284ad76003bd02fd931d07f298a581afbd31a139b8c8b86bbaa90af3",
    "px4_sticks": "dbef1b8a68c6593b8957539084748a6ad6a864d3ae743b5c9106e33b894bd74f",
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

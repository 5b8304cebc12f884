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

# re-recorded when every telemetry stream got phase 0 (#14: the messages due on a tick are built back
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
    "guided_goto_land": "b27fe5ff28bed618b90bd111d5a2af21bb7ddbdb1348709824a8522d45b57c45",
    "auto_mission": "79224ff3b2a3d92fb1966581c06ca50eabf3552b5a2268ed2ab6d9294da42c1a",
    "rtl_phases": "423a4aa3680f2422c0deb4dcb55f140b6efa240360ef7a43415c5539f3337e0b",
    "stick_modes": "626165955a20b2cd3023fc7ff772ac7998a908ed195911f353f4af5fc2989dc0",
    "rc_failsafe": "5c2b9422d39aff926dc9361444f29dbf38434f7044606b037cad6803653638c6",
    "rc_receiver_fallback": "479bf0109487134f029511114e9d907e43b2de25dc7ab4da6a6c67898747ad22",
    "gcs_failsafe": "076f0a7fd793ad8af08882925d309dcbc512a76e5ea22e98e65624e09595327c",
    "battery_failsafe": "54166687bf9355e2158ab35baac4f0a0a34ebf3269b65d17c61c7670ca286214",
    "nogps_attitude": "d461b78f09dea7a5c6a20bfb8843372e04712a5ac113f6b262004e228272dd7d",
    "px4_offboard": "62b0107eda7ad665f1d50606a900651788c932d7b86e81363a16f0aa1520dd21",
    "px4_takeoff_mission_rtl": "59c08b3bf12e62a9b2591eee0f989a70249a1845358d19d5716fe2ff5ab3c929",
    "px4_sticks": "d9d004a257da6cb2d79fa022260de7817fd43ff82e52e39ef9175a449098229c",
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

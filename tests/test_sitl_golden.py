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

# re-recorded when the failsafe and battery checks moved from every tick to 10 Hz (#14, vehicle logic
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
    "guided_goto_land": "b6dfff8867681ba0a27e5f4fe59ccf98762a75af510622d19d0ecccec67aee3f",
    "auto_mission": "0a9c1350b7ebcc136f324fc5f44d35068875e32b05d176a51b070f02417f6b1e",
    "rtl_phases": "6faa4bde4c8e84368d9466843eb8cd5ac2cf8666769a6befa25cc8eafa2fda67",
    "stick_modes": "316ac04b4ca6574544108b272ed7da31526ff6839a070e837d871dcf8535a043",
    "rc_failsafe": "89adf732f263d48399f5b3773c14014e42f864d3adf06174375199b06a24c10f",
    "rc_receiver_fallback": "534d0b85c0b9ff951527618d395ee6b29c72efadeaa2b971583471fdfc60f297",
    "gcs_failsafe": "49193d18e87f53fe48adcc1a461005db15275f626f6fa4539bdabaf2d8775597",
    "battery_failsafe": "9419bcddccb66930247bedfa5cce21b2dec1fe35c71f25a772755bd7b203d7ae",
    "nogps_attitude": "fdb2eb35faecd7d1b51fee7a6900964024b8aa7d1a30940768495061618c681c",
    "px4_offboard": "1bad79c7d3acf9c634546efc1adfa1797fbff7f977efd29960a79faf9a430cc0",
    "px4_takeoff_mission_rtl": "70347b72c4276b8cd02e5903ce3d780a8d0b1fa260db31639294e58d64f7a9fe",
    "px4_sticks": "bcb0f386294f960eaca5dbb42836e5bf95bda5b1ef686a6a4ac6fbed4c3b5a16",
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

"""ArduPilot DataFlash (.bin) -> FlightLog, through pymavlink's DFReader.

Messages (ArduCopter names; angles logged in degrees, rates in deg/s, times TimeUS since boot):
- ATT: Roll, Pitch, Yaw (attitude) and DesRoll, DesPitch (attitude references);
- RATE: R, P, Y (body rates) and YDes (yaw-rate reference, body);
- CTUN: ThO, the collective throttle the attitude controller outputs (0..1) = thrust command;
- IMU (instance 0): GyrX..Z (rad/s, body rates when RATE is absent), AccX..Z (specific force);
- XKF1 / NKF1 (EKF core 0): PN, PE, PD, VN, VE, VD;
- RCIN: C1..C14 µs -> commands through a stick map, when ATT/RATE/CTUN lack them;
- MODE -> mode names (pymavlink's tables); ARM (ArmState) or EV (10 armed, 11 disarmed).
"""

from __future__ import annotations

import math
from collections import defaultdict
from pathlib import Path

import numpy as np

from ground.flightlog import FlightLog
from ground.readers import common
from ground.readers.sticks import AXES, StickMap
from models import frames

TYPES = ["ATT", "RATE", "CTUN", "IMU", "XKF1", "NKF1", "RCIN", "MODE", "ARM", "EV"]
EV_ARMED, EV_DISARMED = 10, 11
D2R = math.pi / 180.0


def read_dataflash(path: str | Path, stick_map: StickMap | None = None) -> FlightLog:
    from pymavlink import DFReader

    df = DFReader.DFReader_binary(str(path), zero_time_base=False)
    cols: dict[str, dict[str, list]] = defaultdict(lambda: defaultdict(list))
    mode_t, mode_names, arm_t, arm_v = [], [], [], []
    counts: dict[str, int] = defaultdict(int)
    t_last = 0.0
    while (m := df.recv_match(type=TYPES)) is not None:
        name = m.get_type()
        counts[name] += 1
        t = m.TimeUS * 1e-6
        t_last = max(t_last, t)
        if name == "MODE":
            mode_t.append(t)
            mode_names.append(df.flightmode)
            continue
        if name == "ARM":
            arm_t.append(t), arm_v.append(bool(m.ArmState))
            continue
        if name == "EV":
            if m.Id in (EV_ARMED, EV_DISARMED):
                arm_t.append(t), arm_v.append(m.Id == EV_ARMED)
            continue
        inst = getattr(m, "I", getattr(m, "C", 0))
        if name in ("IMU", "XKF1", "NKF1") and inst != 0:
            continue
        d = cols[name]
        d["t"].append(t)
        for f in m.get_fieldnames():
            d[f].append(getattr(m, f))
    arr = {k: {f: np.asarray(v, float) for f, v in d.items() if f != "Mode"} for k, d in cols.items()}
    b = common.SeriesBuilder()

    def put(sig: str, msg: str, fld: str, scale: float = 1.0) -> None:
        if msg in arr and fld in arr[msg]:
            b.put(sig, arr[msg]["t"], arr[msg][fld] * scale, f"{msg}.{fld}")

    for sig, fld in (("roll_rad", "Roll"), ("pitch_rad", "Pitch"), ("roll_ref_rad", "DesRoll"),
                     ("pitch_ref_rad", "DesPitch")):
        put(sig, "ATT", fld, D2R)
    if "ATT" in arr and "Yaw" in arr["ATT"]:  # ArduPilot logs heading 0..360°
        b.put("yaw_rad", arr["ATT"]["t"], frames.wrap_pi_array(arr["ATT"]["Yaw"] * D2R), "ATT.Yaw")
    for sig, fld in (("p_rad_s", "R"), ("q_rad_s", "P"), ("r_rad_s", "Y"), ("yaw_rate_ref_rad_s", "YDes")):
        put(sig, "RATE", fld, D2R)
    put("thrust_ref_norm", "CTUN", "ThO")
    for sig, fld in (("p_rad_s", "GyrX"), ("q_rad_s", "GyrY"), ("r_rad_s", "GyrZ"),
                     ("fx_frd_m_s2", "AccX"), ("fy_frd_m_s2", "AccY"), ("fz_frd_m_s2", "AccZ")):
        put(sig, "IMU", fld)
    for ekf in ("XKF1", "NKF1"):
        for sig, fld in (("x_ned_m", "PN"), ("y_ned_m", "PE"), ("z_ned_m", "PD"),
                         ("vx_ned_m_s", "VN"), ("vy_ned_m_s", "VE"), ("vz_ned_m_s", "VD")):
            put(sig, ekf, fld)
    sticks = stick_map or StickMap()
    used_sticks = False
    if "RCIN" in arr:
        signal = {"roll": "roll_ref_rad", "pitch": "pitch_ref_rad", "throttle": "thrust_ref_norm",
                  "yaw": "yaw_rate_ref_rad_s"}
        for axis in AXES:
            ch = f"C{sticks.channel(axis)}"
            if not b.has(signal[axis]) and ch in arr["RCIN"]:
                b.put(signal[axis], arr["RCIN"]["t"], sticks.from_pwm(axis, arr["RCIN"][ch]), f"RCIN.{ch} (stick map)")
                used_sticks = True
    common.derive_yaw_rate(b)

    meta = {"source": str(path), "reader": "dataflash", "messages": dict(counts)}
    if used_sticks:
        meta["stick_map"] = sticks.describe()
    segments = []
    if mode_t:
        armed_at = _armed_lookup(arm_t, arm_v)
        if not arm_t:
            meta["notes"] = ["no ARM/EV records: armed state assumed"]
        # a segment per mode change and per arm change
        times = sorted(set(mode_t) | set(arm_t))
        modes = [mode_names[max(0, np.searchsorted(mode_t, t, side="right") - 1)] for t in times]
        segments = common.segments_from_samples(np.array(times), modes, [armed_at(t) for t in times], t_last)
    return common.finish(b, segments, meta)


def _armed_lookup(t: list[float], v: list[bool]):
    def at(x: float) -> bool:
        if not t:
            return True
        i = int(np.searchsorted(t, x, side="right")) - 1
        return v[i] if i >= 0 else not v[0]
    return at

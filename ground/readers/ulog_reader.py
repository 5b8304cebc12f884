"""PX4 ULog (.ulg) -> FlightLog, through pyulog.

Topics (instance 0; PX4 is NED/FRD already, times are µs since boot):
- vehicle_attitude: q (w, x, y, z) -> ZYX Euler; older logs' rollspeed.. as body rates;
- vehicle_angular_velocity xyz (preferred body rates), else sensor_combined gyro_rad;
- vehicle_attitude_setpoint: roll_body, pitch_body, yaw_sp_move_rate (the pilot's yaw-rate
  command), thrust from thrust_body[2] (negative up: -z is the collective) or older `thrust`;
- vehicle_local_position: x, y, z, vx, vy, vz, ax, ay, az, each only while its *_valid flag holds;
- sensor_combined: accelerometer_m_s2 (specific force, FRD) at its own sample time;
- vehicle_status: nav_state, arming_state -> mode segments; vehicle_land_detected -> airborne.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ground.flightlog import FlightLog
from ground.readers import common
from models import frames

PX4_NAV_STATES = {0: "MANUAL", 1: "ALTCTL", 2: "POSCTL", 3: "AUTO_MISSION", 4: "AUTO_LOITER", 5: "AUTO_RTL",
                  7: "AUTO_RTGS", 8: "AUTO_LANDENGFAIL", 9: "AUTO_LANDGPSFAIL", 10: "ACRO", 12: "DESCEND",
                  13: "TERMINATION", 14: "OFFBOARD", 15: "STAB", 17: "AUTO_TAKEOFF", 18: "AUTO_LAND",
                  19: "AUTO_FOLLOW_TARGET", 20: "AUTO_PRECLAND", 21: "ORBIT", 22: "AUTO_VTOL_TAKEOFF"}
ARMING_STATE_ARMED = 2
TOPICS = ("vehicle_attitude", "vehicle_attitude_setpoint", "vehicle_local_position", "sensor_combined",
          "vehicle_status", "vehicle_angular_velocity", "vehicle_land_detected")


def read_ulog(path: str | Path) -> FlightLog:
    try:
        from pyulog import ULog
    except ImportError:
        raise ImportError("reading ULog needs pyulog: pip install 'mavquad[ulog]'") from None
    ulog = ULog(str(path), message_name_filter_list=list(TOPICS))
    topics = {d.name: d.data for d in ulog.data_list if d.multi_id == 0}
    b = common.SeriesBuilder()

    def t_of(d, rel: str | None = None) -> np.ndarray:
        t = d["timestamp"].astype(np.int64)
        if rel and rel in d:
            t = t + d[rel].astype(np.int64)
        return t.astype(float) * 1e-6

    if (d := topics.get("vehicle_attitude")) is not None:
        t = t_of(d)
        q = np.stack([d[f"q[{i}]"] for i in range(4)], axis=-1).astype(float)
        e = frames.euler_from_quat_array(q)
        for k, sig in enumerate(common.EULER):
            b.put(sig, t, e[:, k], "vehicle_attitude.q")
        if (w := topics.get("vehicle_angular_velocity")) is not None:
            tw = t_of(w, None) if "timestamp_sample" not in w else w["timestamp_sample"].astype(float) * 1e-6
            for k, sig in enumerate(("p_rad_s", "q_rad_s", "r_rad_s")):
                b.put(sig, tw, w[f"xyz[{k}]"], f"vehicle_angular_velocity.xyz[{k}]")
        for sig, fld in (("p_rad_s", "rollspeed"), ("q_rad_s", "pitchspeed"), ("r_rad_s", "yawspeed")):
            if fld in d:
                b.put(sig, t, d[fld], f"vehicle_attitude.{fld}")
    if (d := topics.get("vehicle_attitude_setpoint")) is not None:
        t = t_of(d)
        b.put("roll_ref_rad", t, d["roll_body"], "vehicle_attitude_setpoint.roll_body")
        b.put("pitch_ref_rad", t, d["pitch_body"], "vehicle_attitude_setpoint.pitch_body")
        if "yaw_sp_move_rate" in d:
            b.put("yaw_rate_ref_rad_s", t, d["yaw_sp_move_rate"], "vehicle_attitude_setpoint.yaw_sp_move_rate")
        if "thrust_body[2]" in d:
            b.put("thrust_ref_norm", t, -d["thrust_body[2]"].astype(float), "-vehicle_attitude_setpoint.thrust_body[2]")
        elif "thrust" in d:
            b.put("thrust_ref_norm", t, d["thrust"], "vehicle_attitude_setpoint.thrust")
    if (d := topics.get("vehicle_local_position")) is not None:
        t = t_of(d)
        for sigs, flds, valid in ((("x_ned_m", "y_ned_m"), ("x", "y"), "xy_valid"), (("z_ned_m",), ("z",), "z_valid"),
                                  (("vx_ned_m_s", "vy_ned_m_s"), ("vx", "vy"), "v_xy_valid"),
                                  (("vz_ned_m_s",), ("vz",), "v_z_valid"),
                                  (("ax_ned_m_s2", "ay_ned_m_s2", "az_ned_m_s2"), ("ax", "ay", "az"), None)):
            ok = d[valid].astype(bool) if valid and valid in d else np.ones(t.size, bool)
            for sig, fld in zip(sigs, flds):
                if fld in d:
                    b.put(sig, t[ok], d[fld][ok], f"vehicle_local_position.{fld}")
    if (d := topics.get("sensor_combined")) is not None:
        ta = t_of(d, "accelerometer_timestamp_relative")
        for k, sig in enumerate(("fx_frd_m_s2", "fy_frd_m_s2", "fz_frd_m_s2")):
            b.put(sig, ta, d[f"accelerometer_m_s2[{k}]"], f"sensor_combined.accelerometer_m_s2[{k}]")
        tg = t_of(d)
        for k, sig in enumerate(("p_rad_s", "q_rad_s", "r_rad_s")):
            b.put(sig, tg, d[f"gyro_rad[{k}]"], f"sensor_combined.gyro_rad[{k}]")
    common.derive_yaw_rate(b)

    t_end = ulog.last_timestamp * 1e-6
    segments = []
    if (d := topics.get("vehicle_status")) is not None:
        modes = [PX4_NAV_STATES.get(int(n), f"NAV_STATE_{int(n)}") for n in d["nav_state"]]
        armed = list(d["arming_state"].astype(int) == ARMING_STATE_ARMED)
        segments = common.segments_from_samples(t_of(d), modes, armed, t_end)
    meta = {"source": str(path), "reader": "ulog", "start_s": ulog.start_timestamp * 1e-6, "end_s": t_end,
            "topics": sorted({f"{x.name}" for x in ulog.data_list}),
            "vehicle": {k: ulog.msg_info_dict[k] for k in ("sys_name", "ver_hw", "ver_sw") if k in ulog.msg_info_dict}}
    if (d := topics.get("vehicle_land_detected")) is not None:
        t = t_of(d)
        landed = d["landed"].astype(bool)
        # state samples are sparse (on change): airborne from a 'not landed' sample to the next sample
        edges = np.append(t, t_end)
        air: list[list[float]] = []
        for i in np.flatnonzero(~landed):
            if air and air[-1][1] == edges[i]:
                air[-1][1] = float(edges[i + 1])
            else:
                air.append([float(edges[i]), float(edges[i + 1])])
        meta["airborne_intervals_s"] = air
    return common.finish(b, segments, meta)

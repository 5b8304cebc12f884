"""MAVLink message <-> typed values, pure (no pymavlink here; sitl/link.py does the bytes).

A message is `Msg(name, fields)`: the MAVLink name and a mapping of its field names (as
the MAVLink XML spells them) to values. Inputs the vehicle accepts decode into typed
tuples, validated (finite numbers, unit quaternions, known frames), and encode back, so
scripts and tests build them through the same code; `decode_x(encode_x(v)) == v`.
Telemetry encoders turn a VehicleState (NED/FRD, SI) into the message's units.

Frames: MAVLink's local frame is NED and its body frame FRD, the same as VehicleState, so
no conversion happens here except geodetic, which goes through models.frames.
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple, Sequence

from models import frames
from models.vehicle import VehicleState

NAN = float("nan")
UINT16_MAX = 65535


class Msg(NamedTuple):
    name: str
    fields: dict[str, Any]


class Reject(ValueError):
    """An input message that is well formed on the wire but unusable (NaN, bad quaternion...)."""


def _finite(name: str, *values: float) -> None:
    for v in values:
        if not math.isfinite(v):
            raise Reject(f"{name}: non-finite value {v!r}")


def _f(v: Any) -> float:
    return float(v)


# ------------------------------------------------------------------ MAVLink enum values used

MAV_TYPE_QUADROTOR = 2
MAV_TYPE_GCS = 6
MAV_AUTOPILOT_ARDUPILOTMEGA = 3
MAV_AUTOPILOT_PX4 = 12
MAV_MODE_FLAG_CUSTOM_MODE_ENABLED = 1
MAV_MODE_FLAG_GUIDED_ENABLED = 8
MAV_MODE_FLAG_STABILIZE_ENABLED = 16
MAV_MODE_FLAG_MANUAL_INPUT_ENABLED = 64
MAV_MODE_FLAG_SAFETY_ARMED = 128
MAV_STATE_STANDBY, MAV_STATE_ACTIVE, MAV_STATE_CRITICAL = 3, 4, 5

MAV_RESULT_ACCEPTED = 0
MAV_RESULT_TEMPORARILY_REJECTED = 1
MAV_RESULT_DENIED = 2
MAV_RESULT_UNSUPPORTED = 3
MAV_RESULT_FAILED = 4

MAV_LANDED_STATE_ON_GROUND, MAV_LANDED_STATE_IN_AIR = 1, 2
MAV_LANDED_STATE_TAKEOFF, MAV_LANDED_STATE_LANDING = 3, 4

MAV_SEVERITY_CRITICAL, MAV_SEVERITY_ERROR, MAV_SEVERITY_WARNING, MAV_SEVERITY_NOTICE, MAV_SEVERITY_INFO = 2, 3, 4, 5, 6

MAV_FRAME_GLOBAL = 0
MAV_FRAME_LOCAL_NED = 1
MAV_FRAME_MISSION = 2
MAV_FRAME_GLOBAL_RELATIVE_ALT = 3
MAV_FRAME_GLOBAL_INT = 5
MAV_FRAME_GLOBAL_RELATIVE_ALT_INT = 6
MAV_FRAME_LOCAL_OFFSET_NED = 7
MAV_FRAME_BODY_NED = 8
MAV_FRAME_BODY_OFFSET_NED = 9
MAV_FRAME_BODY_FRD = 12
LOCAL_FRAMES = (MAV_FRAME_LOCAL_NED, MAV_FRAME_LOCAL_OFFSET_NED, MAV_FRAME_BODY_NED,
                MAV_FRAME_BODY_OFFSET_NED, MAV_FRAME_BODY_FRD)
GLOBAL_FRAMES = (MAV_FRAME_GLOBAL, MAV_FRAME_GLOBAL_RELATIVE_ALT, MAV_FRAME_GLOBAL_INT,
                 MAV_FRAME_GLOBAL_RELATIVE_ALT_INT)

# SYS_STATUS onboard_control_sensors_* bits (MAV_SYS_STATUS_SENSOR)
SENSOR_GYRO, SENSOR_ACCEL, SENSOR_MAG, SENSOR_BARO, SENSOR_GPS = 1, 2, 4, 8, 32
SENSOR_RATE_CONTROL, SENSOR_ATTITUDE_STAB, SENSOR_YAW_POSITION = 1024, 2048, 4096
SENSOR_Z_CONTROL, SENSOR_XY_CONTROL, SENSOR_MOTOR_OUTPUTS = 8192, 16384, 32768
SENSOR_RC_RECEIVER, SENSOR_AHRS, SENSOR_BATTERY = 65536, 0x200000, 0x2000000
SENSOR_PREARM_CHECK = 0x10000000
SENSOR_GEOFENCE = 0x100000  # not present; reported healthy so GCSs (MAVProxy) see no "fence breach"

# SET_ATTITUDE_TARGET type_mask
ATT_IGNORE_ROLL_RATE, ATT_IGNORE_PITCH_RATE, ATT_IGNORE_YAW_RATE = 1, 2, 4
ATT_THRUST_BODY_SET, ATT_IGNORE_THROTTLE, ATT_IGNORE_ATTITUDE = 32, 64, 128

# SET_POSITION_TARGET_* type_mask
POS_IGNORE_X, POS_IGNORE_Y, POS_IGNORE_Z = 1, 2, 4
POS_IGNORE_VX, POS_IGNORE_VY, POS_IGNORE_VZ = 8, 16, 32
POS_IGNORE_AX, POS_IGNORE_AY, POS_IGNORE_AZ = 64, 128, 256
POS_FORCE_SET, POS_IGNORE_YAW, POS_IGNORE_YAW_RATE = 512, 1024, 2048

MAV_MISSION_ACCEPTED, MAV_MISSION_ERROR, MAV_MISSION_UNSUPPORTED_FRAME = 0, 1, 2
MAV_MISSION_UNSUPPORTED, MAV_MISSION_NO_SPACE, MAV_MISSION_INVALID = 3, 4, 5
MAV_MISSION_INVALID_PARAM7, MAV_MISSION_INVALID_SEQUENCE = 12, 13
MAV_MISSION_DENIED, MAV_MISSION_OPERATION_CANCELLED = 14, 15

MAV_PARAM_TYPE_UINT8, MAV_PARAM_TYPE_INT8, MAV_PARAM_TYPE_UINT16 = 1, 2, 3
MAV_PARAM_TYPE_INT16, MAV_PARAM_TYPE_UINT32, MAV_PARAM_TYPE_INT32 = 4, 5, 6
MAV_PARAM_TYPE_REAL32 = 9

# MAV_PROTOCOL_CAPABILITY bits the emulator implements
CAP_MISSION_FLOAT, CAP_MISSION_INT, CAP_COMMAND_INT = 1, 4, 8
CAP_PARAM_ENCODE_BYTEWISE, CAP_SET_ATTITUDE_TARGET, CAP_SET_POSITION_TARGET_LOCAL_NED = 16, 64, 128
CAP_MAVLINK2, CAP_PARAM_ENCODE_C_CAST = 8192, 131072

# MAVFTP (FILE_TRANSFER_PROTOCOL payload)
FTP_OPCODE_NAK = 129
FTP_ERR_FAIL, FTP_ERR_UNKNOWN_COMMAND = 1, 9


# ------------------------------------------------------------------ inputs (decode + encode)

class RcOverride(NamedTuple):
    """Raw channel values 1..18 exactly as sent (0 / 65535 / 65534 keep their meaning)."""

    channels: tuple[int, ...]
    target_system: int = 0
    target_component: int = 0


def decode_rc_override(f: dict[str, Any]) -> RcOverride:
    ch = tuple(int(f.get(f"chan{i}_raw", 0)) for i in range(1, 19))
    return RcOverride(ch, int(f["target_system"]), int(f["target_component"]))


def encode_rc_override(v: RcOverride) -> Msg:
    ch = list(v.channels) + [0] * (18 - len(v.channels))
    fields = {"target_system": v.target_system, "target_component": v.target_component}
    fields.update({f"chan{i + 1}_raw": int(ch[i]) for i in range(18)})
    return Msg("RC_CHANNELS_OVERRIDE", fields)


class ManualControl(NamedTuple):
    """x pitch (forward +), y roll (right +), z throttle 0..1000, r yaw (right +); -1000..1000."""

    x: int
    y: int
    z: int
    r: int
    buttons: int = 0
    target: int = 0


def decode_manual_control(f: dict[str, Any]) -> ManualControl:
    return ManualControl(int(f["x"]), int(f["y"]), int(f["z"]), int(f["r"]), int(f["buttons"]), int(f["target"]))


def encode_manual_control(v: ManualControl) -> Msg:
    return Msg("MANUAL_CONTROL", {"target": v.target, "x": v.x, "y": v.y, "z": v.z, "r": v.r,
                                  "buttons": v.buttons})


class AttitudeTarget(NamedTuple):
    type_mask: int
    q_wxyz: tuple[float, float, float, float]
    body_rates_frd_rad_s: tuple[float, float, float]
    thrust: float
    target_system: int = 0
    target_component: int = 0
    time_boot_ms: int = 0
    thrust_body: tuple[float, float, float] | None = None  # MAVLink extension; absent in older dialects


def decode_attitude_target(f: dict[str, Any]) -> AttitudeTarget:
    mask = int(f["type_mask"])
    q = tuple(_f(x) for x in f["q"])
    rates = (_f(f["body_roll_rate"]), _f(f["body_pitch_rate"]), _f(f["body_yaw_rate"]))
    thrust = _f(f["thrust"])
    if not mask & ATT_IGNORE_ATTITUDE:
        _finite("SET_ATTITUDE_TARGET.q", *q)
        n = math.sqrt(sum(x * x for x in q))
        if abs(n - 1.0) > 1e-3:
            raise Reject(f"SET_ATTITUDE_TARGET.q norm {n:.6f} is not 1 within 1e-3")
    for bit, name, r in zip((ATT_IGNORE_ROLL_RATE, ATT_IGNORE_PITCH_RATE, ATT_IGNORE_YAW_RATE),
                            ("body_roll_rate", "body_pitch_rate", "body_yaw_rate"), rates):
        if not mask & bit:
            _finite(f"SET_ATTITUDE_TARGET.{name}", r)
    if not mask & ATT_IGNORE_THROTTLE:
        _finite("SET_ATTITUDE_TARGET.thrust", thrust)
        if not -1.0 <= thrust <= 1.0:
            raise Reject(f"SET_ATTITUDE_TARGET.thrust {thrust} outside -1..1")
    tb = f.get("thrust_body")
    thrust_body = tuple(_f(x) for x in tb) if tb is not None else None
    if mask & ATT_THRUST_BODY_SET and thrust_body is not None:
        _finite("SET_ATTITUDE_TARGET.thrust_body", *thrust_body)
    return AttitudeTarget(mask, q, rates, thrust, int(f["target_system"]), int(f["target_component"]),
                          int(f["time_boot_ms"]), thrust_body)


def encode_attitude_target_cmd(v: AttitudeTarget) -> Msg:
    return Msg("SET_ATTITUDE_TARGET", {
        "time_boot_ms": v.time_boot_ms, "target_system": v.target_system, "target_component": v.target_component,
        "type_mask": v.type_mask, "q": list(v.q_wxyz), "body_roll_rate": v.body_rates_frd_rad_s[0],
        "body_pitch_rate": v.body_rates_frd_rad_s[1], "body_yaw_rate": v.body_rates_frd_rad_s[2],
        "thrust": v.thrust})


class PositionTargetLocal(NamedTuple):
    frame: int
    type_mask: int
    pos_m: tuple[float, float, float]
    vel_m_s: tuple[float, float, float]
    acc_m_s2: tuple[float, float, float]
    yaw_rad: float
    yaw_rate_rad_s: float
    target_system: int = 0
    target_component: int = 0
    time_boot_ms: int = 0


POSITION_LIMIT_M = 100_000.0  # a local target further than this is a client bug, not a flight
SPEED_LIMIT_M_S = 1000.0


def decode_position_target_local(f: dict[str, Any]) -> PositionTargetLocal:
    frame, mask = int(f["coordinate_frame"]), int(f["type_mask"])
    if frame not in LOCAL_FRAMES:
        raise Reject(f"SET_POSITION_TARGET_LOCAL_NED: unsupported frame {frame}")
    pos = (_f(f["x"]), _f(f["y"]), _f(f["z"]))
    vel = (_f(f["vx"]), _f(f["vy"]), _f(f["vz"]))
    acc = (_f(f["afx"]), _f(f["afy"]), _f(f["afz"]))
    for bits, vec, name, lim in (((POS_IGNORE_X, POS_IGNORE_Y, POS_IGNORE_Z), pos, "position", POSITION_LIMIT_M),
                                 ((POS_IGNORE_VX, POS_IGNORE_VY, POS_IGNORE_VZ), vel, "velocity", SPEED_LIMIT_M_S)):
        for bit, v in zip(bits, vec):
            if not mask & bit:
                _finite(f"SET_POSITION_TARGET_LOCAL_NED.{name}", v)
                if abs(v) > lim:
                    raise Reject(f"SET_POSITION_TARGET_LOCAL_NED.{name} {v} beyond {lim}")
    yaw, yaw_rate = _f(f["yaw"]), _f(f["yaw_rate"])
    if not mask & POS_IGNORE_YAW:
        _finite("SET_POSITION_TARGET_LOCAL_NED.yaw", yaw)
    if not mask & POS_IGNORE_YAW_RATE:
        _finite("SET_POSITION_TARGET_LOCAL_NED.yaw_rate", yaw_rate)
    return PositionTargetLocal(frame, mask, pos, vel, acc, yaw, yaw_rate, int(f["target_system"]),
                               int(f["target_component"]), int(f["time_boot_ms"]))


def encode_position_target_local(v: PositionTargetLocal) -> Msg:
    return Msg("SET_POSITION_TARGET_LOCAL_NED", {
        "time_boot_ms": v.time_boot_ms, "target_system": v.target_system, "target_component": v.target_component,
        "coordinate_frame": v.frame, "type_mask": v.type_mask, "x": v.pos_m[0], "y": v.pos_m[1], "z": v.pos_m[2],
        "vx": v.vel_m_s[0], "vy": v.vel_m_s[1], "vz": v.vel_m_s[2], "afx": v.acc_m_s2[0], "afy": v.acc_m_s2[1],
        "afz": v.acc_m_s2[2], "yaw": v.yaw_rad, "yaw_rate": v.yaw_rate_rad_s})


class Command(NamedTuple):
    """COMMAND_LONG or COMMAND_INT. params[4:6] hold x, y: floats for COMMAND_LONG, the
    raw integers for COMMAND_INT (degE7 in global frames). NaN means "unset"."""

    command: int
    params: tuple[float, float, float, float, float, float, float]
    is_int: bool = False
    frame: int = MAV_FRAME_GLOBAL_RELATIVE_ALT
    target_system: int = 0
    target_component: int = 0
    confirmation: int = 0

    def param(self, i: int, default: float = NAN) -> float:
        """Param i (1-based); `default` when it is NaN (unset)."""
        v = self.params[i - 1]
        return default if v != v else v


def decode_command_long(f: dict[str, Any]) -> Command:
    p = tuple(_f(f[f"param{i}"]) for i in range(1, 8))
    return Command(int(f["command"]), p, False, MAV_FRAME_GLOBAL_RELATIVE_ALT, int(f["target_system"]),
                   int(f["target_component"]), int(f["confirmation"]))


def decode_command_int(f: dict[str, Any]) -> Command:
    p = (_f(f["param1"]), _f(f["param2"]), _f(f["param3"]), _f(f["param4"]), float(int(f["x"])),
         float(int(f["y"])), _f(f["z"]))
    return Command(int(f["command"]), p, True, int(f["frame"]), int(f["target_system"]), int(f["target_component"]))


def encode_command(v: Command) -> Msg:
    p = v.params
    if v.is_int:
        return Msg("COMMAND_INT", {"target_system": v.target_system, "target_component": v.target_component,
                                   "frame": v.frame, "command": v.command, "current": 0, "autocontinue": 0,
                                   "param1": p[0], "param2": p[1], "param3": p[2], "param4": p[3],
                                   "x": int(p[4]), "y": int(p[5]), "z": p[6]})
    fields = {"target_system": v.target_system, "target_component": v.target_component, "command": v.command,
              "confirmation": v.confirmation}
    fields.update({f"param{i + 1}": p[i] for i in range(7)})
    return Msg("COMMAND_LONG", fields)


class MissionItem(NamedTuple):
    """One mission item, stored as MISSION_ITEM_INT carries it (x, y degE7 in global frames)."""

    seq: int
    frame: int
    command: int
    params: tuple[float, float, float, float]
    x: int
    y: int
    z: float
    autocontinue: int = 1
    current: int = 0
    mission_type: int = 0


def decode_mission_item(f: dict[str, Any], is_int: bool) -> MissionItem:
    frame = int(f["frame"])
    params = tuple(_f(f[f"param{i}"]) for i in range(1, 5))
    z = _f(f["z"])
    if is_int:
        x, y = int(f["x"]), int(f["y"])
    else:  # MISSION_ITEM carries float degrees in global frames; store degE7 like the INT form
        xf, yf = _f(f["x"]), _f(f["y"])
        _finite("MISSION_ITEM.x/y", xf, yf)
        scale = 1e7 if frame in GLOBAL_FRAMES else 1e4
        x, y = int(round(xf * scale)), int(round(yf * scale))
    return MissionItem(int(f["seq"]), frame, int(f["command"]), params, x, y, z, int(f["autocontinue"]),
                       int(f["current"]), int(f.get("mission_type", 0)))


def encode_mission_item_int(v: MissionItem, target_system: int = 0, target_component: int = 0) -> Msg:
    return Msg("MISSION_ITEM_INT", {
        "target_system": target_system, "target_component": target_component, "seq": v.seq, "frame": v.frame,
        "command": v.command, "current": v.current, "autocontinue": v.autocontinue, "param1": v.params[0],
        "param2": v.params[1], "param3": v.params[2], "param4": v.params[3], "x": v.x, "y": v.y, "z": v.z,
        "mission_type": v.mission_type})


def encode_mission_item_float(v: MissionItem, target_system: int = 0, target_component: int = 0) -> Msg:
    scale = 1e7 if v.frame in GLOBAL_FRAMES else 1e4
    f = encode_mission_item_int(v, target_system, target_component).fields
    f.update(x=v.x / scale, y=v.y / scale)
    return Msg("MISSION_ITEM", f)


class ParamSet(NamedTuple):
    param_id: str
    value: float  # the wire float (personality decodes integer types)
    param_type: int
    target_system: int = 0
    target_component: int = 0


def decode_param_set(f: dict[str, Any]) -> ParamSet:
    pid = f["param_id"]
    if isinstance(pid, (bytes, bytearray)):
        pid = pid.split(b"\0", 1)[0].decode("ascii", "replace")
    return ParamSet(str(pid), _f(f["param_value"]), int(f["param_type"]), int(f["target_system"]),
                    int(f["target_component"]))


def encode_param_set(v: ParamSet) -> Msg:
    return Msg("PARAM_SET", {"target_system": v.target_system, "target_component": v.target_component,
                             "param_id": v.param_id, "param_value": v.value, "param_type": v.param_type})


def param_id_text(raw: Any) -> str:
    if isinstance(raw, (bytes, bytearray)):
        raw = raw.split(b"\0", 1)[0].decode("ascii", "replace")
    return str(raw).split("\0", 1)[0]


# ------------------------------------------------------------------ replies and telemetry

def command_ack(command: int, result: int, target_system: int, target_component: int) -> Msg:
    return Msg("COMMAND_ACK", {"command": command, "result": result, "progress": 0, "result_param2": 0,
                               "target_system": target_system, "target_component": target_component})


def statustext(severity: int, text: str) -> Msg:
    return Msg("STATUSTEXT", {"severity": severity, "text": text[:50], "id": 0, "chunk_seq": 0})


def heartbeat(autopilot: int, base_mode: int, custom_mode: int, system_status: int) -> Msg:
    return Msg("HEARTBEAT", {"type": MAV_TYPE_QUADROTOR, "autopilot": autopilot, "base_mode": base_mode,
                             "custom_mode": custom_mode, "system_status": system_status, "mavlink_version": 3})


def param_value(name: str, wire_value: float, param_type: int, count: int, index: int) -> Msg:
    return Msg("PARAM_VALUE", {"param_id": name, "param_value": wire_value, "param_type": param_type,
                               "param_count": count, "param_index": index})


def ftp_nak(request_payload: Sequence[int], target_system: int, target_component: int,
            error: int = FTP_ERR_UNKNOWN_COMMAND) -> Msg:
    """NAK a MAVFTP request: this vehicle has no file system (clients fall back to PARAM_*)."""
    req = list(request_payload) + [0] * 12
    seq = (req[0] | (req[1] << 8)) + 1
    payload = [0] * 251
    payload[0], payload[1] = seq & 0xFF, (seq >> 8) & 0xFF
    payload[2] = req[2]  # session
    payload[3] = FTP_OPCODE_NAK
    payload[4] = 1  # data size: the error code
    payload[5] = req[3]  # the request's opcode
    payload[12] = error
    return Msg("FILE_TRANSFER_PROTOCOL", {"target_network": 0, "target_system": target_system,
                                          "target_component": target_component, "payload": payload})


def heading_cdeg(yaw_rad: float) -> int:
    return round(math.degrees(yaw_rad) * 100.0) % 36000  # round() of a float is an int


def gps_raw_int(time_us: int, s: VehicleState, home: frames.Vec3, offset_ned_m: frames.Vec3) -> Msg:
    q, o = s.pos_ned_m, offset_ned_m
    lat, lon, alt = frames.ned_to_geodetic((q[0] + o[0], q[1] + o[1], q[2] + o[2]), home)
    vn, ve, _ = s.vel_ned_m_s
    speed = math.hypot(vn, ve)
    cog = heading_cdeg(math.atan2(ve, vn)) if speed > 0.2 else 0
    return Msg("GPS_RAW_INT", {
        "time_usec": time_us, "fix_type": 3, "lat": int(round(lat * 1e7)), "lon": int(round(lon * 1e7)),
        "alt": int(round(alt * 1000.0)), "eph": 70, "epv": 120, "vel": int(round(speed * 100.0)), "cog": cog,
        "satellites_visible": 12, "alt_ellipsoid": int(round(alt * 1000.0)), "h_acc": 500, "v_acc": 800,
        "vel_acc": 200, "hdg_acc": 0, "yaw": 0})


EARTH_FIELD_NED_GAUSS = (0.21, -0.01, 0.43)  # mid-latitude field; only its direction matters


def pressure_hpa(alt_amsl_m: float) -> float:
    """International standard atmosphere, troposphere."""
    return 1013.25 * (1.0 - 2.25577e-5 * alt_amsl_m) ** 5.25588


def rc_channels(time_ms: int, pwm: Sequence[int], rssi: int) -> Msg:
    ch = list(pwm)[:18] + [UINT16_MAX] * (18 - min(18, len(pwm)))
    fields = {"time_boot_ms": time_ms, "chancount": len(pwm), "rssi": rssi}
    fields.update({f"chan{i + 1}_raw": int(ch[i]) for i in range(18)})
    return Msg("RC_CHANNELS", fields)


def battery_status(voltage_v: float, current_a: float, consumed_mah: float, remaining_pct: int, cells: int) -> Msg:
    mv = int(round(voltage_v * 1000.0 / cells))
    return Msg("BATTERY_STATUS", {
        "id": 0, "battery_function": 0, "type": 1, "temperature": 2500,
        "voltages": [mv] * cells + [UINT16_MAX] * (10 - cells), "current_battery": int(round(current_a * 100.0)),
        "current_consumed": int(consumed_mah), "energy_consumed": -1, "battery_remaining": remaining_pct,
        "time_remaining": 0, "charge_state": 1, "voltages_ext": [0, 0, 0, 0], "mode": 0, "fault_bitmask": 0})


def home_position(home: frames.Vec3, time_us: int) -> Msg:
    return Msg("HOME_POSITION", {
        "latitude": int(round(home[0] * 1e7)), "longitude": int(round(home[1] * 1e7)),
        "altitude": int(round(home[2] * 1000.0)), "x": 0.0, "y": 0.0, "z": 0.0, "q": [1.0, 0.0, 0.0, 0.0],
        "approach_x": 0.0, "approach_y": 0.0, "approach_z": 0.0, "time_usec": time_us})


def extended_sys_state(landed_state: int) -> Msg:
    return Msg("EXTENDED_SYS_STATE", {"vtol_state": 0, "landed_state": landed_state})


def system_time(unix_us: int, time_ms: int) -> Msg:
    return Msg("SYSTEM_TIME", {"time_unix_usec": unix_us, "time_boot_ms": time_ms})


def timesync(tc1: int, ts1: int) -> Msg:
    return Msg("TIMESYNC", {"tc1": tc1, "ts1": ts1})


def sys_status(present: int, enabled: int, health: int, load_permille: int, voltage_v: float, current_a: float,
               remaining_pct: int, drop_rate_cpct: int, errors: Sequence[int]) -> Msg:
    e = [min(UINT16_MAX, int(x)) for x in errors] + [0] * 5
    return Msg("SYS_STATUS", {
        "onboard_control_sensors_present": present, "onboard_control_sensors_enabled": enabled,
        "onboard_control_sensors_health": health, "load": load_permille,
        "voltage_battery": int(round(voltage_v * 1000.0)), "current_battery": int(round(current_a * 100.0)),
        "battery_remaining": remaining_pct, "drop_rate_comm": drop_rate_cpct, "errors_comm": e[0],
        "errors_count1": e[1], "errors_count2": e[2], "errors_count3": e[3], "errors_count4": e[4]})


def autopilot_version(capabilities: int, flight_sw_version: int, uid: int) -> Msg:
    return Msg("AUTOPILOT_VERSION", {
        "capabilities": capabilities, "flight_sw_version": flight_sw_version, "middleware_sw_version": 0,
        "os_sw_version": 0, "board_version": 0, "flight_custom_version": [0] * 8,
        "middleware_custom_version": [0] * 8, "os_custom_version": [0] * 8, "vendor_id": 0, "product_id": 0,
        "uid": uid, "uid2": [0] * 18})


def message_interval(msg_id: int, interval_us: int) -> Msg:
    return Msg("MESSAGE_INTERVAL", {"message_id": msg_id, "interval_us": interval_us})


def mission_count(count: int, ts: int, tc: int, mission_type: int = 0) -> Msg:
    return Msg("MISSION_COUNT", {"target_system": ts, "target_component": tc, "count": count,
                                 "mission_type": mission_type})


def mission_request_int(seq: int, ts: int, tc: int, mission_type: int = 0) -> Msg:
    return Msg("MISSION_REQUEST_INT", {"target_system": ts, "target_component": tc, "seq": seq,
                                       "mission_type": mission_type})


def mission_ack(result: int, ts: int, tc: int, mission_type: int = 0) -> Msg:
    return Msg("MISSION_ACK", {"target_system": ts, "target_component": tc, "type": result,
                               "mission_type": mission_type})


def mission_current(seq: int, total: int) -> Msg:
    return Msg("MISSION_CURRENT", {"seq": seq, "total": total, "mission_state": 0, "mission_mode": 0})


def mission_item_reached(seq: int) -> Msg:
    return Msg("MISSION_ITEM_REACHED", {"seq": seq})

"""Pure parts of the emulator: codec both ways (through the real wire bytes), parameter
encodings, personality modes, clock pacing, scheduler, config, sticks."""

from __future__ import annotations

import math
import struct

import pytest

from models import frames
from models.schema import SchemaError
from models.vehicle import VehicleState
from sitl import codec, telemetry_compose as compose
from sitl.clock import Clock
from sitl.config import DEFAULT_CONFIG_PATH, Endpoint, load_config, with_overrides
from sitl.link import LinkStats, Packer, Parser
from sitl.personality import ARDUPILOT, PX4, Mode
from sitl.sticks import Sticks
from sitl.telemetry import Scheduler
from sitl.wire import WirePacker

NAN = float("nan")


def wire(msg: codec.Msg) -> codec.Msg:
    """Msg -> MAVLink 2 bytes -> Msg, as the link does."""
    (out, _s, _c, _raw), = Parser(LinkStats()).parse(Packer(255, 190).pack(msg))
    return out


def f32(x: float) -> float:
    return struct.unpack("<f", struct.pack("<f", x))[0]


def test_rc_override_round_trip():
    v = codec.RcOverride(tuple([1000, 2000, 1500, 0, 65535] + [1234] * 13), 1, 1)
    assert codec.decode_rc_override(wire(codec.encode_rc_override(v)).fields) == v


def test_manual_control_round_trip():
    v = codec.ManualControl(-1000, 500, 700, 32767, 3, 1)
    assert codec.decode_manual_control(wire(codec.encode_manual_control(v)).fields) == v


def test_attitude_target_round_trip_and_validation():
    q = tuple(f32(x) for x in frames.quat_from_euler(0.1, -0.2, 0.3))
    v = codec.AttitudeTarget(codec.ATT_IGNORE_ROLL_RATE, q, (0.0, f32(0.5), f32(-0.25)), f32(0.6), 1, 1, 1234)
    assert codec.decode_attitude_target(wire(codec.encode_attitude_target_cmd(v)).fields) == v
    with pytest.raises(codec.Reject, match="norm"):
        codec.decode_attitude_target(codec.encode_attitude_target_cmd(v._replace(q_wxyz=(1.0, 0.1, 0, 0))).fields)
    with pytest.raises(codec.Reject):
        codec.decode_attitude_target(codec.encode_attitude_target_cmd(v._replace(thrust=NAN)).fields)
    # ignored fields may carry anything
    ok = v._replace(type_mask=codec.ATT_IGNORE_ATTITUDE | codec.ATT_IGNORE_THROTTLE | 7, q_wxyz=(NAN,) * 4, thrust=NAN)
    assert codec.decode_attitude_target(codec.encode_attitude_target_cmd(ok).fields).type_mask == ok.type_mask


def test_position_target_round_trip_and_validation():
    v = codec.PositionTargetLocal(codec.MAV_FRAME_LOCAL_NED, 0b110111111000, (1.5, -2.0, -5.0), (0.0, 0.0, 0.0),
                                  (0.0, 0.0, 0.0), 0.0, 0.0, 1, 1, 7)
    assert codec.decode_position_target_local(wire(codec.encode_position_target_local(v)).fields) == v
    with pytest.raises(codec.Reject):
        codec.decode_position_target_local(codec.encode_position_target_local(v._replace(pos_m=(math.inf, 0, 0))).fields)
    with pytest.raises(codec.Reject, match="frame"):
        codec.decode_position_target_local(codec.encode_position_target_local(v._replace(frame=0)).fields)


def test_command_round_trip_long_and_int():
    c = codec.Command(400, (1.0, 21196.0, NAN, 0.0, 0.0, 0.0, 0.0), False, codec.MAV_FRAME_GLOBAL_RELATIVE_ALT, 1, 1)
    back = codec.decode_command_long(wire(codec.encode_command(c)).fields)
    assert back.command == 400 and back.params[:2] == (1.0, 21196.0) and math.isnan(back.params[2])
    assert back.param(3, 7.0) == 7.0
    ci = codec.Command(192, (-1.0, 1.0, 0.0, NAN, 387369460.0, -91426850.0, 10.0), True,
                       codec.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, 1, 1)
    back = codec.decode_command_int(wire(codec.encode_command(ci)).fields)
    assert back.params[4:6] == (387369460.0, -91426850.0) and back.frame == ci.frame and back.is_int


def test_mission_item_round_trip_int_and_float():
    it = codec.MissionItem(3, codec.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, 16, (2.0, 0.0, 0.0, 0.0), 387369460,
                           -91426850, 5.0)
    assert codec.decode_mission_item(wire(codec.encode_mission_item_int(it, 1, 1)).fields, True) == it
    itf = it._replace(frame=codec.MAV_FRAME_GLOBAL_RELATIVE_ALT)
    back = codec.decode_mission_item(wire(codec.encode_mission_item_float(itf, 1, 1)).fields, False)
    assert abs(back.x - itf.x) <= 10 and abs(back.y - itf.y) <= 10  # float32 degrees: ~1 cm


def test_param_set_round_trip():
    v = codec.ParamSet("RCMAP_ROLL", 2.0, codec.MAV_PARAM_TYPE_INT8, 1, 1)
    assert codec.decode_param_set(wire(codec.encode_param_set(v)).fields) == v


def wire_values(name: str, values: tuple) -> codec.Msg:
    """Struct arguments in wire order -> MAVLink 2 bytes -> Msg."""
    (out, _s, _c, _raw), = Parser(LinkStats()).parse(WirePacker(255, 190).pack_values(name, values))
    return out


def test_telemetry_encoders_carry_the_state():
    home = (38.7, -9.1, 100.0)
    s = VehicleState(pos_ned_m=(10.0, -5.0, -20.0), vel_ned_m_s=(1.0, 2.0, -0.5),
                     q_wxyz=frames.quat_from_euler(0.1, -0.05, 1.0), omega_frd_rad_s=(0.01, 0.02, 0.03))
    e = s.euler_rad
    att = wire_values("ATTITUDE", compose.attitude(1000, s, e)).fields
    assert att["roll"] == pytest.approx(0.1, abs=1e-6) and att["yaw"] == pytest.approx(1.0, abs=1e-6)
    assert (att["rollspeed"], att["yawspeed"]) == pytest.approx((0.01, 0.03))
    aq = wire_values("ATTITUDE_QUATERNION", compose.attitude_quaternion(1000, s)).fields
    assert (aq["q1"], aq["q4"]) == pytest.approx((s.q_wxyz[0], s.q_wxyz[3]), abs=1e-7)
    g = wire_values("GLOBAL_POSITION_INT", compose.global_position_int(1000, s, e, home)).fields
    ned = frames.geodetic_to_ned(g["lat"] / 1e7, g["lon"] / 1e7, g["alt"] / 1000, home)
    assert ned == pytest.approx(s.pos_ned_m, abs=0.02)
    assert g["relative_alt"] == 20000 and (g["vx"], g["vy"], g["vz"]) == (100, 200, -50)
    assert g["hdg"] == round(math.degrees(1.0) * 100)
    lp = wire_values("LOCAL_POSITION_NED", compose.local_position_ned(5, s)).fields
    assert (lp["x"], lp["y"], lp["z"]) == (10.0, -5.0, -20.0)
    hud = wire_values("VFR_HUD", compose.vfr_hud(s, e, 120.0, 45)).fields
    assert hud["climb"] == pytest.approx(0.5) and hud["throttle"] == 45
    imu = wire_values("HIGHRES_IMU", compose.highres_imu(1, s, 120.0, (0, 0, 0), (0.5, 0, 0))).fields
    f = s.specific_force_frd_m_s2
    assert (imu["xacc"], imu["zacc"]) == pytest.approx((f[0] + 0.5, f[2]), abs=1e-5)
    assert imu["abs_pressure"] == pytest.approx(998.9, abs=0.5) and imu["pressure_alt"] == 120.0
    mag_ned = frames.quat_rotate(s.q_wxyz, (imu["xmag"], imu["ymag"], imu["zmag"]))
    assert mag_ned == pytest.approx(codec.EARTH_FIELD_NED_GAUSS, abs=1e-6)
    tgt = wire_values("ATTITUDE_TARGET", compose.attitude_target(7, 0.2, -0.1, 1.0, 0.3, 0.55)).fields
    q = tgt["q"]
    assert frames.euler_from_quat(tuple(q)) == pytest.approx((0.2, -0.1, 1.0), abs=1e-6)
    assert (tgt["body_yaw_rate"], tgt["thrust"]) == pytest.approx((0.3, 0.55))
    assert tgt["type_mask"] == codec.ATT_IGNORE_ROLL_RATE | codec.ATT_IGNORE_PITCH_RATE
    servo = wire_values("SERVO_OUTPUT_RAW", compose.servo_output_raw(2**32 + 5, [1100 + i for i in range(10)])).fields
    assert servo["time_usec"] == 5 and servo["port"] == 0
    assert [servo[f"servo{i}_raw"] for i in range(1, 17)] == [1100 + i for i in range(10)] + [0] * 6


def test_ftp_nak_answers_the_request():
    req = [7, 0, 3, 4] + [0] * 247  # seq 7, session 3, opcode 4 (OpenFileRO)
    nak = wire(codec.ftp_nak(req, 255, 190)).fields["payload"]
    assert (nak[0] | nak[1] << 8, nak[2], nak[3], nak[5]) == (8, 3, codec.FTP_OPCODE_NAK, 4)


@pytest.mark.parametrize("value,ptype", [(3, codec.MAV_PARAM_TYPE_INT8), (255, codec.MAV_PARAM_TYPE_INT16),
                                         (-7, codec.MAV_PARAM_TYPE_INT32), (0.25, codec.MAV_PARAM_TYPE_REAL32)])
def test_param_encodings(value, ptype):
    assert ARDUPILOT.encode_param(value, ptype) == float(value)  # C cast
    w = PX4.encode_param(value, PX4.param_type(ptype))
    if ptype != codec.MAV_PARAM_TYPE_REAL32:
        assert struct.unpack("<i", struct.pack("<f", w))[0] == value  # the integer's own bytes
    assert PX4.decode_param(f32(w), PX4.param_type(ptype)) == value
    assert PX4.param_type(codec.MAV_PARAM_TYPE_INT8) == codec.MAV_PARAM_TYPE_INT32


def test_personality_modes():
    assert [ARDUPILOT.custom_mode(m) for m in (Mode.STABILIZE, Mode.ALT_HOLD, Mode.AUTO, Mode.GUIDED, Mode.LOITER,
                                               Mode.RTL, Mode.LAND, Mode.GUIDED_NOGPS)] == [0, 2, 3, 4, 5, 6, 9, 20]
    assert PX4.custom_mode(Mode.GUIDED) == 6 << 16
    assert PX4.custom_mode(Mode.HOLD) == (4 << 16) | (3 << 24)
    assert PX4.custom_mode(Mode.AUTO) == (4 << 16) | (4 << 24)
    assert PX4.custom_mode(Mode.RTL) == (4 << 16) | (5 << 24)
    for m in Mode:
        assert PX4.decode_mode(PX4.custom_mode(m)) == PX4.report_mode(m)
        assert ARDUPILOT.decode_mode(ARDUPILOT.custom_mode(m)) == ARDUPILOT.report_mode(m)
    assert PX4.decode_mode(4, 4) == Mode.AUTO  # DO_SET_MODE form: main, sub apart
    assert ARDUPILOT.decode_mode(99) is None
    assert ARDUPILOT.capabilities() & codec.CAP_PARAM_ENCODE_C_CAST
    assert PX4.capabilities() & codec.CAP_PARAM_ENCODE_BYTEWISE


class FakeTime:
    def __init__(self):
        self.now = 100.0
        self.slept = []

    def __call__(self):
        return self.now

    def sleep(self, s):
        self.slept.append(s)
        self.now += s


def test_clock_sleep_debt_has_no_drift():
    ft = FakeTime()
    c = Clock(400.0, 1.0, now_fn=ft, sleep_fn=ft.sleep)
    c.start()
    for k in range(4000):
        ft.now += 0.001 if k % 2 else 0.0001  # uneven work per tick
        c.wait_for_next()
        c.advance()
    assert c.t_s == 10.0 and c.time_us == 10_000_000
    assert ft.now == pytest.approx(100.0 + 10.0, abs=1e-9)  # exactly on schedule after 10 s
    ft.now += 5.0  # a stall beyond max_lag: re-anchor, don't sprint
    c.wait_for_next()
    assert c.resyncs == 1


def test_clock_speedup_and_lockstep():
    ft = FakeTime()
    c = Clock(100.0, 4.0, now_fn=ft, sleep_fn=ft.sleep)
    for _ in range(400):
        c.wait_for_next()
        c.advance()
    assert ft.now - 100.0 == pytest.approx(1.0)  # 4 s simulated in 1 s
    ls = Clock(100.0, lockstep=True, now_fn=ft, sleep_fn=ft.sleep)
    n = len(ft.slept)
    for _ in range(100):
        ls.wait_for_next()
        ls.advance()
    assert len(ft.slept) == n and ls.t_s == 1.0


def test_scheduler_per_peer_rates():
    s = Scheduler(400.0, {"ATTITUDE": 50.0, "HEARTBEAT": 1.0})
    a, b = ("a", 1), ("b", 2)
    s.set_stream(b, 10, 4.0, True)  # b asks for EXTRA1 (ATTITUDE) at 4 Hz
    counts = {a: 0, b: 0}
    for tick in range(1, 401):
        for peer in s.due(tick, [a, b]).get("ATTITUDE", []):
            counts[peer] += 1
    assert counts == {a: 50, b: 4}
    s.set_rate(b, "ATTITUDE", None)
    assert s.rate_hz_of(b, "ATTITUDE") == 50.0


def test_config_file_and_overrides():
    cfg = load_config(DEFAULT_CONFIG_PATH)
    assert cfg.rate_hz == 400.0 and cfg.personality == "ardupilot" and cfg.bind == Endpoint("127.0.0.1", 14560)
    assert [str(t) for t in cfg.targets] == ["127.0.0.1:14550", "127.0.0.1:14540"]
    c2 = with_overrides(cfg, rate_hz=200.0, personality="px4", params={"SR_ATT_HZ": 10.0})
    assert (c2.rate_hz, c2.personality, c2.params) == (200.0, "px4", {"SR_ATT_HZ": 10.0})
    with pytest.raises(SchemaError):
        with_overrides(cfg, personality="generic")


def test_config_rejects_unknown_keys(tmp_path):
    p = tmp_path / "c.yaml"
    p.write_text("kind: sitl_config\nschema_version: 1\nrate_hz: 400\nbogus: 1\n")
    with pytest.raises(SchemaError, match="bogus"):
        load_config(p)


def test_sticks_release_ignore_timeout_and_range():
    s = Sticks()
    rcmap = (1, 2, 3, 4)
    s.apply_override((1600, 1400, 1500, 1700), 0.0)
    st = s.read(rcmap, 1.0, 3.0)
    assert st.roll == pytest.approx(0.2) and st.pitch == pytest.approx(-0.2) and st.throttle == pytest.approx(0.5)
    s.apply_override((65535, 65535, 65535, 3000), 1.0)  # ignore, and an out-of-range value
    assert s.rejected == 1 and s.read(rcmap, 1.0, 3.0).yaw == pytest.approx(0.4)
    assert s.read(rcmap, 3.5, 3.0) is None  # throttle timed out (set at t=0)
    s.apply_override((0, 65535, 1500, 65535), 4.0)  # release roll
    assert s.value(1, 4.0, 3.0) is None and s.read(rcmap, 4.0, 3.0).roll == 0.0
    s.apply_override((65535,) * 8 + (1800,) + (0,) * 9, 4.0)
    assert s.value(9, 4.0, 3.0) == 1800
    s.apply_override((65535,) * 8 + (65534,), 4.0)  # ch9+: 65534 releases
    assert s.value(9, 4.0, 3.0) is None


def test_thrust_body_extension_is_used_when_present():
    """SET_ATTITUDE_TARGET bit 32: thrust from thrust_body (newer dialects carry the field)."""
    from sitl.config import SitlConfig
    from sitl.emulator import Emulator

    emu = Emulator(SitlConfig(bind=Endpoint("127.0.0.1", 0), targets=(), personality="px4"))
    v = emu.vehicle
    v.arm(force=True)
    v.mode = Mode.GUIDED
    fields = codec.encode_attitude_target_cmd(codec.AttitudeTarget(
        codec.ATT_THRUST_BODY_SET | 7, (1.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0), 0.1, 1, 1)).fields
    v.handle(codec.Msg("SET_ATTITUDE_TARGET", {**fields, "thrust_body": [0.0, 0.0, -0.7]}), 255, 190, ("x", 1))
    assert v.update(0.0, emu.dt).thrust_norm == pytest.approx(0.7)
    v.handle(codec.Msg("SET_ATTITUDE_TARGET", {**fields, "type_mask": 7}), 255, 190, ("x", 1))
    assert v.update(0.01, emu.dt).thrust_norm == pytest.approx(0.1)
    emu.close()

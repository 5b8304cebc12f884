"""The telemetry streams' contents: each stream as its struct arguments in wire order.

Six messages go out at 50 Hz (300 of the ~330 a simulated second at the defaults). They and
the two 10 Hz ones are composed here straight into wire order from the tick's state snapshot
and its Euler angles (computed once per tick), with no field dict in between; the frame is
then one `struct.pack` (sitl.wire). The low-rate streams keep their named builders in
sitl.codec and pass through `Layout.values`. `Composer.msg(name)` gives any stream as a named
Msg, for replies (REQUEST_MESSAGE) and tests. tests/test_sitl_units.py checks what the
composed messages say after pymavlink decodes them; tests/test_sitl_telemetry_compose.py that
every stream frames the same from its values as from its named fields.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Callable, Sequence

from models import frames
from models.vehicle import RotorLimited, VehicleState
from sitl import battery, codec, telemetry
from sitl.codec import Msg

if TYPE_CHECKING:  # the composer reads the emulator's state; it never drives it
    from sitl.emulator import Emulator
    from sitl.vehicle import Vehicle

ATTITUDE_TARGET_MASK = codec.ATT_IGNORE_ROLL_RATE | codec.ATT_IGNORE_PITCH_RATE
IMU_FIELDS_UPDATED = 0x1FFF  # HIGHRES_IMU: acc, gyro, mag, pressures, altitude, temperature
IMU_TEMPERATURE_C = 25.0


# ---------------------------------------------------------------- the 50 Hz and 10 Hz messages, wire order
def attitude(ms: int, s: VehicleState, e: frames.Vec3) -> tuple:
    w = s.omega_frd_rad_s
    return (ms, e[0], e[1], e[2], w[0], w[1], w[2])


def attitude_quaternion(ms: int, s: VehicleState) -> tuple:
    q, w = s.q_wxyz, s.omega_frd_rad_s
    return (ms, q[0], q[1], q[2], q[3], w[0], w[1], w[2], 0.0, 0.0, 0.0, 0.0)  # repr_offset_q: none


def local_position_ned(ms: int, s: VehicleState) -> tuple:
    p, v = s.pos_ned_m, s.vel_ned_m_s
    return (ms, p[0], p[1], p[2], v[0], v[1], v[2])


def global_position_int(ms: int, s: VehicleState, e: frames.Vec3, home: frames.Vec3) -> tuple:
    lat, lon, alt = frames.ned_to_geodetic(s.pos_ned_m, home)
    v = s.vel_ned_m_s
    # round() of a float (numpy's too) is already an int
    return (ms, round(lat * 1e7), round(lon * 1e7), round(alt * 1000.0), round(-s.pos_ned_m[2] * 1000.0),
            round(v[0] * 100.0), round(v[1] * 100.0), round(v[2] * 100.0), codec.heading_cdeg(e[2]))


def highres_imu(us: int, s: VehicleState, alt_amsl_m: float, gyro_noise: frames.Vec3,
                accel_noise: frames.Vec3) -> tuple:
    a, an = s.specific_force_frd_m_s2, accel_noise
    w, wn = s.omega_frd_rad_s, gyro_noise
    m = frames.quat_rotate_inv(s.q_wxyz, codec.EARTH_FIELD_NED_GAUSS)
    return (us, a[0] + an[0], a[1] + an[1], a[2] + an[2], w[0] + wn[0], w[1] + wn[1], w[2] + wn[2],
            m[0], m[1], m[2], codec.pressure_hpa(alt_amsl_m), 0.0, alt_amsl_m, IMU_TEMPERATURE_C,
            IMU_FIELDS_UPDATED, 0)


def attitude_target(ms: int, roll_ref: float, pitch_ref: float, yaw: float, yaw_rate_ref: float,
                    thrust_norm: float) -> tuple:
    """The pilot command as ATTITUDE_TARGET: attitude (reference roll and pitch, the flown
    yaw), yaw rate, thrust; roll and pitch rates ignored."""
    q = frames.quat_from_euler(roll_ref, pitch_ref, yaw)
    return (ms, q[0], q[1], q[2], q[3], 0.0, 0.0, yaw_rate_ref, thrust_norm, ATTITUDE_TARGET_MASK)


def vfr_hud(s: VehicleState, e: frames.Vec3, alt_amsl_m: float, throttle_pct: int) -> tuple:
    vn, ve, vd = s.vel_ned_m_s
    gs = math.hypot(vn, ve)
    return (gs, gs, alt_amsl_m, -vd, codec.heading_cdeg(e[2]) // 100, max(0, min(100, throttle_pct)))


def servo_output_raw(us: int, pwm: Sequence[int]) -> tuple:
    """Up to 16 outputs (unused: 0); port 0 sits between servo8 and servo9 on the wire."""
    out = list(pwm)[:16] + [0] * (16 - min(16, len(pwm)))
    return (us & 0xFFFFFFFF, *out[:8], 0, *out[8:])


# ---------------------------------------------------------------- per emulator
class Composer:
    """Every stream of one emulator: `values[name](v, s, e, ms, us)` -> struct arguments,
    where s is the tick's state, e its Euler angles, ms/us the simulated boot time."""

    def __init__(self, emu: "Emulator"):
        self.emu = emu
        self._noise: list[float] = []
        self._noise_i = 0
        model = emu.vehicle.model
        # PWM scale of SERVO_OUTPUT_RAW (only sent for models with rotors)
        self._rotor_max = model.rotor_speed_max_rad_s if isinstance(model, RotorLimited) else 1000.0
        self._layouts = {n: emu.packer.wire.layout(n) for n in telemetry.STREAM_NAMES}  # the packer's own
        hot: dict[str, Callable[..., tuple]] = {
            "ATTITUDE": lambda v, s, e, ms, us: attitude(ms, s, e),
            "ATTITUDE_QUATERNION": lambda v, s, e, ms, us: attitude_quaternion(ms, s),
            "LOCAL_POSITION_NED": lambda v, s, e, ms, us: local_position_ned(ms, s),
            "GLOBAL_POSITION_INT": lambda v, s, e, ms, us: global_position_int(ms, s, e, emu.home),
            "HIGHRES_IMU": self._highres_imu,
            "ATTITUDE_TARGET": self._attitude_target,
            "VFR_HUD": lambda v, s, e, ms, us: vfr_hud(s, e, self._alt_amsl(s), int(round(v.cmd.thrust_norm * 100))),
            "SERVO_OUTPUT_RAW": lambda v, s, e, ms, us: servo_output_raw(us, self._servo_pwm(s)),
        }
        self._named = {n: getattr(self, f"_msg_{n.lower()}") for n in telemetry.STREAM_NAMES if n not in hot}
        self.values: dict[str, Callable[..., tuple]] = {**hot, **{n: self._via_fields(n) for n in self._named}}

    def _via_fields(self, name: str) -> Callable[..., tuple]:
        build, lay = self._named[name], self._layouts[name]
        return lambda v, s, e, ms, us: lay.values(build(v, s, ms, us).fields)

    def msg(self, name: str) -> Msg:
        """The stream `name` for the current state, as a named message (KeyError if not a stream)."""
        emu = self.emu
        v, clk = emu.vehicle, emu.clock
        s = v.state
        build = self._named.get(name)
        if build is not None:
            return build(v, s, clk.time_ms, clk.time_us)
        return self.msg_of(name, self.values[name](v, s, s.euler_rad, clk.time_ms, clk.time_us))

    def msg_of(self, name: str, values: tuple) -> Msg:
        return Msg(name, self._layouts[name].fields_of(values))

    # ------------------------------------------------------------ sensors
    def _normal3(self, sd: float) -> tuple[float, float, float]:
        """Three N(0, sd) draws from the seeded generator, taken from pre-drawn blocks (one
        numpy call per 1024 draws instead of per message; the sequence is the seed's)."""
        if sd <= 0.0:
            return (0.0, 0.0, 0.0)
        if self._noise_i + 3 > len(self._noise):
            self._noise = self.emu.rng.standard_normal(3072).tolist()
            self._noise_i = 0
        i = self._noise_i
        self._noise_i = i + 3
        z = self._noise
        return (sd * z[i], sd * z[i + 1], sd * z[i + 2])

    def _alt_amsl(self, s: VehicleState) -> float:
        return self.emu.home[2] - s.pos_ned_m[2]

    def _highres_imu(self, v: "Vehicle", s: VehicleState, e: frames.Vec3, ms: int, us: int) -> tuple:
        n = self.emu.cfg.noise
        return highres_imu(us, s, self._alt_amsl(s), self._normal3(n.gyro_rad_s), self._normal3(n.accel_m_s2))

    def _attitude_target(self, v: "Vehicle", s: VehicleState, e: frames.Vec3, ms: int, us: int) -> tuple:
        c = v.cmd
        return attitude_target(ms, c.roll_ref_rad, c.pitch_ref_rad, e[2], c.yaw_rate_ref_rad_s, c.thrust_norm)

    def _sensors(self) -> tuple[int, int, int]:
        v = self.emu.vehicle
        present = (codec.SENSOR_GYRO | codec.SENSOR_ACCEL | codec.SENSOR_MAG | codec.SENSOR_BARO | codec.SENSOR_GPS
                   | codec.SENSOR_RATE_CONTROL | codec.SENSOR_ATTITUDE_STAB | codec.SENSOR_YAW_POSITION
                   | codec.SENSOR_Z_CONTROL | codec.SENSOR_XY_CONTROL | codec.SENSOR_MOTOR_OUTPUTS
                   | codec.SENSOR_RC_RECEIVER | codec.SENSOR_AHRS | codec.SENSOR_BATTERY | codec.SENSOR_PREARM_CHECK)
        enabled = present
        if not v.armed:
            enabled &= ~codec.SENSOR_MOTOR_OUTPUTS
        health = present | codec.SENSOR_GEOFENCE
        if v.stick_input() is None:
            health &= ~codec.SENSOR_RC_RECEIVER
        if v.p["ARMING_CHECK"] and v.prearm_problems():
            health &= ~codec.SENSOR_PREARM_CHECK
        return present, enabled, health

    def _servo_pwm(self, s: VehicleState) -> list[int]:
        # thrust ~ omega^2: report PWM linear in thrust, as an ESC with thrust linearisation
        return [int(1000 + 1000 * min(1.0, (w / self._rotor_max) ** 2)) for w in s.rotor_rad_s]

    # ------------------------------------------------------------ low-rate streams, named
    def _msg_heartbeat(self, v: "Vehicle", s: VehicleState, ms: int, us: int) -> Msg:
        pers = self.emu.pers
        status = codec.MAV_STATE_CRITICAL if (v.rc_failsafe or v.gcs_failsafe or v.target_failsafe) and v.armed \
            else codec.MAV_STATE_ACTIVE if v.armed else codec.MAV_STATE_STANDBY
        return codec.heartbeat(pers.autopilot, pers.base_mode(v.mode, v.armed), pers.custom_mode(v.mode), status)

    def _msg_gps_raw_int(self, v: "Vehicle", s: VehicleState, ms: int, us: int) -> Msg:
        return codec.gps_raw_int(us, s, self.emu.home, self._normal3(self.emu.cfg.noise.gps_m))

    def _msg_rc_channels(self, v: "Vehicle", s: VehicleState, ms: int, us: int) -> Msg:
        return codec.rc_channels(ms, v.rc_pwm(), 255)

    def _msg_battery_status(self, v: "Vehicle", s: VehicleState, ms: int, us: int) -> Msg:
        b = self.emu.battery
        cap, cells = v.p["BATT_CAPACITY"], int(v.p["BATT_CELLS"])
        return codec.battery_status(battery.voltage_v(b, cap, cells), b.current_a, b.consumed_mah,
                                    int(100 * battery.remaining_frac(b, cap)), cells)

    def _msg_home_position(self, v: "Vehicle", s: VehicleState, ms: int, us: int) -> Msg:
        return codec.home_position(self.emu.home, us)

    def _msg_extended_sys_state(self, v: "Vehicle", s: VehicleState, ms: int, us: int) -> Msg:
        return codec.extended_sys_state(v.landed_state())

    def _msg_system_time(self, v: "Vehicle", s: VehicleState, ms: int, us: int) -> Msg:
        return codec.system_time(int(self.emu.epoch_unix_s * 1e6) + us, ms)

    def _msg_timesync(self, v: "Vehicle", s: VehicleState, ms: int, us: int) -> Msg:
        return codec.timesync(0, us * 1000)

    def _msg_mission_current(self, v: "Vehicle", s: VehicleState, ms: int, us: int) -> Msg:
        return codec.mission_current(v.mission.current, len(v.mission.items))

    def _msg_sys_status(self, v: "Vehicle", s: VehicleState, ms: int, us: int) -> Msg:
        emu = self.emu
        present, enabled, health = self._sensors()
        st = emu.link.stats
        errors = emu.rejects()
        seen = st.rx_packets + errors[0]
        drop = int(10000 * errors[0] / seen) if seen else 0
        b = emu.battery
        cap, cells = v.p["BATT_CAPACITY"], int(v.p["BATT_CELLS"])
        return codec.sys_status(present, enabled, health, int(1000 * emu.busy_frac),
                                battery.voltage_v(b, cap, cells), b.current_a,
                                int(100 * battery.remaining_frac(b, cap)), drop, errors)

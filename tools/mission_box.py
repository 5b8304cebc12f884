"""Scripted mission with plain pymavlink: take off, fly a box of 4 waypoints, land.

Works against the mavquad emulator (either personality) and, unchanged, a real ArduCopter
or PX4 SITL. Copy it and edit the box. Start the emulator first:

    python -m sitl                      # or: mavquad sitl --speedup 5
    python tools/mission_box.py --connect udpout:127.0.0.1:14560 --alt 5 --side 10

Uploads the mission with the mission protocol (MISSION_COUNT / MISSION_REQUEST_INT /
MISSION_ITEM_INT / MISSION_ACK), arms, starts AUTO, and reports for each waypoint the
distance between the vehicle and the waypoint when the mission moved on. Timeouts are in
*simulated* seconds (telemetry time_boot_ms), so a sped-up emulator is fine.
Exit status 0 when the vehicle landed and disarmed and every waypoint was within --tol.
Against an emulator started with `--signing-key FILE`, pass the same `--signing-key FILE`.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import socket
import struct
import sys
import time

from pymavlink import mavutil

M = mavutil.mavlink
WGS84_A, WGS84_E2 = 6378137.0, 6.69437999014e-3


def offset_to_latlon(lat_deg: float, lon_deg: float, alt_m: float, north_m: float, east_m: float):
    """Lat/lon of a point north/east of (lat, lon): radii of curvature of WGS-84 (mm-exact at 100 m)."""
    phi = math.radians(lat_deg)
    s2 = math.sin(phi) ** 2
    m_radius = WGS84_A * (1 - WGS84_E2) / (1 - WGS84_E2 * s2) ** 1.5 + alt_m
    n_radius = WGS84_A / math.sqrt(1 - WGS84_E2 * s2) + alt_m
    return (lat_deg + math.degrees(north_m / m_radius),
            lon_deg + math.degrees(east_m / (n_radius * math.cos(phi))))


RCVBUF_BYTES = 4 << 20


class Vehicle:
    def __init__(self, connect: str, sysid: int = 255, wall_timeout_s: float = 300.0,
                 signing_key: bytes | None = None):
        if signing_key is not None:  # pymavlink speaks MAVLink 1 unless told; MAVLink 1 cannot sign
            os.environ["MAVLINK20"] = "1"
            mavutil.set_dialect("ardupilotmega")
        self.m = mavutil.mavlink_connection(connect, source_system=sysid, source_component=190)
        # a lockstep vehicle sends tens of times faster than real time: a receive buffer the
        # size of the emulator's own (sitl/link.py) keeps a reply (COMMAND_ACK, MISSION_REQUEST)
        # from being dropped behind telemetry while this script waits for the CPU
        port = getattr(self.m, "port", None)
        if isinstance(port, socket.socket):
            try:
                port.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, RCVBUF_BYTES)
            except OSError:
                pass
        if signing_key is not None:
            self.m.setup_signing(signing_key, sign_outgoing=True)
        self.wall_timeout_s = wall_timeout_s
        self.sim_ms = 0
        self.pos = (0.0, 0.0, 0.0)
        self.armed = False
        self.heartbeat()
        hb = self.wait("HEARTBEAT", sim_s=1e9)
        self.target = (hb.get_srcSystem(), hb.get_srcComponent())
        self.px4 = hb.autopilot == M.MAV_AUTOPILOT_PX4
        self._last_hb = time.monotonic()

    def log_to(self, path: str) -> None:
        """Write every message received to a .tlog (8-byte big-endian µs timestamp + packet)."""
        self.tlog = open(path, "wb")

    def close(self) -> None:
        if getattr(self, "tlog", None) is not None:
            self.tlog.close()
        self.m.close()

    def heartbeat(self) -> None:
        self.m.mav.heartbeat_send(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 0)

    def recv(self):
        if time.monotonic() - getattr(self, "_last_hb", 0.0) > 1.0:
            self.heartbeat()
            self._last_hb = time.monotonic()
        msg = self.m.recv_match(blocking=True, timeout=0.2)
        if msg is None or msg.get_type() == "BAD_DATA":
            return None
        if getattr(self, "tlog", None) is not None:
            self.tlog.write(struct.pack(">Q", int(time.time() * 1e6)) + msg.get_msgbuf())
        if getattr(msg, "time_boot_ms", None) is not None:
            self.sim_ms = max(self.sim_ms, msg.time_boot_ms)
        t = msg.get_type()
        if t == "LOCAL_POSITION_NED":
            self.pos = (msg.x, msg.y, msg.z)
        elif t == "HEARTBEAT" and msg.get_srcComponent() == 1:
            self.armed = bool(msg.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED)
        elif t == "STATUSTEXT":
            self.on_statustext(msg)
        return msg

    def on_statustext(self, msg) -> None:
        print(f"  vehicle: {msg.text}", file=sys.stderr)

    def wait(self, type_, cond=None, sim_s: float = 30.0):
        start, t0 = self.sim_ms, time.monotonic()
        while True:
            msg = self.recv()
            if msg is not None and msg.get_type() == type_ and (cond is None or cond(msg)):
                return msg
            if (self.sim_ms - start) / 1000 > sim_s or time.monotonic() - t0 > self.wall_timeout_s:
                raise TimeoutError(f"no {type_} within {sim_s} s")

    def home(self, tries: int = 5, sim_s: float = 2.0):
        """HOME_POSITION, asked for (REQUEST_MESSAGE) again while none comes back: a reply lost
        on UDP (a client reading a lockstep run falls behind and its socket drops) is asked
        for again, as a GCS does, instead of waiting for the 0.2 Hz stream."""
        for attempt in range(tries):
            self.m.mav.command_long_send(*self.target, M.MAV_CMD_REQUEST_MESSAGE, 0,
                                         M.MAVLINK_MSG_ID_HOME_POSITION, 0, 0, 0, 0, 0, 0)
            try:
                return self.wait("HOME_POSITION", sim_s=sim_s)
            except TimeoutError:
                if attempt == tries - 1:
                    raise

    def command(self, cmd: int, *p: float, tries: int = 3, sim_s: float = 2.0) -> int:
        """COMMAND_LONG, sent again with `confirmation` counted up while no COMMAND_ACK comes
        back (the MAVLink command protocol's retransmission)."""
        p = list(p) + [0.0] * (7 - len(p))
        for confirmation in range(tries):
            self.m.mav.command_long_send(*self.target, cmd, confirmation, *p)
            try:
                return self.wait("COMMAND_ACK", lambda a: a.command == cmd, sim_s=sim_s).result
            except TimeoutError:
                if confirmation == tries - 1:
                    raise

    def set_mode(self, ardupilot_mode: int, px4_main: int, px4_sub: int = 0) -> int:
        if self.px4:
            return self.command(M.MAV_CMD_DO_SET_MODE, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, px4_main, px4_sub)
        return self.command(M.MAV_CMD_DO_SET_MODE, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, ardupilot_mode)

    def upload(self, items: list[tuple], tries: int = 5, step_s: float = 1.5) -> None:
        """items: (frame, command, p1, p2, p3, p4, x, y, z) in MISSION_ITEM_INT units. The
        vehicle drives the transfer (it asks for each item, and asks again on its own
        timeout); when nothing comes back for step_s, MISSION_COUNT goes again and the
        transfer starts over, as the mission protocol has the GCS do."""
        def count() -> None:
            self.m.mav.mission_count_send(*self.target, len(items), M.MAV_MISSION_TYPE_MISSION)

        count()
        silent = 0
        while True:
            try:
                msg = self.wait_any(("MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK"), sim_s=step_s)
            except TimeoutError:
                silent += 1
                if silent >= tries:
                    raise
                count()
                continue
            silent = 0
            if msg.get_type() == "MISSION_ACK":
                if msg.type != M.MAV_MISSION_ACCEPTED:
                    raise RuntimeError(f"mission rejected: MAV_MISSION_RESULT {msg.type}")
                return
            f, c, p1, p2, p3, p4, x, y, z = items[msg.seq]
            self.m.mav.mission_item_int_send(*self.target, msg.seq, f, c, 0, 1, p1, p2, p3, p4, x, y, z,
                                             M.MAV_MISSION_TYPE_MISSION)

    def wait_any(self, types, sim_s: float = 10.0):
        start = self.sim_ms
        while (self.sim_ms - start) / 1000 <= sim_s:
            msg = self.recv()
            if msg is not None and msg.get_type() in types:
                return msg
        raise TimeoutError(f"no {types} within {sim_s} s")


def fly_box(connect: str, alt_m: float = 5.0, side_m: float = 10.0, hold_s: float = 2.0,
            signing_key: bytes | None = None) -> dict:
    v = Vehicle(connect, signing_key=signing_key)
    home = v.home()
    lat0, lon0, alt0 = home.latitude / 1e7, home.longitude / 1e7, home.altitude / 1000
    box = [(side_m, 0.0), (side_m, side_m), (0.0, side_m), (0.0, 0.0)]
    rel = M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
    items = [] if v.px4 else [(M.MAV_FRAME_GLOBAL_INT, M.MAV_CMD_NAV_WAYPOINT, 0, 0, 0, 0,
                               home.latitude, home.longitude, alt0)]  # ArduPilot: item 0 = home
    first_wp = len(items) + 1
    items.append((rel, M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, math.nan, 0, 0, alt_m))
    for n, e in box:
        lat, lon = offset_to_latlon(lat0, lon0, alt0, n, e)
        items.append((rel, M.MAV_CMD_NAV_WAYPOINT, hold_s, 0, 0, math.nan, int(round(lat * 1e7)),
                      int(round(lon * 1e7)), alt_m))
    items.append((rel, M.MAV_CMD_NAV_LAND, 0, 0, 0, math.nan, 0, 0, 0))
    v.upload(items)
    print(f"uploaded {len(items)} items", file=sys.stderr)
    if not v.px4:
        v.set_mode(4, 4, 3)  # GUIDED to arm in
    if v.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1) != M.MAV_RESULT_ACCEPTED:
        raise RuntimeError("arming refused")
    if v.px4:
        result = v.command(M.MAV_CMD_MISSION_START, 0, 0)
    else:
        result = v.set_mode(3, 4, 4)  # AUTO
    if result != M.MAV_RESULT_ACCEPTED:
        raise RuntimeError(f"could not start the mission (MAV_RESULT {result})")
    errors, current, t_start = {}, None, v.sim_ms
    wp_ned = {first_wp + i: (n, e, -alt_m) for i, (n, e) in enumerate(box)}
    while True:
        msg = v.recv()
        if msg is None:
            continue
        if msg.get_type() == "MISSION_CURRENT" and msg.seq != current:
            if current in wp_ned:  # the mission moved on: how close were we to that waypoint?
                errors[current] = math.dist(v.pos, wp_ned[current])
                print(f"waypoint {current}: error {errors[current]:.3f} m", file=sys.stderr)
            current = msg.seq
        if msg.get_type() == "HEARTBEAT" and msg.get_srcComponent() == 1 and not v.armed and len(errors) == len(box):
            break
        if (v.sim_ms - t_start) / 1000 > 180:
            raise TimeoutError("mission did not finish within 180 s")
    v.close()
    return {"errors_m": [errors[k] for k in sorted(errors)], "landed_ned_m": list(v.pos),
            "flight_s": (v.sim_ms - t_start) / 1000, "disarmed": not v.armed}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--connect", default="udpout:127.0.0.1:14560", help="pymavlink connection string")
    ap.add_argument("--alt", type=float, default=5.0, help="flight altitude above home [m]")
    ap.add_argument("--side", type=float, default=10.0, help="box side [m]")
    ap.add_argument("--hold", type=float, default=2.0, help="hold time at each waypoint [s]")
    ap.add_argument("--tol", type=float, default=0.5, help="max allowed waypoint error [m]")
    ap.add_argument("--signing-key", metavar="FILE",
                    help="sign with the MAVLink 2 key in FILE (64 hex digits or a passphrase), as the emulator's")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)
    key = None
    if a.signing_key:
        from sitl.signing import SigningKeyError, load_key

        try:
            key = load_key(a.signing_key)
        except SigningKeyError as e:
            print(f"mission_box: {e}", file=sys.stderr)
            return 2
    r = fly_box(a.connect, a.alt, a.side, a.hold, key)
    print(json.dumps(r) if a.json else
          f"waypoint errors [m]: {', '.join(f'{e:.3f}' for e in r['errors_m'])}; flight {r['flight_s']:.1f} s; "
          f"{'disarmed' if r['disarmed'] else 'STILL ARMED'}")
    return 0 if r["disarmed"] and max(r["errors_m"]) < a.tol else 1


if __name__ == "__main__":
    sys.exit(main())

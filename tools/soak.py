"""Soak test: the emulator under a mixed load for a long time (issue 7).

Runs `python -m sitl` as a subprocess (lockstep by default: hours of flight in minutes) with
two clients on their own UDP sockets:
- a *mission* client that uploads a box mission through the mission protocol, arms, flies it
  in AUTO and waits for the landing and disarm, over and over; it also watches ATTITUDE and
  LOCAL_POSITION_NED for gaps longer than 2 periods of *simulated* time;
- a *flood* client that sends requests (parameter list/read, REQUEST_MESSAGE, message
  intervals for itself, unknown commands, commands to another system) and garbage (random
  bytes, bit-flipped, truncated and bad-CRC frames) as fast as a bounded rate allows.

Reports crashes (the process exiting early, or not cleanly on SIGTERM), telemetry gaps, RSS
growth of the emulator process (/proc/PID/status, baseline after a warm-up), rejected-input
counters from SYS_STATUS (errors_comm, drop_rate_comm, errors_count1..4), the emulator's own
exit summary (handler errors, non-finite model steps) and the final state. Floors: 0
crashes, 0 gaps, RSS growth < 10 MB. Readable table, then one JSON line.

    python tools/soak.py                 # 10 minutes of wall time, lockstep
    python tools/soak.py --seconds 180 --speedup 20
    python tools/soak.py --signing       # emulator and mission client sign; the flood does not
"""

from __future__ import annotations

import argparse
import json
import math
import os
import random
import secrets
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

from pymavlink import mavutil

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tools"))
from mission_box import M, Vehicle, offset_to_latlon  # noqa: E402

PERIOD_MS = {"ATTITUDE": 20, "LOCAL_POSITION_NED": 20}  # default 50 Hz streams watched for gaps
MEMORY_FLOOR_MB = 10.0
# streams the mission client does not need: turned off for it so a lockstep run does not
# overrun a Python client's socket (which would look like an emulator gap)
UNNEEDED = ("ATTITUDE_QUATERNION", "GLOBAL_POSITION_INT", "GPS_RAW_INT", "HIGHRES_IMU", "VFR_HUD",
            "ATTITUDE_TARGET", "RC_CHANNELS", "SERVO_OUTPUT_RAW", "BATTERY_STATUS", "SYSTEM_TIME", "TIMESYNC",
            "EXTENDED_SYS_STATE")


def free_port() -> int:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


def rss_mb(pid: int) -> float | None:
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    except OSError:
        return None
    return None


def udp_drops(port: int) -> int:
    """Kernel drops on the local UDP socket bound to `port` (/proc/net/udp 'drops' column)."""
    try:
        lines = Path("/proc/net/udp").read_text().splitlines()[1:]
    except OSError:
        return 0
    for line in lines:
        cols = line.split()
        if int(cols[1].split(":")[1], 16) == port:
            return int(cols[-1])
    return 0


class Watched(Vehicle):
    """mission_box.Vehicle that also checks the watched streams for sim-time gaps."""

    def __init__(self, connect: str, stop: threading.Event, signing_key: bytes | None = None):
        self.last_ms: dict[str, int] = {}
        self.gaps: list[dict] = []
        self.samples = 0
        self.statustexts = 0
        self.last_text = ""
        self.sys_status = None
        self.stop_event = stop
        self.watching = False  # set once the unneeded streams are off (a startup burst is the client's)
        self.drops_at_watch = 0
        super().__init__(connect, wall_timeout_s=120.0, signing_key=signing_key)
        try:
            self.m.port.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 8 << 20)
        except (OSError, AttributeError):
            pass
        self.local_port = self.m.port.getsockname()[1]

    def on_statustext(self, msg) -> None:  # counted, not printed: hours of missions
        self.statustexts += 1
        self.last_text = msg.text

    def drain_backlog(self) -> None:
        """Consume what queued while the full telemetry set was still on."""
        while self.m.recv_match(blocking=False) is not None:
            pass

    def recv(self):
        """mission_box.Vehicle.recv, also watching the streams for sim-time gaps."""
        if self.stop_event.is_set():
            raise InterruptedError("soak over")
        msg = super().recv()
        if msg is None:
            return None
        t = msg.get_type()
        if t in PERIOD_MS and msg.get_srcComponent() == 1 and self.watching:
            self.samples += 1
            prev = self.last_ms.get(t)
            if prev is not None and msg.time_boot_ms - prev > 2 * PERIOD_MS[t]:
                self.gaps.append({"msg": t, "from_ms": prev, "to_ms": msg.time_boot_ms})
            self.last_ms[t] = msg.time_boot_ms
        elif t == "SYS_STATUS":
            self.sys_status = msg
        return msg


def fly_missions(port: int, stop: threading.Event, out: dict, rng: random.Random,
                 signing_key: bytes | None = None) -> None:
    try:
        v = Watched(f"udpout:127.0.0.1:{port}", stop, signing_key)
        out["vehicle"] = v
        for name in UNNEEDED:
            v.m.mav.command_long_send(*v.target, M.MAV_CMD_SET_MESSAGE_INTERVAL, 0,
                                      getattr(M, f"MAVLINK_MSG_ID_{name}"), -1, 0, 0, 0, 0, 0)
        home = v.home()
        v.drain_backlog()
        v.drops_at_watch, v.watching = udp_drops(v.local_port), True
        lat0, lon0, alt0 = home.latitude / 1e7, home.longitude / 1e7, home.altitude / 1000
        rel = M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
        while not stop.is_set():
            side, alt = rng.uniform(4.0, 12.0), rng.uniform(3.0, 8.0)
            box = [(side, 0.0), (side, side), (0.0, side), (0.0, 0.0)]
            items = [(M.MAV_FRAME_GLOBAL_INT, M.MAV_CMD_NAV_WAYPOINT, 0, 0, 0, 0, home.latitude, home.longitude,
                      alt0), (rel, M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, math.nan, 0, 0, alt)]
            for n, e in box:
                lat, lon = offset_to_latlon(lat0, lon0, alt0, n, e)
                items.append((rel, M.MAV_CMD_NAV_WAYPOINT, 0.5, 0, 0, math.nan, int(round(lat * 1e7)),
                              int(round(lon * 1e7)), alt))
            items.append((rel, M.MAV_CMD_NAV_LAND, 0, 0, 0, math.nan, 0, 0, 0))
            for attempt in range(4):
                try:
                    v.upload(items)
                    break
                except RuntimeError as e:
                    # lockstep: the upload's 5 s of *simulated* retries can pass while this Python
                    # client is still reading telemetry; a GCS retries a cancelled upload
                    if "MAV_MISSION_RESULT 15" not in str(e) or attempt == 3:
                        raise
                    out["upload_retries"] = out.get("upload_retries", 0) + 1
            v.set_mode(4, 4, 3)  # GUIDED to arm in
            if v.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1) != M.MAV_RESULT_ACCEPTED:
                raise RuntimeError("arming refused")
            if v.set_mode(3, 4, 4) != M.MAV_RESULT_ACCEPTED:
                raise RuntimeError("AUTO refused")
            t0 = v.sim_ms
            v.wait("HEARTBEAT", lambda m: m.get_srcComponent() == 1 and m.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED)
            v.wait("HEARTBEAT", lambda m: m.get_srcComponent() == 1 and not m.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED,
                   sim_s=300)
            out["missions"] = out.get("missions", 0) + 1
            out["mission_s"] = (v.sim_ms - t0) / 1000
            out["landed_ned_m"] = list(v.pos)
            out["landing_error_m"] = math.hypot(v.pos[0], v.pos[1])
    except InterruptedError:
        pass
    except Exception as e:  # reported; the soak fails on it
        out["error"] = f"{type(e).__name__}: {e}"


def flood(port: int, stop: threading.Event, out: dict, rate_hz: float, seed: int) -> None:
    rng = random.Random(seed)
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    sock.setblocking(False)
    dest = ("127.0.0.1", port)
    mv = mavutil.mavlink.MAVLink(None, srcSystem=250, srcComponent=190)
    good = [
        lambda: mv.param_request_read_encode(1, 1, b"SR_ATT_HZ", -1),
        lambda: mv.param_request_read_encode(1, 1, b"", rng.randrange(0, 200)),
        lambda: mv.command_long_encode(1, 1, M.MAV_CMD_REQUEST_MESSAGE, 0, rng.choice([148, 242, 30, 1, 9999]),
                                       0, 0, 0, 0, 0, 0),
        lambda: mv.command_long_encode(1, 1, M.MAV_CMD_SET_MESSAGE_INTERVAL, 0, rng.choice([30, 32, 0, 24]),
                                       rng.choice([-1, 0, 1000, 100000]), 0, 0, 0, 0, 0),
        lambda: mv.command_long_encode(1, 1, 31337, 0, math.nan, 0, 0, 0, 0, 0, 0),
        lambda: mv.command_long_encode(7, 1, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 0, 21196, 0, 0, 0, 0, 0),
        lambda: mv.mission_request_list_encode(1, 1),
        lambda: mv.timesync_encode(0, rng.randrange(1, 1 << 40)),
        lambda: mv.heartbeat_encode(6, 8, 0, 0, 0),
    ]
    sent = garbage = 0
    next_list = time.monotonic()
    t_next = time.monotonic()
    while not stop.is_set():
        k = rng.random()
        if time.monotonic() >= next_list:  # a full parameter download, once a second
            data = mv.param_request_list_encode(1, 1).pack(mv)
            next_list += 1.0
        elif k < 0.5:
            data = rng.choice(good)().pack(mv)
        else:
            garbage += 1
            frame = bytearray(rng.choice(good)().pack(mv))
            kind = rng.randrange(4)
            if kind == 0:
                data = os.urandom(rng.randrange(1, 300))
            elif kind == 1:
                i = rng.randrange(len(frame))
                frame[i] ^= 1 << rng.randrange(8)
                data = bytes(frame)
            elif kind == 2:
                data = bytes(frame[: rng.randrange(1, len(frame))])
            else:
                frame[-1] ^= 0xA5
                data = bytes(frame)
        try:
            sock.sendto(data, dest)
            sent += 1
        except OSError:
            pass
        try:
            while True:  # read and drop what the emulator answers
                sock.recv(65535)
        except (BlockingIOError, OSError):
            pass
        t_next += 1.0 / rate_hz
        delay = t_next - time.monotonic()
        if delay > 0:
            time.sleep(delay)
        elif delay < -1.0:
            t_next = time.monotonic()
    out.update(sent=sent, garbage=garbage)
    sock.close()


def run_soak(seconds: float, lockstep: bool, speedup: float, flood_hz: float, seed: int, model: str | None,
             progress=print, signing_key_file: str | None = None) -> dict:
    port = free_port()
    key = None
    # hours of flight on one battery: the largest pack, so the battery failsafe (tested
    # elsewhere) does not end the missions
    cmd = [sys.executable, "-m", "sitl", "--bind", f"127.0.0.1:{port}", "--no-targets", "--seed", str(seed),
           "--json", "--param", "BATT_CAPACITY=100000"]
    cmd += ["--lockstep"] if lockstep else ["--speedup", str(speedup)]
    if model:
        cmd += ["--model", model]
    if signing_key_file:
        from sitl.signing import load_key

        key = load_key(signing_key_file)
        cmd += ["--signing-key", signing_key_file]
    proc = subprocess.Popen(cmd, cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    stop = threading.Event()
    mission: dict = {}
    flooder: dict = {}
    rss: list[tuple[float, float]] = []
    crashes = 0
    warm_from: int | None = None
    t0 = time.monotonic()
    threads = [threading.Thread(target=fly_missions, args=(port, stop, mission, random.Random(seed), key),
                                daemon=True),
               threading.Thread(target=flood, args=(port, stop, flooder, flood_hz, seed + 1), daemon=True)]
    try:
        for th in threads:
            th.start()
        next_report = t0 + 30.0
        while time.monotonic() - t0 < seconds:
            time.sleep(1.0)
            if proc.poll() is not None:
                crashes += 1
                break
            m = rss_mb(proc.pid)
            if m is not None:
                rss.append((time.monotonic() - t0, m))
                if warm_from is None and mission.get("missions", 0) >= 1:
                    warm_from = len(rss) - 1  # warm-up: one whole mission cycle, every code path run once
            if "error" in mission:
                break
            if time.monotonic() >= next_report:
                next_report += 30.0
                v = mission.get("vehicle")
                progress(f"soak: {time.monotonic() - t0:6.0f} s wall, sim {getattr(v, 'sim_ms', 0) / 1000:8.0f} s, "
                         f"missions {mission.get('missions', 0)}, rss {m or 0:.1f} MB, "
                         f"gaps {len(getattr(v, 'gaps', []))}")
    finally:
        stop.set()
        for th in threads:
            th.join(30)
        if proc.poll() is None:
            proc.send_signal(signal.SIGTERM)
        try:
            stdout, stderr = proc.communicate(timeout=30)
        except subprocess.TimeoutExpired:
            proc.kill()
            stdout, stderr = proc.communicate(timeout=10)
    wall = time.monotonic() - t0
    clean_exit = proc.returncode == 0
    if not clean_exit and crashes == 0:
        crashes = 1
    try:
        summary = json.loads(stdout.strip().splitlines()[-1])
    except (ValueError, IndexError):
        summary = {}
    v = mission.get("vehicle")
    warm = [m for _, m in rss[warm_from:]] if warm_from is not None else [m for _, m in rss]
    growth = (warm[-1] - warm[0]) if len(warm) >= 2 else 0.0
    ss = getattr(v, "sys_status", None)
    rejects = ({"errors_comm": ss.errors_comm, "drop_rate_comm_pct": ss.drop_rate_comm / 100,
                "bad_crc": ss.errors_count1, "framing": ss.errors_count2, "wrong_target": ss.errors_count3,
                "invalid_values": ss.errors_count4} if ss is not None else {})
    sim_s = summary.get("t_s", getattr(v, "sim_ms", 0) / 1000)
    return {
        "wall_s": round(wall, 1), "sim_s": round(sim_s, 1), "sim_hours": round(sim_s / 3600, 3),
        "speed_x": round(sim_s / wall, 1) if wall else 0.0, "mode": "lockstep" if lockstep else f"{speedup:g}x",
        "signing": key is not None, "crashes": crashes, "clean_exit": clean_exit, "exit_code": proc.returncode,
        "missions": mission.get("missions", 0), "mission_error": mission.get("error"),
        "upload_retries": mission.get("upload_retries", 0),
        "last_mission_s": mission.get("mission_s"), "landing_error_m": mission.get("landing_error_m"),
        "statustexts": getattr(v, "statustexts", 0), "last_statustext": getattr(v, "last_text", ""),
        "telemetry_samples": getattr(v, "samples", 0), "gaps": len(getattr(v, "gaps", [])),
        "first_gaps": getattr(v, "gaps", [])[:5],
        "client_socket_drops": udp_drops(v.local_port) - v.drops_at_watch if v is not None else None,
        "rss_start_mb": round(warm[0], 2) if warm else None, "rss_end_mb": round(warm[-1], 2) if warm else None,
        "rss_max_mb": round(max(m for _, m in rss), 2) if rss else None, "rss_growth_mb": round(growth, 2),
        "flood_sent": flooder.get("sent", 0), "flood_garbage": flooder.get("garbage", 0),
        "rejects": rejects, "emulator": summary,
        "stderr_tail": stderr.strip().splitlines()[-3:] if not clean_exit else [],
    }


def floors_ok(r: dict) -> bool:
    return (r["crashes"] == 0 and r["gaps"] == 0 and r["rss_growth_mb"] < MEMORY_FLOOR_MB
            and r["mission_error"] is None and r["missions"] >= 1
            and r["emulator"].get("handler_errors", 1) == 0 and r["emulator"].get("nonfinite_steps", 1) == 0
            and (not r["signing"] or r["emulator"].get("refused", {}).get("unsigned", 0) > 0))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=600.0, help="wall-clock duration [s] (default 10 min)")
    ap.add_argument("--speedup", type=float, default=None, help="real-time multiple instead of lockstep")
    ap.add_argument("--flood-hz", type=float, default=2000.0, help="flood client datagrams per wall second")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--model", default=None, help="model YAML (default: the emulator's default model)")
    ap.add_argument("--signing", action="store_true",
                    help="MAVLink 2 signing with a fresh random key: the mission client signs, the flood does not "
                         "(its requests must all be refused)")
    a = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        key_file = None
        if a.signing:
            key_file = os.path.join(tmp, "soak.key")
            with open(key_file, "w") as f:
                f.write(secrets.token_hex(32) + "\n")
        r = run_soak(a.seconds, a.speedup is None, a.speedup or 1.0, a.flood_hz, a.seed, a.model,
                     progress=lambda s: print(s, file=sys.stderr, flush=True), signing_key_file=key_file)
    rows = [("mode", r["mode"]), ("MAVLink 2 signing", r["signing"]), ("wall time [s]", r["wall_s"]), ("simulated time [s]", r["sim_s"]),
            ("simulated hours", r["sim_hours"]), ("speed (sim/wall)", r["speed_x"]),
            ("crashes (floor 0)", r["crashes"]), ("clean SIGTERM exit", r["clean_exit"]),
            ("missions flown", r["missions"]), ("cancelled uploads retried", r["upload_retries"]),
            ("mission error", r["mission_error"] or "-"),
            ("telemetry samples watched", r["telemetry_samples"]), ("gaps > 2 periods (floor 0)", r["gaps"]),
            ("client socket drops while watching", r["client_socket_drops"]),
            ("RSS after warm-up / end / max [MB]", f"{r['rss_start_mb']} / {r['rss_end_mb']} / {r['rss_max_mb']}"),
            (f"RSS growth [MB] (floor < {MEMORY_FLOOR_MB:g})", r["rss_growth_mb"]),
            ("flood datagrams (garbage)", f"{r['flood_sent']} ({r['flood_garbage']})")]
    rows += [(f"SYS_STATUS {k}", v) for k, v in r["rejects"].items()]
    rows += [(f"emulator {k}", v) for k, v in r["emulator"].items()]
    rows.append(("landing error of last mission [m]", r["landing_error_m"]))
    rows.append(("STATUSTEXT received (last)", f"{r['statustexts']} ({r['last_statustext']})"))
    width = max(len(k) for k, _ in rows)
    for k, v in rows:
        print(f"{k:<{width}}  {v}")
    r["floors_ok"] = floors_ok(r)
    print(f"{'floors':<{width}}  {'OK' if r['floors_ok'] else 'FAILED'}")
    print(json.dumps(r))
    return 0 if r["floors_ok"] else 1


if __name__ == "__main__":
    sys.exit(main())

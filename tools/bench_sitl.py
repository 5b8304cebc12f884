"""Emulator benchmark: lockstep speed, real-time tick jitter under a flood, command latency.

1. Lockstep speedup at 400 Hz, hovering, full default telemetry pushed to one UDP peer:
   simulated seconds per wall second (goals: hybrid 100x = ArduPilot autotest speed, physics 60x),
   the best of --repeats runs interleaved with the anchor's.
   Anchor, same run: the bare model + position controller stepping with no emulator around
   it; `emulator_vs_bare` is the ratio (the cost of link, vehicle logic and telemetry).
   The same run takes the shell apart by configuration alone (`layers`): in memory with
   nobody listening (vehicle logic only), + a polled UDP socket, + the telemetry; each
   layer's ratio to the bare model and the microseconds a tick it adds.
2. Real-time tick jitter at 400 Hz while another process floods the vehicle's port with
   --flood-rate packets/s (valid and garbage): lateness of each tick's start vs its due time,
   p50 / p99 / max (floor p99 <= 2 ms).
3. Start: `python -m sitl` launched -> its first HEARTBEAT arriving at a UDP peer (process
   start, imports, model load, first tick), the median of --start-trials (goal 0.5 s).
4. N vehicles in one process: N lockstep emulators (each pushing its full telemetry to an
   in-memory client) stepped on one clock; vehicle-ticks per second for N = 1, 10, 50.
5. Command-to-telemetry latency, emulator as a separate `python -m sitl` process at real
   time (ALT_HOLD hover): RC override roll stick sent -> first ATTITUDE_TARGET showing the
   new reference (the pipeline: UDP, one tick, telemetry; ATTITUDE_TARGET every tick), and
   -> first ATTITUDE with roll > 1 deg (pipeline + vehicle dynamics + ATTITUDE's period),
   with ATTITUDE at its default 50 Hz and at 400 Hz.

Each runs on the physics model and, when models/data/hybrid_default.yaml exists, on the
hybrid model. Table, then one JSON line with every figure.

    python tools/bench_sitl.py                 # full: 60 s of jitter per model
    python tools/bench_sitl.py --seconds 10    # shorter jitter runs
    python tools/bench_sitl.py --rt-priority 10   # also jitter with SCHED_FIFO (needs CAP_SYS_NICE)
    python tools/bench_sitl.py --quick         # lockstep, start and N-vehicle figures only

Speedups are given against wall time and against this process's CPU time (`cpu_speedup`):
on a machine shared with other jobs the second is the steadier figure.
"""

from __future__ import annotations

import argparse
import json
import math
import multiprocessing as mp
import os
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from bench_warmup import DEFAULT_S as DEFAULT_WARMUP_S, warm_up  # noqa: E402

from models.loader import DATA_DIR, load_model  # noqa: E402
from models.position import PositionController, PositionTarget  # noqa: E402
from sitl.config import Endpoint, SitlConfig  # noqa: E402
from sitl.emulator import Emulator  # noqa: E402
from sitl.personality import Mode  # noqa: E402
from sitl.modes.state import Setpoint, SetpointKind  # noqa: E402

RATE_HZ = 400.0
# the performance issue's goals (#14), reported against, never asserted
LOCKSTEP_GOAL_X = {"hybrid": 100.0, "physics": 60.0}  # lockstep with full telemetry, x real time
RATIO_GOAL = 0.7  # emulator_vs_bare: the shell costs at most 30 % of a tick
START_GOAL_S = 0.5  # process start to the first HEARTBEAT on the wire
JITTER_GOAL_MS = 0.5  # real-time tick lateness p99 under the flood


def models() -> dict[str, Path]:
    out = {"physics": DATA_DIR / "physics_default.yaml"}
    if (DATA_DIR / "hybrid_default.yaml").exists():
        out["hybrid"] = DATA_DIR / "hybrid_default.yaml"
    return out


def hover(emu: Emulator, alt_m: float = 5.0) -> None:
    """Put the vehicle in GUIDED at alt_m (direct calls: the bench measures the loop, not a client)."""
    v = emu.vehicle
    v.set_mode(Mode.GUIDED)
    v.arm(force=False)
    v.setpoint = Setpoint(SetpointKind.POSITION, 0.0, PositionTarget((0.0, 0.0, -alt_m), (0.0, 0.0, 0.0), 0.0))
    v.flying_intent = True


def bare_speed(model_path: Path, sim_s: float) -> float:
    m = load_model(model_path)
    m.reset()
    pc = PositionController()
    tgt = PositionTarget((0.0, 0.0, -5.0), (0.0, 0.0, 0.0), 0.0)
    dt = 1.0 / RATE_HZ
    n = int(sim_s * RATE_HZ)
    t0, c0 = time.perf_counter(), time.process_time()
    for _ in range(n):
        m.step(pc.update(m.state, tgt, m.hover_thrust_norm, dt), dt)
    return {"speedup": sim_s / (time.perf_counter() - t0), "cpu_speedup": sim_s / (time.process_time() - c0)}


# the shell taken apart, by configuration alone: what each layer adds to the bare model's tick
LAYERS = {"vehicle_logic": "in memory, nobody listening: modes, failsafes, no syscalls, no telemetry",
          "udp_input": "+ a UDP socket polled every tick, nobody to push telemetry to",
          "full": "+ the full default telemetry pushed to one UDP peer (the goal's case)"}


def lockstep_speed(model_path: Path, sim_s: float, layer: str = "full") -> dict:
    from sitl.link import MemoryLink

    peer = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    peer.bind(("127.0.0.1", 0))
    targets = (Endpoint("127.0.0.1", peer.getsockname()[1]),) if layer == "full" else ()
    cfg = SitlConfig(model=str(model_path), bind=Endpoint("127.0.0.1", 0), lockstep=True, targets=targets)
    emu = Emulator(cfg, link=MemoryLink() if layer == "vehicle_logic" else None)
    hover(emu)
    emu.run(2.0)  # take off first
    tx0 = emu.link.stats.tx_packets
    t0, c0 = time.perf_counter(), time.process_time()
    emu.run(sim_s)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    tx = emu.link.stats.tx_packets - tx0
    z = emu.vehicle.state.pos_ned_m[2]
    emu.close()
    peer.close()
    return {"speedup": sim_s / wall, "cpu_speedup": sim_s / cpu, "telemetry_msgs_per_sim_s": tx / sim_s, "alt_m": -z}


def start_time(model_path: Path, trials: int) -> dict:
    """Wall time from launching `python -m sitl` to its first HEARTBEAT at a UDP peer."""
    peer = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    peer.bind(("127.0.0.1", 0))
    peer.settimeout(0.05)
    out: list[float] = []
    cpu: list[float] = []
    try:
        for _ in range(trials):
            t0 = time.perf_counter()
            proc = subprocess.Popen([sys.executable, "-m", "sitl", "--model", str(model_path), "--bind", "127.0.0.1:0",
                                     "--target", f"127.0.0.1:{peer.getsockname()[1]}"], cwd=ROOT,
                                    stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
            try:
                got = None
                while got is None and time.perf_counter() - t0 < 30.0:
                    try:
                        data = peer.recv(65535)
                    except socket.timeout:
                        continue
                    if len(data) > 9 and data[0] == 0xFD and data[7:10] == b"\0\0\0":  # MAVLink 2, msgid 0
                        got = time.perf_counter() - t0
                        cpu.append(_cpu_s(proc.pid))
                if got is not None:
                    out.append(got)
            finally:
                proc.terminate()
                proc.wait(10)
            while True:  # drain what the run left
                try:
                    peer.recv(65535)
                except socket.timeout:
                    break
    finally:
        peer.close()
    if not out:
        return {"trials": trials, "heartbeats": 0}
    c = [x for x in cpu if x == x]
    return {"first_heartbeat_p50_s": float(np.median(out)), "first_heartbeat_min_s": float(min(out)),
            "first_heartbeat_max_s": float(max(out)),
            "cpu_to_first_heartbeat_p50_s": float(np.median(c)) if c else None, "trials": trials,
            "heartbeats": len(out)}


def _cpu_s(pid: int) -> float:
    """User + system CPU seconds a process has used so far (Linux /proc; NaN elsewhere): on a
    shared machine the start's own cost, apart from waiting for a core."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
    except (OSError, ValueError, IndexError):
        return float("nan")


def n_vehicles(model_path: Path, n: int, sim_s: float) -> dict:
    """n lockstep emulators in this process, each pushing full telemetry to an in-memory
    client, stepped on one clock: vehicle-ticks per wall second."""
    from sitl.link import MemoryLink

    emus, clients = [], []
    for i in range(n):
        cfg = SitlConfig(model=str(model_path), bind=Endpoint("127.0.0.1", 0), lockstep=True, targets=(),
                         system_id=1 + i, seed=i)
        link = MemoryLink()
        clients.append(link.connect(target=True))
        emu = Emulator(cfg, link=link)
        hover(emu)
        emus.append(emu)
    ticks = int(sim_s * RATE_HZ)
    t0, c0 = time.perf_counter(), time.process_time()
    for k in range(ticks):
        for e in emus:
            e.step()
        if k % 100 == 99:  # the clients read what arrived (their queues stay short)
            for c in clients:
                while c.recv() is not None:
                    pass
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    for e in emus:
        e.close()
    return {"n": n, "vehicle_ticks_per_s": n * ticks / wall, "vehicle_ticks_per_cpu_s": n * ticks / cpu,
            "speedup_each": sim_s / wall}


def _flooder(port: int, rate: float, seconds: float) -> None:
    from pymavlink.dialects.v20 import ardupilotmega as mavlink

    mv = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
    pkts = [mv.heartbeat_encode(6, 8, 0, 0, 0).pack(mv), mv.rc_channels_override_encode(9, 1, *[1500] * 8).pack(mv),
            mv.command_long_encode(1, 1, 31337, 0, 0, 0, 0, 0, 0, 0, 0).pack(mv), os.urandom(40)]
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    t0, i = time.monotonic(), 0
    while time.monotonic() - t0 < seconds:
        burst_due = int((time.monotonic() - t0) * rate)
        while i < burst_due:
            s.sendto(pkts[i % len(pkts)], ("127.0.0.1", port))
            i += 1
        time.sleep(0.001)


def jitter(model_path: Path, seconds: float, flood_rate: float, rt_priority: int = 0) -> dict:
    peer = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    peer.bind(("127.0.0.1", 0))
    cfg = SitlConfig(model=str(model_path), bind=Endpoint("127.0.0.1", 0),
                     targets=(Endpoint("127.0.0.1", peer.getsockname()[1]),))
    emu = Emulator(cfg)
    hover(emu)
    fl = mp.get_context("spawn").Process(target=_flooder, args=(emu.link.local_addr[1], flood_rate, seconds + 1.0))
    fl.start()  # before raising our priority: the flooder must stay an ordinary process
    emu.jitter_s = []
    if rt_priority:
        from sitl.cli import set_realtime_priority

        set_realtime_priority(rt_priority)
    try:
        emu.run(seconds)
    finally:
        if rt_priority:
            set_realtime_priority(0)
    fl.join(10)
    skip = min(int(RATE_HZ), len(emu.jitter_s) // 2)  # the first second is start-up (half of a shorter run)
    j = np.array(emu.jitter_s[skip:]) * 1e3
    rx = emu.link.stats.rx_datagrams
    emu.close()
    peer.close()
    return {"p50_ms": float(np.percentile(j, 50)), "p99_ms": float(np.percentile(j, 99)), "max_ms": float(j.max()),
            "ticks": int(j.size), "flood_datagrams": rx, "overruns": emu.clock.overruns}


def latency(model_path: Path, trials: int, att_hz: float) -> dict:
    from pymavlink import mavutil

    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    # ATTITUDE_TARGET every tick: it shows the new reference as soon as the input is read
    proc = subprocess.Popen([sys.executable, "-m", "sitl", "--model", str(model_path), "--bind", f"127.0.0.1:{port}",
                             "--no-targets", "--param", "SR_ATGT_HZ=400", "--param", f"SR_ATT_HZ={att_hz:g}"],
                            cwd=ROOT, stderr=subprocess.DEVNULL)
    rng = np.random.default_rng(0)
    M = mavutil.mavlink
    try:
        g = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=255, source_component=190)
        deadline = time.monotonic() + 20
        hb = None
        while hb is None and time.monotonic() < deadline:
            g.mav.heartbeat_send(6, 8, 0, 0, 0)
            hb = g.recv_match(type="HEARTBEAT", blocking=True, timeout=0.5)

        def rc(roll):
            g.mav.rc_channels_override_send(1, 1, roll, 1500, 1500, 1500, 65535, 65535, 65535, 65535)

        def until(pred, wall_s):
            end = time.monotonic() + wall_s
            while time.monotonic() < end:
                m = g.recv_match(blocking=True, timeout=0.05)
                if m is not None and pred(m):
                    return m
            raise TimeoutError

        g.mav.command_long_send(1, 1, M.MAV_CMD_DO_SET_MODE, 0, 1, 2, 0, 0, 0, 0, 0)  # ALT_HOLD
        g.mav.rc_channels_override_send(1, 1, 1500, 1500, 1000, 1500, 0, 0, 0, 0)
        time.sleep(0.2)
        g.mav.command_long_send(1, 1, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
        t_end = time.monotonic() + 4.0
        while time.monotonic() < t_end:  # climb
            g.mav.rc_channels_override_send(1, 1, 1500, 1500, 1800, 1500, 0, 0, 0, 0)
            g.recv_match(blocking=True, timeout=0.05)
        pipeline, physical = [], []
        for _ in range(trials):
            t_end = time.monotonic() + 1.5 + rng.uniform(0.0, 0.1)  # random phase vs the telemetry
            while time.monotonic() < t_end:  # settle level
                rc(1500)
                g.recv_match(blocking=True, timeout=0.05)
            while g.recv_match(blocking=False) is not None:
                pass
            t0 = time.monotonic()
            rc(1800)
            until(lambda m: m.get_type() == "ATTITUDE_TARGET" and
                  2 * math.atan2(m.q[1], m.q[0]) > math.radians(5), 2.0)
            pipeline.append(time.monotonic() - t0)
            until(lambda m: m.get_type() == "ATTITUDE" and m.roll > math.radians(1), 2.0)
            physical.append(time.monotonic() - t0)
        g.close()
    finally:
        proc.terminate()
        proc.wait(10)
    p, q = np.array(pipeline) * 1e3, np.array(physical) * 1e3
    return {"to_attitude_target_p50_ms": float(np.median(p)), "to_attitude_target_max_ms": float(p.max()),
            "to_attitude_p50_ms": float(np.median(q)), "to_attitude_max_ms": float(q.max()), "trials": trials,
            "attitude_hz": att_hz}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=60.0, help="real-time jitter run per model [s]")
    ap.add_argument("--lockstep-seconds", type=float, default=30.0, help="simulated seconds of the lockstep run")
    ap.add_argument("--flood-rate", type=float, default=5000.0, help="flood packets per second")
    ap.add_argument("--trials", type=int, default=10, help="latency trials")
    ap.add_argument("--repeats", type=int, default=5, help="lockstep and bare runs (interleaved; best of each)")
    ap.add_argument("--start-trials", type=int, default=5, help="process starts timed per model")
    ap.add_argument("--vehicles", default="1,10,50", help="N-vehicle counts, comma separated ('' = skip)")
    ap.add_argument("--vehicle-seconds", type=float, default=2.0, help="simulated seconds of each N-vehicle run")
    ap.add_argument("--quick", action="store_true", help="lockstep, start and N-vehicle figures only (no jitter, "
                    "no latency)")
    ap.add_argument("--rt-priority", type=int, default=0, metavar="N",
                    help="also measure jitter with SCHED_FIFO priority N (Linux, needs CAP_SYS_NICE)")
    ap.add_argument("--model", action="append", default=[], metavar="PATH",
                    help="also bench this model file (repeatable)")
    ap.add_argument("--warmup-s", type=float, default=DEFAULT_WARMUP_S,
                    help="spin the CPU this long first [s]: an idle core runs 30-50 %% slower "
                    "for its first 5-10 s of load (tools/bench_warmup.py)")
    a = ap.parse_args(argv)
    warm_up(a.warmup_s)
    out: dict = {"rate_hz": RATE_HZ, "cpus": os.cpu_count(), "loadavg_before": list(os.getloadavg()), "models": {}}
    todo = models()
    todo.update({Path(p).stem: Path(p) for p in a.model})
    counts = [int(x) for x in a.vehicles.split(",") if x.strip()]
    for name, path in todo.items():
        print(f"[{name}] lockstep ...", file=sys.stderr)
        # interleaved repeats, best of each: this VM's speed drifts by tens of per cent between
        # runs a second apart, and the ratio must compare the two under the same conditions
        bares, runs = [], {layer: [] for layer in LAYERS}
        for _ in range(a.repeats):
            bares.append(bare_speed(path, 10.0))
            for layer, got in runs.items():
                got.append(lockstep_speed(path, a.lockstep_seconds / a.repeats, layer))
        bare = max(bares, key=lambda r: r["speedup"])
        lss = runs["full"]
        ls = {**max(lss, key=lambda r: r["speedup"]), "speedup_runs": [r["speedup"] for r in lss]}
        # each layer's best as a ratio to the bare model's best: how much of the gap it makes
        layers = {layer: {"speedup": max(x["speedup"] for x in got),
                          "vs_bare": max(x["speedup"] for x in got) / bare["speedup"],
                          "us_per_tick_over_bare": 1e6 / RATE_HZ * (1 / max(x["speedup"] for x in got)
                                                                     - 1 / bare["speedup"])}
                  for layer, got in runs.items()}
        r = out["models"][name] = {"lockstep": {**ls, "bare_model_speedup": bare["speedup"],
                                                "bare_model_cpu_speedup": bare["cpu_speedup"],
                                                "emulator_vs_bare": ls["speedup"] / bare["speedup"],
                                                "emulator_vs_bare_cpu": ls["cpu_speedup"] / bare["cpu_speedup"],
                                                "layers": layers}}
        print(f"[{name}] start ...", file=sys.stderr)
        r["start"] = start_time(path, a.start_trials)
        if counts:
            print(f"[{name}] N vehicles {counts} ...", file=sys.stderr)
            r["n_vehicles"] = [n_vehicles(path, n, a.vehicle_seconds) for n in counts]
        if a.quick:
            continue
        print(f"[{name}] jitter {a.seconds:g} s under a {a.flood_rate:g}/s flood ...", file=sys.stderr)
        r["jitter"] = jitter(path, a.seconds, a.flood_rate)
        if a.rt_priority:
            print(f"[{name}] jitter again at SCHED_FIFO {a.rt_priority} ...", file=sys.stderr)
            r["jitter_rt_priority"] = {**jitter(path, a.seconds, a.flood_rate, a.rt_priority), "priority": a.rt_priority}
        print(f"[{name}] latency ...", file=sys.stderr)
        r["latency"] = latency(path, a.trials, 50.0)
        r["latency_attitude_400hz"] = latency(path, a.trials, 400.0)
    print(f"{'model':<8} {'lockstep x':>10} {'(cpu)':>6} {'bare x':>7} {'(cpu)':>6} {'ratio':>5} {'(cpu)':>5} "
          f"{'msgs/s':>6} {'start s':>7} {'(min)':>6} {'(cpu)':>6}")
    for name, r in out["models"].items():
        ls, st = r["lockstep"], r["start"]
        print(f"{name:<8} {ls['speedup']:>10.1f} {ls['cpu_speedup']:>6.1f} {ls['bare_model_speedup']:>7.1f} "
              f"{ls['bare_model_cpu_speedup']:>6.1f} {ls['emulator_vs_bare']:>5.2f} {ls['emulator_vs_bare_cpu']:>5.2f} "
              f"{ls['telemetry_msgs_per_sim_s']:>6.0f} {st.get('first_heartbeat_p50_s', math.nan):>7.3f} "
              f"{st.get('first_heartbeat_min_s', math.nan):>6.3f} {st.get('cpu_to_first_heartbeat_p50_s') or math.nan:>6.3f}")
    print(f"{'model':<8} {'layer':<14} {'lockstep x':>10} {'vs bare':>7} {'us/tick over bare':>17}")
    for name, r in out["models"].items():
        for layer, x in r["lockstep"]["layers"].items():
            print(f"{name:<8} {layer:<14} {x['speedup']:>10.1f} {x['vs_bare']:>7.2f} "
                  f"{x['us_per_tick_over_bare']:>17.2f}   {LAYERS[layer]}")
    for name, r in out["models"].items():
        for v in r.get("n_vehicles", []):
            print(f"{name:<8} N = {v['n']:>3}: {v['vehicle_ticks_per_s']:>8.0f} vehicle-ticks/s "
                  f"({v['vehicle_ticks_per_cpu_s']:.0f} per CPU s), each at {v['speedup_each']:.1f}x")
    if not a.quick:
        print(f"{'model':<8} {'jit p50':>7} {'p99':>6} {'max':>6} ms | {'cmd->ATT_TGT':>12} {'->ATT@50Hz':>10} "
              f"{'->ATT@400Hz':>11} ms (p50)")
        for name, r in out["models"].items():
            jt, lat, lf = r["jitter"], r["latency"], r["latency_attitude_400hz"]
            print(f"{name:<8} {jt['p50_ms']:>7.3f} {jt['p99_ms']:>6.3f} {jt['max_ms']:>6.2f}    | "
                  f"{lat['to_attitude_target_p50_ms']:>12.1f} {lat['to_attitude_p50_ms']:>10.1f} "
                  f"{lf['to_attitude_p50_ms']:>11.1f}")
            if "jitter_rt_priority" in r:
                j = r["jitter_rt_priority"]
                print(f"{name:<8} jitter at SCHED_FIFO {j['priority']}: p50 {j['p50_ms']:.3f}  p99 {j['p99_ms']:.3f}  "
                      f"max {j['max_ms']:.2f} ms")
    goals = {}
    for n, r in out["models"].items():
        ls = r["lockstep"]
        g = goals[n] = {f"lockstep_ge_{LOCKSTEP_GOAL_X.get(n, 0):g}x": ls["speedup"] >= LOCKSTEP_GOAL_X.get(n, 0),
                        f"emulator_vs_bare_ge_{RATIO_GOAL:g}": ls["emulator_vs_bare"] >= RATIO_GOAL,
                        f"start_le_{START_GOAL_S:g}s": r["start"].get("first_heartbeat_p50_s", math.inf) <= START_GOAL_S}
        if "jitter" in r:
            g[f"jitter_p99_le_{JITTER_GOAL_MS:g}ms"] = r["jitter"]["p99_ms"] <= JITTER_GOAL_MS
        if "jitter_rt_priority" in r:
            g[f"jitter_rt_p99_le_{JITTER_GOAL_MS:g}ms"] = r["jitter_rt_priority"]["p99_ms"] <= JITTER_GOAL_MS
    out["goals_met"] = goals
    print("goals: " + "; ".join(f"{n}: " + ", ".join(f"{k} {'yes' if ok else 'NO'}" for k, ok in g.items())
                                for n, g in goals.items()))
    out["loadavg_after"] = list(os.getloadavg())
    print(f"load average before/after: {out['loadavg_before'][0]:.1f} / {out['loadavg_after'][0]:.1f} "
          f"on {out['cpus']} CPUs (other jobs share this machine)")
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())

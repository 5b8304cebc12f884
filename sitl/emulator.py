"""The emulator loop: clock -> link input -> vehicle -> model step -> telemetry -> link.

One tick: take what arrived (and due scripted input), let the vehicle decide the pilot
command, step the model by dt = 1 / rate, then send the telemetry due at this tick. Every
packet sent or received is written to the tlog with the *simulated* time, so a lockstep run
with the same seed and script produces the same bytes.
"""

from __future__ import annotations

import gc
import math
import sys
import threading
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from models.loader import load_model
from models.schema import Fields, SchemaError, load_document
from models.vehicle import Serializable, VehicleModel, VehicleState
from sitl import battery, codec, params as P, telemetry
from sitl.clock import Clock
from sitl.codec import Msg
from sitl.config import SitlConfig
from sitl.access import Access
from sitl.link import SCRIPT_PEER, Link, Packer, UdpLink, complete_fields, message_name
from sitl.signing import Signing, is_signed_frame, load_key
from sitl.telemetry_compose import Composer
from sitl.tlog import TlogWriter
from sitl.personality import PERSONALITIES
from sitl.vehicle import Vehicle

INT32_MAX = 2**31 - 1
LOCKSTEP_EPOCH_UNIX_S = 1_767_225_600  # 2026-01-01: SYSTEM_TIME base when no wall clock is used
PARAMS_PER_TICK = 8
SCRIPT_KIND = "sitl_script"
LOG_PEER = ("tlog", 0)  # the log gets the default-rate telemetry even when nobody listens


@dataclass(frozen=True)
class ScriptEvent:
    t_s: float
    msg: Msg
    src_system: int
    src_component: int


def load_script(path: str | Path, system_id: int) -> list[ScriptEvent]:
    """Timed input messages: events: [{t_s, name, fields, src_system?, src_component?}].
    Missing fields are 0; target_system/target_component default to this vehicle."""
    doc = load_document(path, SCRIPT_KIND)
    top = Fields(doc, str(path))
    top.get_str("kind")
    if top.get_int("schema_version") != 1:
        raise top.error("schema_version", "this version reads 1")
    raw = top.get_any("events")
    top.done()
    if not isinstance(raw, list):
        raise SchemaError(f"{path}: 'events' must be a list")
    out = []
    for i, ev in enumerate(raw):
        f = Fields(ev, str(path), f"events[{i}]")
        t = f.get_float("t_s", min=0.0)
        name = f.get_str("name").upper()
        fields = f.get_any("fields", {}) or {}
        src_s = f.get_int("src_system", 255, min=1, max=255)
        src_c = f.get_int("src_component", 190, min=0, max=255)
        f.done()
        if not isinstance(fields, dict):
            raise f.error("fields", "must be a mapping")
        try:
            known = complete_fields(name, {})
            fields = {**{k: v for k, v in (("target_system", system_id), ("target_component", 1)) if k in known},
                      **fields}
            full = complete_fields(name, fields)
        except KeyError as e:
            raise f.error("name", str(e.args[0])) from None
        out.append(ScriptEvent(t, Msg(name, full), src_s, src_c))
    return sorted(out, key=lambda e: e.t_s)


def _finite_state(s: VehicleState) -> bool:
    # one NaN/inf anywhere makes the sum non-finite (so does a blow-up past 1e308: also a reset);
    # spelled out, a third the cost of four sum() calls on the tick's path
    p, v, q, w = s.pos_ned_m, s.vel_ned_m_s, s.q_wxyz, s.omega_frd_rad_s
    return math.isfinite(p[0] + p[1] + p[2] + v[0] + v[1] + v[2] + q[0] + q[1] + q[2] + q[3] + w[0] + w[1] + w[2]
                         + s.thrust_n)


class Emulator:
    """One vehicle: `link` is any Link (default: UDP on cfg.bind, pushing to cfg.targets; a
    MemoryLink for in-process clients stepping it in lockstep)."""

    def __init__(self, cfg: SitlConfig, model: VehicleModel | None = None, link: Link | None = None):
        self.cfg = cfg
        self.pers = PERSONALITIES[cfg.personality]
        self.home = cfg.home.tuple
        self.model_path = str(cfg.model_path())
        model = model if model is not None else load_model(self.model_path)
        model.reset()
        model_doc = model.to_dict() if isinstance(model, Serializable) else None
        self.params, model_names = P.build_store(self.pers.name, model_doc)
        self.clock = Clock(cfg.rate_hz, cfg.speedup, cfg.lockstep)
        self.dt = self.clock.dt
        self.rng = np.random.default_rng(cfg.seed)
        key = load_key(cfg.signing_key) if cfg.signing_key else None
        self.signing = Signing(key if key and any(key) else None)  # all-zero key = signing off
        self.packer = Packer(cfg.system_id, 1, cfg.mavlink_version, self.signing)
        self.link: Link = link if link is not None else UdpLink(cfg.bind.addr, tuple(t.addr for t in cfg.targets),
                                                                cfg.max_peers)
        self.on_send = None  # optional callable(msg, peer): sees every non-telemetry message sent
        self.sched = telemetry.Scheduler(cfg.rate_hz, {n: self.params[telemetry.rate_param(n)]
                                                        for n in telemetry.STREAM_NAMES})
        self.vehicle = Vehicle(self.pers, model, self.params, model_names, self.home, cfg.system_id, self.send,
                               self._message_interval, self._request_message, self._data_stream, cfg.params_file)
        self.params.observers.append(self._param_changed)
        for name, value in cfg.params.items():
            why = self.params.set(name, value)
            if why:
                raise SchemaError(f"config params: {why}")
        if cfg.params_file and Path(cfg.params_file).exists():
            for problem in self.params.load(cfg.params_file):
                self.vehicle.status(codec.MAV_SEVERITY_WARNING, problem)
        self.access = Access(self.signing, cfg.system_id, cfg.gcs_sysids, not cfg.signing_strict, cfg.signing_key,
                             self.vehicle.status)
        self.vehicle.boot()
        self.log = TlogWriter(cfg.log, overwrite=True) if cfg.log else None
        self.script = load_script(cfg.script, cfg.system_id) if cfg.script else []
        self._script_i = 0
        self._script_packers: dict[tuple[int, int], Packer] = {}
        self.battery = battery.BatteryState()
        self._battery_t = 0.0  # simulated time of the battery's last sample [s]
        self.epoch_unix_s = LOCKSTEP_EPOCH_UNIX_S if cfg.lockstep else time.time()
        self.nonfinite_steps = 0
        self.log_error = ""
        self.handler_errors = 0
        self.last_handler_error = ""
        self.busy_frac = 0.0
        self._stop = threading.Event()
        self.jitter_s: list[float] | None = None  # set to a list to record each tick's start lateness
        self.compose = Composer(self)
        self._peers_src: list | None = None
        self._peers_logged: list = []

    # ------------------------------------------------------------------ output
    def send(self, msg: Msg, peer=None) -> None:
        """Send a message to `peer` (None: every peer) and log it."""
        data = self.packer.pack(msg)
        self.link.send_bytes(data, peer)
        if self.on_send is not None:
            self.on_send(msg, peer)
        if self.log is not None:
            self._log(data)

    def _log(self, data: bytes) -> None:
        if self.log is None:  # a write failed earlier in this tick: logging has stopped (said once)
            return
        try:
            self.log.write(self.clock.time_us, data)
        except OSError as e:  # disk full, file gone: say so loudly, stop logging, keep flying
            self.log_error = f"{self.cfg.log}: {e.strerror or e} after {self.log.packets} packets"
            log, self.log = self.log, None
            try:
                log.close()
            except OSError:
                pass
            print(f"sitl: LOG LOST: {self.log_error}; logging stopped", file=sys.stderr)
            self.vehicle.status(codec.MAV_SEVERITY_CRITICAL, "Log write failed; logging stopped")

    def _send_bytes(self, data: bytes, peers) -> None:
        for p in peers:
            self.link.send_bytes(data, p)
        if self.log is not None:
            self._log(data)

    # ------------------------------------------------------------------ vehicle callbacks
    def _param_changed(self, name: str, value: float) -> None:
        if name.startswith("SR_"):
            for n in telemetry.STREAM_NAMES:
                if telemetry.rate_param(n) == name:
                    self.sched.set_default(n, value)

    def _message_interval(self, msg_id: int, interval_us: int | None, peer) -> int:
        name = message_name(msg_id)
        if name not in telemetry.STREAM_KEYS:
            return codec.MAV_RESULT_DENIED
        if interval_us is None:  # GET_MESSAGE_INTERVAL
            hz = self.sched.rate_hz_of(peer, name)
            self.send(codec.message_interval(msg_id, min(int(round(1e6 / hz)), INT32_MAX) if hz > 0 else -1), peer)
            return codec.MAV_RESULT_ACCEPTED
        if interval_us > INT32_MAX:  # MESSAGE_INTERVAL.interval_us is int32: not representable
            return codec.MAV_RESULT_DENIED
        if interval_us == -1:
            self.sched.set_rate(peer, name, 0.0)
        elif interval_us == 0:
            self.sched.set_rate(peer, name, None)
        elif interval_us > 0:
            self.sched.set_rate(peer, name, min(self.cfg.rate_hz, 1e6 / interval_us))
        else:
            return codec.MAV_RESULT_DENIED
        return codec.MAV_RESULT_ACCEPTED

    def _request_message(self, msg_id: int, peer) -> bool:
        name = message_name(msg_id)
        if name == "AUTOPILOT_VERSION":
            msg = codec.autopilot_version(self.pers.capabilities(), self.pers.flight_sw_version,
                                          0x4D51000000000000 | self.cfg.system_id)
        elif name in telemetry.STREAM_KEYS:
            msg = self.build(name)
        else:
            return False
        self.send(msg, peer)
        return True

    def _data_stream(self, stream_id: int, rate_hz: int, start: int, peer) -> None:
        self.sched.set_stream(peer, stream_id, float(rate_hz), bool(start))

    # ------------------------------------------------------------------ telemetry
    def rejects(self) -> tuple[int, int, int, int, int]:
        """errors_comm and errors_count1..4 of SYS_STATUS: total (including packets refused by
        signing or the GCS allow-list); bad CRC; framing (garbage, truncated); wrong target;
        unusable values (NaN, bad quaternion, out-of-range PWM)."""
        st, c = self.link.stats, self.vehicle.counters
        framing = st.rx_bad_data + st.rx_truncated
        total = st.rx_bad_crc + framing + c.wrong_target + c.invalid + self.access.stats.total
        return total, st.rx_bad_crc, framing, c.wrong_target, c.invalid

    def build(self, name: str) -> Msg:
        """The telemetry message `name` for the current state (KeyError if not telemetry)."""
        return self.compose.msg(name)

    # ------------------------------------------------------------------ loop
    def _inject_script(self, t: float) -> None:
        while self._script_i < len(self.script) and self.script[self._script_i].t_s <= t + 1e-12:
            ev = self.script[self._script_i]
            self._script_i += 1
            key = (ev.src_system, ev.src_component)
            packer = self._script_packers.get(key)
            if packer is None:
                packer = self._script_packers[key] = Packer(ev.src_system, ev.src_component, 2)
            for inb in self.link.inject(packer.pack(ev.msg), SCRIPT_PEER):
                self._receive(inb)

    def _receive(self, inb) -> None:
        if not self.access.admit(inb):  # refused (counted), or SETUP_SIGNING (consumed)
            return
        if self.log is not None:
            self._log(inb.raw)
        try:
            self.vehicle.handle(inb.msg, inb.src_system, inb.src_component, inb.peer)
        except Exception as e:  # a handler bug on odd input must not stop the vehicle; tests assert 0
            self.handler_errors += 1
            self.last_handler_error = f"{inb.msg.name}: {type(e).__name__}: {e}"

    def step(self) -> None:
        """One tick."""
        v = self.vehicle
        t = self.clock.t_s
        if self.script:
            self._inject_script(t)
        if self.signing.key is not None:  # the outgoing timestamp matters only while signing
            self.signing.refresh()
        for inb in self.link.poll():
            if is_signed_frame(inb.raw):  # the verdict the access policy acts on
                inb = inb._replace(auth=self.signing.check(inb.raw))
            self._receive(inb)
        cmd = v.update(t, self.dt)
        state = v.model.step(cmd, self.dt)
        if not _finite_state(state):  # a model blew up: never let NaN reach the wire
            self.nonfinite_steps += 1
            state = v.model.reset(v.state)
            v.model_fault()
        v.after_step(state)
        if v.checks_due:  # the battery monitor samples at the checks' rate, as AP_BattMonitor reads at 10 Hz:
            # the current now, times the time since the last sample
            self.battery = battery.step(self.battery, battery.current_for_thrust(cmd.thrust_norm, v.armed),
                                        t + self.dt - self._battery_t)
            self._battery_t = t + self.dt
            v.check_battery(battery.remaining_frac(self.battery, v.p["BATT_CAPACITY"]))
        tick = self.clock.advance()
        if v.param_queue:
            peer, names = v.param_queue[0]
            for name in names[:PARAMS_PER_TICK]:
                self.send(v.param_msg(name), peer)
            del names[:PARAMS_PER_TICK]
            if not names:
                v.param_queue.pop(0)
        peers = self.link.peers
        if v.s.mode_changed:  # clients (MAVSDK) watch the heartbeat for mode changes: tell them now
            v.s.mode_changed = False  # (the first tick sends every stream, the HEARTBEAT included: telemetry.py)
            self._send_bytes(self.packer.pack(self.build("HEARTBEAT")), peers)
        if self.log is not None:  # one list per peer set, so the scheduler knows it by identity
            if peers is not self._peers_src:
                self._peers_src, self._peers_logged = peers, peers + [LOG_PEER]
            peers = self._peers_logged
        due = self.sched.due_pairs(tick, peers)
        if due:
            self._send_telemetry(due)

    def _send_telemetry(self, due) -> None:
        """Every due message composed from this tick's state (its Euler angles computed once),
        framed once however many peers it goes to, logged, and sent as one datagram per peer
        (several if they pass MAX_DATAGRAM_BYTES): one sendto a tick, not one a message."""
        v = self.vehicle
        s = v.state
        e = s.euler_rad
        clk = self.clock
        ms, us = clk.time_ms, clk.time_us
        values = self.compose.values
        packer = self.packer
        frame = packer.wire.pack_values if packer.fast else None  # unsigned MAVLink 2: straight to the layouts
        out: dict = {}
        logged: list[bytes] = []
        for name, to in due:
            if name == "SERVO_OUTPUT_RAW" and not s.rotor_rad_s:
                continue
            vals = values[name](v, s, e, ms, us)
            data = frame(name, vals) if frame is not None else packer.pack(self.compose.msg_of(name, vals))
            for p in to:
                if p is LOG_PEER:
                    logged.append(data)
                else:
                    got = out.get(p)
                    if got is None:
                        out[p] = [data]
                    else:
                        got.append(data)
        send = self.link.send_frames
        for p, batch in out.items():
            send(batch, p)
        for data in logged:
            self._log(data)

    def run(self, duration_s: float | None = None) -> None:
        """Run until stop(), or for duration_s of simulated time (config duration if None)."""
        dur = self.cfg.duration_s if duration_s is None else duration_s
        end_tick = self.clock.tick + int(round(dur * self.cfg.rate_hz)) if dur > 0 else None
        gc.freeze()  # the long-lived objects built so far never need scanning: shorter GC pauses
        self.clock.start()
        stopped, step, clk = self._stop.is_set, self.step, self.clock
        if self.cfg.lockstep:  # no pacing, and no load to report (SYS_STATUS load stays 0)
            while not stopped() and (end_tick is None or clk.tick < end_tick):
                step()
            return
        busy = 0.0
        window_start = time.perf_counter()
        while not stopped() and (end_tick is None or clk.tick < end_tick):
            t0 = time.perf_counter()
            step()
            now = time.perf_counter()
            busy += now - t0
            if now - window_start >= 1.0:
                self.busy_frac = min(1.0, busy / (now - window_start))
                busy, window_start = 0.0, now
            clk.wait_for_next()
            if self.jitter_s is not None:
                self.jitter_s.append(clk.last_jitter_s)

    def stop(self) -> None:
        self._stop.set()

    def close(self) -> None:
        if self.log is not None:
            try:
                self.log.close()
            except OSError as e:
                self.log_error = f"{self.cfg.log}: {e.strerror or e} when closing"
                print(f"sitl: LOG LOST: {self.log_error}", file=sys.stderr)
        self.link.close()

    def start_thread(self, duration_s: float | None = None) -> threading.Thread:
        th = threading.Thread(target=self.run, args=(duration_s,), daemon=True, name="sitl")
        th.start()
        return th

    def summary(self) -> dict[str, Any]:
        st = self.link.stats
        return {"t_s": self.clock.t_s, "ticks": self.clock.tick, "rx_packets": st.rx_packets,
                "tx_packets": st.tx_packets, "rejects": self.rejects()[0], "overruns": self.clock.overruns,
                "nonfinite_steps": self.nonfinite_steps,
                "handler_errors": self.handler_errors, "log_error": self.log_error, "signing": self.signing.active,
                "refused": {k: v for k, v in asdict(self.access.stats).items() if k != "by_name"},
                "last_reject": self.vehicle.s.last_reject}

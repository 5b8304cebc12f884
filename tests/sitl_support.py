"""Shared helpers of the tests/test_sitl_*.py suites (no tests here).

The emulator runs in-process on a thread, sped up, bound to 127.0.0.1 on an OS-assigned
port and pushing nowhere; the client is plain pymavlink (mavutil), what users script with.
Every wait has a wall-clock timeout and also a *simulated* time budget read from the
telemetry's time_boot_ms, so tests do not depend on how fast the machine is.
"""

from __future__ import annotations

import math
import time
from dataclasses import replace

from pymavlink import mavutil

from sitl.config import Endpoint, SitlConfig
from sitl.emulator import Emulator

WALL_TIMEOUT_S = 60.0


def make_emulator(speedup: float = 8.0, **kw) -> Emulator:
    cfg = SitlConfig(bind=Endpoint("127.0.0.1", 0), targets=(), speedup=speedup)
    params = kw.pop("params", {})
    cfg = replace(cfg, **kw, params=params)
    return Emulator(cfg)


class Gcs:
    """A pymavlink ground station talking to an emulator on `port`."""

    def __init__(self, port: int, sysid: int = 255, target_system: int = 1, signing_key: bytes | None = None):
        self.m = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=sysid,
                                           source_component=190, dialect="ardupilotmega")
        if signing_key is not None:  # sign what we send; accept only correctly signed packets
            self.m.setup_signing(signing_key, sign_outgoing=True)
        self.mav = self.m.mav
        self.ts = target_system
        self.last: dict[str, object] = {}
        self.sim_ms = 0
        self.heartbeat()

    def heartbeat(self) -> None:
        self.mav.heartbeat_send(mavutil.mavlink.MAV_TYPE_GCS, mavutil.mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)

    def recv(self, timeout: float = 0.5):
        m = self.m.recv_match(blocking=True, timeout=timeout)
        if m is not None:
            t = m.get_type()
            if t == "BAD_DATA":
                return None
            self.last[t] = m
            tb = getattr(m, "time_boot_ms", None)
            if tb is not None and m.get_srcSystem() == self.ts:
                self.sim_ms = max(self.sim_ms, tb)
        return m

    def wait(self, type_, cond=None, sim_s: float = 10.0, wall_s: float = WALL_TIMEOUT_S, keep=None):
        """First message of type_ (str or tuple) satisfying cond, within sim_s simulated
        seconds; `keep()` is called between receives (e.g. to keep sending overrides)."""
        types = (type_,) if isinstance(type_, str) else tuple(type_)
        start_ms, t0 = self.sim_ms, time.monotonic()
        while True:
            if keep is not None:
                keep()
            m = self.recv(0.2)
            if m is not None and m.get_type() in types and (cond is None or cond(m)):
                return m
            if self.sim_ms - start_ms > sim_s * 1000 or time.monotonic() - t0 > wall_s:
                raise AssertionError(f"no {types} matching within {sim_s} s sim "
                                     f"(waited {(self.sim_ms - start_ms) / 1000:.1f} s sim)")

    def fly_for(self, sim_s: float, keep=None, wall_s: float = WALL_TIMEOUT_S) -> None:
        """Receive (and optionally keep sending) for sim_s simulated seconds."""
        start_ms, t0 = self.sim_ms, time.monotonic()
        while self.sim_ms - start_ms < sim_s * 1000:
            if keep is not None:
                keep()
            self.recv(0.2)
            if time.monotonic() - t0 > wall_s:
                raise AssertionError("emulator stopped sending telemetry")

    def drain(self) -> None:
        """Consume what is already queued (so sim-time budgets start from now, not a backlog)."""
        while self.m.recv_match(blocking=False) is not None:
            pass

    def command(self, cmd: int, *params: float, sim_s: float = 5.0, target_system: int | None = None):
        self.drain()
        p = list(params) + [0.0] * (7 - len(params))
        self.mav.command_long_send(self.ts if target_system is None else target_system, 1, cmd, 0, *p)
        return self.wait("COMMAND_ACK", lambda m: m.command == cmd, sim_s=sim_s)

    def set_mode(self, custom_mode: int):
        return self.command(mavutil.mavlink.MAV_CMD_DO_SET_MODE,
                            mavutil.mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, custom_mode)

    def arm(self, force: bool = False):
        return self.command(mavutil.mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1, 21196 if force else 0)

    def pos(self):
        m = self.wait("LOCAL_POSITION_NED")
        return (m.x, m.y, m.z)

    def close(self) -> None:
        self.m.close()


def dist(a, b) -> float:
    return math.dist(a, b)


class Running:
    """Context manager: an emulator on a thread plus a connected Gcs."""

    def __init__(self, emu: Emulator, sysid: int = 255, signing_key: bytes | None = None):
        self.emu = emu
        self.sysid = sysid
        self.signing_key = signing_key

    def __enter__(self) -> tuple[Emulator, Gcs]:
        self.thread = self.emu.start_thread()
        self.gcs = Gcs(self.emu.link.local_addr[1], self.sysid, self.emu.cfg.system_id, self.signing_key)
        self.gcs.wait("HEARTBEAT", sim_s=5.0)
        return self.emu, self.gcs

    def __exit__(self, *exc) -> None:
        self.emu.stop()
        self.thread.join(timeout=10.0)
        self.gcs.close()
        self.emu.close()

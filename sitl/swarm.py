"""N vehicles in one emulator process, on one clock.

Each vehicle is a whole `sitl.emulator.Emulator` (everything a single vehicle accepts),
built from its own SitlConfig; the swarm only steps them together. Instance numbering is
ArduPilot SITL's: vehicle i gets system id base + i and listens on UDP port base + 10·i,
and every vehicle pushes to the same ground-station ports with its own sysid, so one
QGroundControl or MAVProxy sees N vehicles. Vehicle i's home is the swarm home moved by its
offset (north, east, down) — its local NED origin, as on a real vehicle, is its own home.

One tick of the swarm = one tick of every vehicle, in sysid order: lockstep runs as fast as
the CPU allows and, with the same seed and scripts, writes the same bytes to every log.
The optional contact check (every CONTACT_CHECK_HZ) reports two vehicles closer than a
radius with a STATUSTEXT from both and a line on stderr.
"""

from __future__ import annotations

import gc
import math
import sys
import threading
from dataclasses import replace
from pathlib import Path

import numpy as np

from models import frames
from models.schema import Fields, SchemaError, load_document
from sitl import codec
from sitl.clock import Clock
from sitl.config import Endpoint, Home, SitlConfig

KIND = "sitl_swarm"
SCHEMA_VERSION = 1
PORT_STRIDE = 10  # ArduPilot SITL: instance i on base port + 10 i
CONTACT_CHECK_HZ = 20.0  # a 5 m/s closing speed moves 0.25 m between checks


def instance_config(base: SitlConfig, i: int, offset_ned_m: tuple[float, float, float] = (0.0, 0.0, 0.0),
                    model: str | None = None, script: str | None = None) -> SitlConfig:
    """Vehicle i of a swarm built on `base`: sysid, port, seed, home and log of instance i."""
    sysid = base.system_id + i
    if sysid > 255:
        raise SchemaError(f"swarm vehicle {i}: system id {sysid} > 255 (base sysid {base.system_id})")
    port = base.bind.port + PORT_STRIDE * i if base.bind.port else 0
    if port > 65535:
        raise SchemaError(f"swarm vehicle {i}: port {port} > 65535")
    n, e, d = offset_ned_m
    lat, lon, alt = frames.ned_to_geodetic((n, e, d), base.home.tuple)
    log = base.log
    if log and i > 0:
        p = Path(log)
        log = str(p.with_name(f"{p.stem}_{sysid}{p.suffix}"))
    params_file = base.params_file
    if params_file and i > 0:
        p = Path(params_file)
        params_file = str(p.with_name(f"{p.stem}_{sysid}{p.suffix}"))
    return replace(base, system_id=sysid, bind=Endpoint(base.bind.host, port), seed=base.seed + i,
                   home=Home(lat, lon, alt), log=log, params_file=params_file,
                   model=model if model is not None else base.model,
                   script=script if script is not None else base.script)


def line_configs(base: SitlConfig, count: int, spacing_m: float) -> list[SitlConfig]:
    """`--count N`: N vehicles in a line to the east of the home, spacing_m apart."""
    if not 1 <= count <= 255:
        raise SchemaError(f"--count must be in 1..255, got {count}")
    return [instance_config(base, i, (0.0, spacing_m * i, 0.0)) for i in range(count)]


def load_swarm(path: str | Path, base: SitlConfig) -> tuple[list[SitlConfig], float]:
    """A swarm file (kind sitl_swarm): per vehicle model, sysid, home offset; returns the
    vehicles' configs and the contact radius (0 = no check)."""
    doc = load_document(path, KIND)
    top = Fields(doc, str(path))
    top.get_str("kind")
    if top.get_int("schema_version") != SCHEMA_VERSION:
        raise top.error("schema_version", f"this version reads {SCHEMA_VERSION}")
    radius = top.get_float("contact_radius_m", 0.0, min=0.0)
    model = top.get_str("model", base.model)
    raw = top.get_any("vehicles")
    top.done()
    if not isinstance(raw, list) or not raw:
        raise SchemaError(f"{path}: 'vehicles' must be a non-empty list")
    out: list[SitlConfig] = []
    for i, v in enumerate(raw):
        f = Fields(v, str(path), f"vehicles[{i}]")
        offset = f.get_floats("offset_ned_m", 3, [0.0, 0.0, 0.0])
        cfg = instance_config(base, i, (offset[0], offset[1], offset[2]), f.get_str("model", model),
                              f.get_str("script", base.script))
        sysid = f.get_int("sysid", cfg.system_id, min=1, max=255)
        f.done()
        out.append(replace(cfg, system_id=sysid))
    ids = [c.system_id for c in out]
    if len(set(ids)) != len(ids):
        raise SchemaError(f"{path}: two vehicles share a sysid ({sorted(ids)})")
    return out, radius


class Swarm:
    """The vehicles of `configs` stepped together. Built only through Emulator's public API."""

    def __init__(self, configs: list[SitlConfig], contact_radius_m: float = 0.0):
        from sitl.emulator import Emulator

        if not configs:
            raise ValueError("a swarm needs at least one vehicle")
        rates = {c.rate_hz for c in configs}
        if len(rates) != 1:
            raise SchemaError(f"all swarm vehicles must run at one rate, got {sorted(rates)}")
        self.configs = configs
        self.emulators: list = []
        try:
            for c in configs:
                self.emulators.append(Emulator(c))
        except BaseException:
            self.close()
            raise
        c0 = configs[0]
        self.clock = Clock(c0.rate_hz, c0.speedup, c0.lockstep)
        # every vehicle's home in the first vehicle's local NED frame (for contact and users)
        self.home_offsets_ned_m = np.array([frames.geodetic_to_ned(*c.home.tuple, c0.home.tuple) for c in configs])
        self.contact_radius_m = contact_radius_m
        self._contact_every = max(1, int(round(c0.rate_hz / CONTACT_CHECK_HZ)))
        self._in_contact: set[tuple[int, int]] = set()
        self.contacts: list[dict] = []
        self.min_separation_m = math.inf
        self._stop = threading.Event()

    @property
    def t_s(self) -> float:
        return self.clock.t_s

    def positions_ned_m(self) -> np.ndarray:
        """(N, 3) every vehicle's position in the first vehicle's local NED frame."""
        return np.array([e.vehicle.state.pos_ned_m for e in self.emulators]) + self.home_offsets_ned_m

    def step(self) -> None:
        for e in self.emulators:
            e.step()
        tick = self.clock.advance()
        if self.contact_radius_m > 0 and len(self.emulators) > 1 and tick % self._contact_every == 0:
            self._check_contact()

    def step_for(self, duration_s: float) -> None:
        for _ in range(int(round(duration_s * self.clock.rate_hz))):
            self.step()

    def _check_contact(self) -> None:
        p = self.positions_ned_m()
        d = np.linalg.norm(p[:, None, :] - p[None, :, :], axis=2)
        iu = np.triu_indices(len(p), 1)
        self.min_separation_m = min(self.min_separation_m, float(d[iu].min()))
        now = {(int(i), int(j)) for i, j in zip(*iu) if d[i, j] < self.contact_radius_m}
        for i, j in sorted(now - self._in_contact):
            a, b = self.configs[i].system_id, self.configs[j].system_id
            text = f"Contact: sysid {a} and {b} {d[i, j]:.2f} m apart"
            for k, other in ((i, b), (j, a)):
                self.emulators[k].vehicle.status(codec.MAV_SEVERITY_WARNING,
                                                 f"Contact with sysid {other}: {d[i, j]:.2f} m")
            self.contacts.append({"t_s": round(self.t_s, 6), "sysids": [a, b], "distance_m": round(float(d[i, j]), 3)})
            print(f"swarm: t={self.t_s:.3f} s {text} (radius {self.contact_radius_m:g} m)", file=sys.stderr)
        self._in_contact = now

    def run(self, duration_s: float | None = None) -> None:
        """Until stop(), or duration_s of simulated time (the first config's duration if None)."""
        dur = self.configs[0].duration_s if duration_s is None else duration_s
        end = self.clock.tick + int(round(dur * self.clock.rate_hz)) if dur > 0 else None
        gc.freeze()
        self.clock.start()
        while not self._stop.is_set() and (end is None or self.clock.tick < end):
            self.step()
            self.clock.wait_for_next()

    def stop(self) -> None:
        self._stop.set()

    def close(self) -> None:
        for e in self.emulators:
            e.close()

    def summary(self) -> dict:
        return {"t_s": self.t_s, "ticks": self.clock.tick, "overruns": self.clock.overruns,
                "vehicles": [{"sysid": c.system_id, **e.summary()} for c, e in zip(self.configs, self.emulators)],
                "contacts": self.contacts,
                "min_separation_m": None if math.isinf(self.min_separation_m) else self.min_separation_m}


# ---------------------------------------------------------------------- CLI hook (sitl/cli.py)
def add_arguments(p) -> None:
    p.add_argument("--count", type=int, metavar="N",
                   help="run N vehicles in this process: vehicle i has sysid SYSID+i, listens on port PORT+10i "
                        "(ArduPilot SITL numbering), home --spacing m east of the previous one, and pushes to "
                        "the same targets with its own sysid; one clock (lockstep for all with --lockstep)")
    p.add_argument("--swarm", metavar="FILE",
                   help="YAML swarm (kind sitl_swarm): per vehicle model, sysid, offset_ned_m of its home")
    p.add_argument("--spacing", type=float, metavar="M", help="--count: metres between homes (default 3)")
    p.add_argument("--contact-radius", dest="contact_radius", type=float, metavar="M",
                   help="report vehicles closer than M metres (STATUSTEXT from both, a line on stderr)")


def wants_swarm(args) -> bool:
    return getattr(args, "count", None) is not None or getattr(args, "swarm", None) is not None


def run_swarm(args, base: SitlConfig) -> int:
    from sitl.command import CliError
    from sitl.signing import SigningKeyError

    radius = getattr(args, "contact_radius", None)
    try:
        if getattr(args, "swarm", None):
            configs, file_radius = load_swarm(args.swarm, base)
            radius = file_radius if radius is None else radius
        else:
            configs = line_configs(base, args.count, getattr(args, "spacing", 3.0))
        swarm = Swarm(configs, radius or 0.0)
    except SchemaError as e:
        raise CliError(str(e)) from None
    except SigningKeyError as e:
        raise CliError(str(e)) from None
    except OSError as e:
        raise CliError(f"cannot open a vehicle's link: {e.strerror or e}") from None
    from sitl.access import exposure_warning

    warning = exposure_warning(base.bind.host, any(e.signing.active for e in swarm.emulators))
    if warning:
        print(f"\n{'!' * 78}\n{warning}\n{'!' * 78}\n", file=sys.stderr)
    mode = "lockstep" if base.lockstep else f"{base.speedup:g}x real time"
    for c, e in zip(configs, swarm.emulators):
        print(f"sitl: sysid {c.system_id} {c.personality} {e.model_path} listening on "
              f"{e.link.local_addr[0]}:{e.link.local_addr[1]}", file=sys.stderr)
    print(f"sitl: swarm of {len(configs)} at {base.rate_hz:g} Hz, {mode}, pushing to "
          f"{', '.join(str(t) for t in base.targets) or 'nobody'}", file=sys.stderr)
    from sitl.cli import serve

    return serve(swarm, args)

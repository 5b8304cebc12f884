"""Emulator configuration: a YAML file (kind sitl_config) and CLI flags, flags win.

Everything a run depends on is here, so a run is reproduced from its config + seed.
Telemetry rates, failsafe timeouts, RCMAP and takeoff altitude are *parameters*
(sitl/params.py): the file's `params:` mapping and `--param NAME=VALUE` override their
defaults, and a GCS can change them at run time like on a real autopilot.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from models.schema import Fields, SchemaError, load_document

KIND = "sitl_config"
SCHEMA_VERSION = 1
DEFAULT_CONFIG_PATH = Path(__file__).parent / "data" / "sitl_default.yaml"
PERSONALITIES = ("ardupilot", "px4")


@dataclass(frozen=True)
class Endpoint:
    host: str
    port: int

    def __str__(self) -> str:
        return f"{self.host}:{self.port}"

    @classmethod
    def parse(cls, text: str, what: str = "endpoint") -> "Endpoint":
        host, sep, port = str(text).rpartition(":")
        if not sep or not host:
            raise SchemaError(f"{what} {text!r} must be HOST:PORT")
        try:
            p = int(port)
        except ValueError:
            raise SchemaError(f"{what} {text!r}: port must be an integer") from None
        if not 0 <= p <= 65535:
            raise SchemaError(f"{what} {text!r}: port must be in 0..65535")
        return cls(host, p)

    @property
    def addr(self) -> tuple[str, int]:
        return (self.host, self.port)


@dataclass(frozen=True)
class Home:
    lat_deg: float
    lon_deg: float
    alt_m: float  # above the WGS-84 ellipsoid (what frames.geodetic_* use)

    @property
    def tuple(self) -> tuple[float, float, float]:
        return (self.lat_deg, self.lon_deg, self.alt_m)


@dataclass(frozen=True)
class Noise:
    gyro_rad_s: float = 0.002
    accel_m_s2: float = 0.02
    gps_m: float = 0.0


@dataclass(frozen=True)
class SitlConfig:
    model: str = "default"
    rate_hz: float = 400.0
    speedup: float = 1.0
    lockstep: bool = False
    duration_s: float = 0.0
    seed: int = 0
    system_id: int = 1
    personality: str = "ardupilot"
    home: Home = Home(38.736946, -9.142685, 100.0)
    bind: Endpoint = Endpoint("127.0.0.1", 14560)
    targets: tuple[Endpoint, ...] = (Endpoint("127.0.0.1", 14550), Endpoint("127.0.0.1", 14540))
    mavlink_version: int = 2
    max_peers: int = 32
    signing_key: str = ""  # file with the MAVLink 2 signing secret ('' = no signing)
    signing_strict: bool = False  # also refuse unsigned RADIO_STATUS
    gcs_sysids: tuple[int, ...] = ()  # only these source systems may command ('' = anyone)
    noise: Noise = Noise()
    log: str = ""
    params_file: str = ""
    script: str = ""
    params: dict[str, float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not (math.isfinite(self.rate_hz) and 10.0 <= self.rate_hz <= 10000.0):
            raise SchemaError(f"rate_hz must be in [10, 10000], got {self.rate_hz}")
        if not (math.isfinite(self.speedup) and self.speedup > 0.0):
            raise SchemaError(f"speedup must be > 0, got {self.speedup}")
        if not (math.isfinite(self.duration_s) and self.duration_s >= 0.0):
            raise SchemaError(f"duration_s must be >= 0, got {self.duration_s}")
        if not 1 <= self.system_id <= 255:
            raise SchemaError(f"system_id must be in 1..255, got {self.system_id}")
        if self.personality not in PERSONALITIES:
            raise SchemaError(f"personality must be one of {list(PERSONALITIES)}, got {self.personality!r}")
        if self.mavlink_version not in (1, 2):
            raise SchemaError(f"mavlink_version must be 1 or 2, got {self.mavlink_version}")
        if self.signing_key and self.mavlink_version == 1:
            raise SchemaError("signing_key: MAVLink 1 cannot be signed (drop mavlink_version 1 / --mavlink1)")
        bad = [s for s in self.gcs_sysids if not 1 <= s <= 255]
        if bad:
            raise SchemaError(f"gcs_sysids must be in 1..255, got {bad[0]}")
        h = self.home
        if not (-90.0 <= h.lat_deg <= 90.0 and -180.0 <= h.lon_deg <= 180.0 and math.isfinite(h.alt_m)):
            raise SchemaError(f"home {h.tuple} is not a valid lat/lon/alt")

    def model_path(self) -> Path:
        from models.loader import default_model_path

        return default_model_path() if self.model in ("", "default") else Path(self.model)


def from_document(doc: dict[str, Any], source: str) -> SitlConfig:
    top = Fields(doc, source)
    top.get_str("kind")
    version = top.get_int("schema_version")
    if version != SCHEMA_VERSION:
        raise top.error("schema_version", f"is {version}; this version reads {SCHEMA_VERSION}")
    d = SitlConfig()
    home_f = top.get_mapping("home", {"lat_deg": d.home.lat_deg, "lon_deg": d.home.lon_deg, "alt_m": d.home.alt_m})
    home = Home(home_f.get_float("lat_deg", min=-90.0, max=90.0), home_f.get_float("lon_deg", min=-180.0, max=180.0),
                home_f.get_float("alt_m"))
    home_f.done()
    link_f = top.get_mapping("link", {})
    bind = Endpoint.parse(link_f.get_str("bind", str(d.bind)), f"{source}: 'link.bind'")
    targets_raw = link_f.get_any("targets", [str(t) for t in d.targets])
    if not isinstance(targets_raw, list):
        raise link_f.error("targets", "must be a list of HOST:PORT strings")
    targets = tuple(Endpoint.parse(t, f"{source}: 'link.targets'") for t in targets_raw)
    mav_version = link_f.get_int("mavlink_version", d.mavlink_version, min=1, max=2)
    max_peers = link_f.get_int("max_peers", d.max_peers, min=1, max=1024)
    signing_key = link_f.get_str("signing_key", d.signing_key)
    signing_strict = link_f.get_bool("signing_strict", d.signing_strict)
    gcs_raw = link_f.get_any("gcs_sysids", list(d.gcs_sysids)) or []
    if not isinstance(gcs_raw, list) or not all(isinstance(x, int) and not isinstance(x, bool) for x in gcs_raw):
        raise link_f.error("gcs_sysids", "must be a list of system ids (integers 1..255)")
    link_f.done()
    noise_f = top.get_mapping("noise", {})
    noise = Noise(noise_f.get_float("gyro_rad_s", d.noise.gyro_rad_s, min=0.0),
                  noise_f.get_float("accel_m_s2", d.noise.accel_m_s2, min=0.0),
                  noise_f.get_float("gps_m", d.noise.gps_m, min=0.0))
    noise_f.done()
    params_raw = top.get_any("params", {})
    if params_raw is None:
        params_raw = {}
    if not isinstance(params_raw, dict):
        raise top.error("params", "must be a mapping NAME: number")
    params_f = Fields(params_raw, source, "params")
    params = {str(k): params_f.get_float(str(k)) for k in params_raw}
    params_f.done()
    cfg = SitlConfig(
        model=top.get_str("model", d.model),
        rate_hz=top.get_float("rate_hz", d.rate_hz, min=10.0, max=10000.0),
        speedup=top.get_float("speedup", d.speedup, positive=True),
        lockstep=top.get_bool("lockstep", d.lockstep),
        duration_s=top.get_float("duration_s", d.duration_s, min=0.0),
        seed=top.get_int("seed", d.seed, min=0),
        system_id=top.get_int("system_id", d.system_id, min=1, max=255),
        personality=top.get_str("personality", d.personality, choices=PERSONALITIES),
        home=home, bind=bind, targets=targets, mavlink_version=mav_version, max_peers=max_peers,
        signing_key=signing_key, signing_strict=signing_strict, gcs_sysids=tuple(gcs_raw),
        noise=noise, log=top.get_str("log", d.log), params_file=top.get_str("params_file", d.params_file),
        script=top.get_str("script", d.script), params=params,
    )
    top.done()
    return cfg


def load_config(path: str | Path | None = None) -> SitlConfig:
    p = DEFAULT_CONFIG_PATH if path is None else Path(path)
    return from_document(load_document(p, KIND), str(p))


def with_overrides(cfg: SitlConfig, **kw: Any) -> SitlConfig:
    """Apply the CLI flags that were given (None = not given); `params` entries merge."""
    changes = {k: v for k, v in kw.items() if v is not None and k != "params"}
    if kw.get("params"):
        changes["params"] = {**cfg.params, **kw["params"]}
    return replace(cfg, **changes)

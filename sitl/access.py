"""Who may command the vehicle: MAVLink 2 signing policy, the GCS system-id allow-list and
SETUP_SIGNING.

Every received packet passes `Access.admit` before the vehicle sees it (scripted input is
in-process and trusted). With a signing key, a message that commands the vehicle must carry
a correct, fresh signature; HEARTBEAT (and RADIO_STATUS unless strict: radios cannot sign)
may come unsigned, as the MAVLink signing guide allows. With an allow-list, only those
source systems may command, and only their heartbeats count as the GCS's. Refusals are
counted by reason, never raised.
"""

from __future__ import annotations

import ipaddress
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

from sitl import codec
from sitl.link import MEMORY_HOST, SCRIPT_PEER, Inbound
from sitl.signing import KEY_LEN, Signing, Verdict, save_key

UNSIGNED_OK = frozenset({"HEARTBEAT"})
UNSIGNED_OK_RADIO = UNSIGNED_OK | {"RADIO_STATUS"}


@dataclass
class AccessStats:
    unsigned: int = 0
    bad_signature: int = 0
    replay: int = 0
    not_gcs: int = 0  # source system not in the allow-list
    setup_refused: int = 0
    by_name: dict[str, int] = field(default_factory=dict)  # refused messages by name

    @property
    def total(self) -> int:
        return self.unsigned + self.bad_signature + self.replay + self.not_gcs + self.setup_refused


def is_loopback(host: str) -> bool:
    if host in ("localhost", SCRIPT_PEER[0], MEMORY_HOST):  # the in-process peers are this machine
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def exposure_warning(bind_host: str, signing: bool) -> str | None:
    """The warning to print when the vehicle listens beyond this machine unprotected."""
    if signing or is_loopback(bind_host):
        return None
    return (f"WARNING: listening on {bind_host} without MAVLink signing: anyone who can reach this port "
            "can arm and fly the vehicle. Use --signing-key FILE (and --gcs-sysid N), or bind 127.0.0.1.")


class Access:
    def __init__(self, signing: Signing, system_id: int, gcs_sysids: tuple[int, ...] = (),
                 allow_radio_status: bool = True, key_file: str = "",
                 status: Callable[[int, str], None] = lambda sev, text: None):
        self.signing = signing
        self.system_id = system_id
        self.gcs_sysids = frozenset(gcs_sysids)
        self.unsigned_ok = UNSIGNED_OK_RADIO if allow_radio_status else UNSIGNED_OK
        self.key_file = key_file
        self.status = status
        self.stats = AccessStats()

    def _refuse(self, inb: Inbound, reason: str) -> bool:
        setattr(self.stats, reason, getattr(self.stats, reason) + 1)
        n = inb.msg.name
        self.stats.by_name[n] = self.stats.by_name.get(n, 0) + 1
        return False

    def admit(self, inb: Inbound) -> bool:
        """True when the vehicle may act on this packet. SETUP_SIGNING is consumed here."""
        trusted = inb.peer == SCRIPT_PEER
        name = inb.msg.name
        if self.signing.active and not trusted and inb.auth is not Verdict.SIGNED and name not in self.unsigned_ok:
            return self._refuse(inb, inb.auth.value)
        if self.gcs_sysids and not trusted and inb.src_system not in self.gcs_sysids and name != "RADIO_STATUS":
            return self._refuse(inb, "not_gcs")
        if name == "SETUP_SIGNING":
            self._setup_signing(inb)
            return False
        return True

    def _setup_signing(self, inb: Inbound) -> None:
        """SETUP_SIGNING sets the key (all-zero key and timestamp: signing off). It carries the
        secret in clear, so without a key already in force it is taken only from this machine
        (the way ArduPilot takes it only on a USB link); with one, admit() has checked it."""
        f = inb.msg.fields
        if int(f.get("target_system", 0)) not in (0, self.system_id):
            return
        if not self.signing.active and not is_loopback(inb.peer[0]):
            self.stats.setup_refused += 1
            self.status(codec.MAV_SEVERITY_WARNING, "SETUP_SIGNING refused: not from this machine")
            return
        key = bytes(int(b) & 0xFF for b in f.get("secret_key", []))
        ts = int(f.get("initial_timestamp", 0))
        if len(key) != KEY_LEN:
            self.stats.setup_refused += 1
            return
        if not any(key) and ts == 0:
            self.signing.set_key(None)
            self.status(codec.MAV_SEVERITY_NOTICE, "Signing disabled")
        else:
            self.signing.set_key(key, ts)
            self.status(codec.MAV_SEVERITY_NOTICE, "Signing key set")
        if self.key_file:
            self._persist()

    def _persist(self) -> None:
        # all-zero = signing off, as ArduPilot stores it; the file is kept so its path stays valid
        try:
            save_key(Path(self.key_file), self.signing.key or bytes(KEY_LEN))
        except OSError as e:
            self.status(codec.MAV_SEVERITY_ERROR, f"signing key not saved: {e.strerror or e}")

"""Mission protocol (upload, download, clear, set current) and item geometry.

Upload: MISSION_COUNT -> we request each item with MISSION_REQUEST_INT (re-requesting on
a 1 s sim-time timeout, 5 tries) -> MISSION_ITEM_INT (or legacy MISSION_ITEM) -> MISSION_ACK.
Download: MISSION_REQUEST_LIST -> MISSION_COUNT -> MISSION_REQUEST(_INT) -> item -> ACK.
Only plain missions (mission_type 0); fences and rally points are answered UNSUPPORTED.
One upload at a time, as on the autopilots; a second uploader is DENIED until it ends.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable

from models import frames
from sitl import codec
from sitl.codec import MissionItem, Msg

NAN = float("nan")
MAV_CMD_NAV_WAYPOINT = 16
MAV_CMD_NAV_LOITER_TIME = 19
MAV_CMD_NAV_RETURN_TO_LAUNCH = 20
MAV_CMD_NAV_LAND = 21
MAV_CMD_NAV_TAKEOFF = 22
NAV_COMMANDS = (MAV_CMD_NAV_WAYPOINT, MAV_CMD_NAV_LOITER_TIME, MAV_CMD_NAV_RETURN_TO_LAUNCH, MAV_CMD_NAV_LAND,
                MAV_CMD_NAV_TAKEOFF)
MAX_ITEMS = 700
RETRY_S = 1.0
RETRIES = 5

Send = Callable[[Msg, object], None]


@dataclass
class _Upload:
    peer: object
    sysid: int
    compid: int
    count: int
    items: list[MissionItem] = field(default_factory=list)
    last_request_t: float = 0.0
    tries: int = 0


class MissionStore:
    """The stored mission and the transfer state machine (sim time passed in)."""

    def __init__(self, send: Send):
        self.send = send
        self.items: list[MissionItem] = []
        self.upload: _Upload | None = None
        self.current = 0
        self.version = 0  # bumps when the mission changes (AUTO restarts)
        self.rejected = 0

    # -- upload -------------------------------------------------------------------
    def on_count(self, f: dict, peer, sysid: int, compid: int, t: float) -> None:
        mtype = int(f.get("mission_type", 0))
        if mtype != 0:
            self.send(codec.mission_ack(codec.MAV_MISSION_UNSUPPORTED, sysid, compid, mtype), peer)
            return
        if self.upload is not None and self.upload.peer != peer:
            self.send(codec.mission_ack(codec.MAV_MISSION_DENIED, sysid, compid), peer)
            return
        count = int(f["count"])
        if count > MAX_ITEMS:
            self.send(codec.mission_ack(codec.MAV_MISSION_NO_SPACE, sysid, compid), peer)
            return
        if count == 0:
            self._commit([], peer, sysid, compid)
            return
        self.upload = _Upload(peer, sysid, compid, count)
        self._request(t)

    def _request(self, t: float) -> None:
        u = self.upload
        assert u is not None
        u.last_request_t = t
        u.tries += 1
        self.send(codec.mission_request_int(len(u.items), u.sysid, u.compid), u.peer)

    def on_item(self, item: MissionItem, peer, t: float) -> None:
        u = self.upload
        if u is None or peer != u.peer:
            return  # not part of a transfer with this peer: ignore, as the protocol says
        if item.mission_type != 0:
            return
        if item.seq != len(u.items):
            self._request(t)  # out of sequence: ask again for the one we need
            return
        problem = item_problem(item)
        if problem is not None:
            self.upload = None
            self.rejected += 1
            self.send(codec.mission_ack(problem, u.sysid, u.compid), peer)
            return
        u.items.append(item)
        u.tries = 0
        if len(u.items) == u.count:
            self._commit(u.items, peer, u.sysid, u.compid)
        else:
            self._request(t)

    def _commit(self, items: list[MissionItem], peer, sysid: int, compid: int) -> None:
        self.items = list(items)
        self.upload = None
        self.current = 0
        self.version += 1
        self.send(codec.mission_ack(codec.MAV_MISSION_ACCEPTED, sysid, compid), peer)

    def update(self, t: float) -> None:
        u = self.upload
        if u is not None and t - u.last_request_t >= RETRY_S:
            if u.tries >= RETRIES:
                self.upload = None
                self.send(codec.mission_ack(codec.MAV_MISSION_OPERATION_CANCELLED, u.sysid, u.compid), u.peer)
            else:
                self._request(t)

    # -- download / clear / current ---------------------------------------------
    def on_request_list(self, f: dict, peer, sysid: int, compid: int) -> None:
        mtype = int(f.get("mission_type", 0))
        self.send(codec.mission_count(len(self.items) if mtype == 0 else 0, sysid, compid, mtype), peer)

    def on_request(self, f: dict, peer, sysid: int, compid: int, as_int: bool) -> None:
        seq = int(f["seq"])
        if int(f.get("mission_type", 0)) != 0 or not 0 <= seq < len(self.items):
            self.send(codec.mission_ack(codec.MAV_MISSION_INVALID_SEQUENCE, sysid, compid), peer)
            return
        item = self.items[seq]._replace(current=int(seq == self.current))
        enc = codec.encode_mission_item_int if as_int else codec.encode_mission_item_float
        self.send(enc(item, sysid, compid), peer)

    def on_clear(self, f: dict, peer, sysid: int, compid: int) -> None:
        mtype = int(f.get("mission_type", 0))
        if mtype != 0:
            self.send(codec.mission_ack(codec.MAV_MISSION_UNSUPPORTED, sysid, compid, mtype), peer)
            return
        self._commit([], peer, sysid, compid)

    def set_current(self, seq: int) -> bool:
        if not 0 <= seq < max(1, len(self.items)):
            return False
        self.current = seq
        return True


def item_problem(item: MissionItem) -> int | None:
    """MAV_MISSION_RESULT for an item we cannot fly, None when it is usable."""
    if item.command in NAV_COMMANDS:
        if item.frame not in codec.GLOBAL_FRAMES + (codec.MAV_FRAME_LOCAL_NED, codec.MAV_FRAME_MISSION):
            return codec.MAV_MISSION_UNSUPPORTED_FRAME
        if not math.isfinite(item.z) and item.command not in (MAV_CMD_NAV_LAND, MAV_CMD_NAV_RETURN_TO_LAUNCH):
            return codec.MAV_MISSION_INVALID_PARAM7
        if item.frame in codec.GLOBAL_FRAMES and (abs(item.x) > 900_000_000 or abs(item.y) > 1_800_000_000):
            return codec.MAV_MISSION_INVALID
    return None


def item_target_ned(item: MissionItem, home: frames.Vec3, here_ned: frames.Vec3) -> frames.Vec3:
    """Local NED point of a nav item. Lat/lon 0,0 (or NaN z) keep the current position's
    coordinate, the convention both autopilots use for takeoff/land items."""
    n, e, d = here_ned
    z = item.z
    if item.frame in codec.GLOBAL_FRAMES:
        relative = item.frame in (codec.MAV_FRAME_GLOBAL_RELATIVE_ALT, codec.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT)
        if item.x != 0 or item.y != 0:
            alt = home[2] + (z if relative else z - home[2]) if math.isfinite(z) else home[2] - d
            tn, te, _ = frames.geodetic_to_ned(item.x / 1e7, item.y / 1e7, alt, home)
            n, e = tn, te
        if math.isfinite(z):
            d = -z if relative else -(z - home[2])
    elif item.frame == codec.MAV_FRAME_LOCAL_NED:
        n, e = item.x / 1e4, item.y / 1e4
        if math.isfinite(z):
            d = z
    return (n, e, d)

"""`mavquad demo`: a short scripted flight of the physics vehicle, printed as a table.

Take off to 5 m, fly 5 m north, 5 m east, come back, land: the position controller of the
thesis (eq. 14-16) flying the stability controller + Newton-Euler plant.
"""

from __future__ import annotations

import argparse
import json
import math

from models.loader import bundled_model_path, load_model
from models.position import PositionController, PositionTarget

LEGS = [  # (name, target NED [m], duration [s])
    ("take off", (0.0, 0.0, -5.0), 6.0),
    ("north 5 m", (5.0, 0.0, -5.0), 7.0),
    ("east 5 m", (5.0, 5.0, -5.0), 7.0),
    ("back home", (0.0, 0.0, -5.0), 8.0),
    ("land", (0.0, 0.0, 0.5), 8.0),  # target below ground: descend until contact
]


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--model", default=str(bundled_model_path("physics_default")),
                   help="model YAML to fly (physics or identified)")
    p.add_argument("--rate", type=float, default=400.0, help="physics/control rate [Hz]")
    p.add_argument("--json", action="store_true", help="print the results as one JSON object")


def fly(model, rate_hz: float) -> list[dict]:
    dt = 1.0 / rate_hz
    model.reset()
    pc = PositionController()
    rows = []
    for name, target, duration in LEGS:
        max_tilt = 0.0
        n = int(round(duration * rate_hz))
        for _ in range(n):
            cmd = pc.update(model.state, PositionTarget(pos_ned_m=target, yaw_rad=0.0), model.hover_thrust_norm, dt)
            if name == "land" and model.state.on_ground:
                cmd = cmd._replace(thrust_norm=0.0)
            s = model.step(cmd, dt)
            roll, pitch, _ = s.euler_rad
            max_tilt = max(max_tilt, math.degrees(math.hypot(roll, pitch)))
        s = model.state
        goal = (target[0], target[1], min(target[2], 0.0))
        rows.append({"leg": name, "target_ned_m": list(goal), "end_ned_m": [round(v, 4) for v in s.pos_ned_m],
                     "error_m": round(math.dist(s.pos_ned_m, goal), 4), "max_tilt_deg": round(max_tilt, 2),
                     "speed_m_s": round(math.hypot(*s.vel_ned_m_s), 4), "on_ground": s.on_ground})
    return rows


def run(args: argparse.Namespace) -> int:
    model = load_model(args.model)
    rows = fly(model, args.rate)
    if args.json:
        print(json.dumps({"model": args.model, "rate_hz": args.rate, "legs": rows}))
        return 0
    print(f"demo flight of {args.model} at {args.rate:g} Hz")
    print(f"{'leg':<11} {'target N,E,D [m]':>20} {'reached N,E,D [m]':>26} {'error [m]':>10} {'max tilt':>9}")
    for r in rows:
        t = ",".join(f"{v:.1f}" for v in r["target_ned_m"])
        e = ",".join(f"{v:.2f}" for v in r["end_ned_m"])
        print(f"{r['leg']:<11} {t:>20} {e:>26} {r['error_m']:>10.3f} {r['max_tilt_deg']:>8.1f}°")
    print("landed" if rows[-1]["on_ground"] else "NOT landed")
    return 0

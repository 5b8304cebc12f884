"""Identification flight with plain pymavlink: excite all four subsystems of the thesis.

The thesis identifies four decoupled subsystems (phi_ref -> phi, theta_ref -> theta,
psi_dot_ref -> psi_dot, thrust command -> thrust) from a flight where each input is moved
on its own. This script takes off, then for each subsystem streams a pseudo-random binary
sequence (random hold times 0.3..1.5 s, seeded) on that input only, the others held at
hover, re-centring over the start point between subsystems; then it lands. Record it with
--tlog (or the emulator's --log) and feed the log to `mavquad fit`. Fly a second time with
another --seed for a validation flight (identification and validation must differ).

    python -m sitl --speedup 5 &
    python tools/mission_identification.py --tlog ident.tlog --seed 1

Uses tools/mission_box.py and tools/mission_doublet.py (keep them together when copying).
"""

from __future__ import annotations

import argparse
import json
import math
import random
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from mission_doublet import connect  # noqa: E402


def prbs(rng: random.Random, seconds: float, amplitude: float) -> list[tuple[float, float]]:
    """(duration, level) steps alternating sign, random durations; ends at zero."""
    out, t, sign = [], 0.0, 1.0 if rng.random() < 0.5 else -1.0
    while t < seconds:
        d = rng.uniform(0.3, 1.5)
        out.append((d, sign * amplitude))
        sign, t = -sign, t + d
    out.append((1.0, 0.0))
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--connect", default="udpout:127.0.0.1:14560")
    ap.add_argument("--alt", type=float, default=8.0, help="altitude above home [m]")
    ap.add_argument("--seconds", type=float, default=20.0, help="excitation per subsystem [s]")
    ap.add_argument("--angle", type=float, default=8.0, help="roll/pitch amplitude [deg]")
    ap.add_argument("--rate", type=float, default=40.0, help="yaw-rate amplitude [deg/s]")
    ap.add_argument("--thrust", type=float, default=0.06, help="thrust amplitude around hover (normalised)")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--tlog", help="write what this script receives to a .tlog")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)
    rng = random.Random(a.seed)
    v = connect(a.connect, a.tlog, a.alt)
    th = v.thrust_hover
    segments = {}
    for name, amp, apply in (
        ("roll", math.radians(a.angle), lambda x: (x, 0.0, 0.0, th)),
        ("pitch", math.radians(a.angle), lambda x: (0.0, x, 0.0, th)),
        ("yaw_rate", math.radians(a.rate), lambda x: (0.0, 0.0, x, th)),
        ("thrust", a.thrust, lambda x: (0.0, 0.0, 0.0, th + x)),
    ):
        t0 = v.sim_ms / 1000
        steps = prbs(rng, a.seconds, amp)
        for duration, level in steps:
            v.hold_for(duration, *apply(level))
        segments[name] = {"t0_s": t0, "t1_s": v.sim_ms / 1000, "steps": len(steps)}
        print(f"{name}: {len(steps)} steps, {segments[name]['t1_s'] - t0:.1f} s", file=sys.stderr)
        v.recentre()
    v.land()
    v.close()
    r = {"hover_thrust": th, "segments": segments, "disarmed": not v.armed, "seed": a.seed}
    print(json.dumps(r) if a.json else f"identification flight done ({', '.join(segments)}); disarmed: {r['disarmed']}")
    return 0 if r["disarmed"] else 1


if __name__ == "__main__":
    sys.exit(main())

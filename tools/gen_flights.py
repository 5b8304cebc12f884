"""Generate the thesis's experiment set with the physics vehicle: four identification
flights (one per subsystem: steps, doublets, PRBS, chirp, smoothed random added to a
position-hold command) and one validation flight exciting all four, as NPZ FlightLogs.

    python tools/gen_flights.py OUT_DIR [--duration-s 60] [--rate-hz 100] [--noise mocap] [--seed 0]

Files: ident_roll.npz, ident_pitch.npz, ident_yaw_rate.npz, ident_thrust.npz, validation.npz
(FlightLog.save_npz: named signals in SI units, NED/FRD, with meta incl. mass and noise).
Then: mavquad fit OUT_DIR/ident_*.npz --out model.yaml; mavquad validate model.yaml OUT_DIR/validation.npz
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from ground.flightlog import FlightLog
from models.experiment import NoiseSpec, standard_flights
from models.physics_vehicle import PhysicsVehicle
from models.loader import load_model


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("out_dir")
    p.add_argument("--duration-s", type=float, default=60.0)
    p.add_argument("--rate-hz", type=float, default=100.0)
    p.add_argument("--noise", choices=("none", "mocap"), default="none")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--vehicle", default=None, help="physics model YAML (default: the bundled physics vehicle)")
    args = p.parse_args(argv)
    if args.vehicle:
        proto = load_model(args.vehicle)
        if not isinstance(proto, PhysicsVehicle):
            print(f"gen_flights: {args.vehicle} is not a physics model", file=sys.stderr)
            return 1

        def factory() -> PhysicsVehicle:
            return PhysicsVehicle(proto.params, proto.gains, proto.name)
    else:
        factory = PhysicsVehicle
    noise = NoiseSpec.mocap() if args.noise == "mocap" else None
    out = Path(args.out_dir)
    out.mkdir(parents=True, exist_ok=True)
    flights = standard_flights(args.duration_s, args.rate_hz, noise, args.seed, factory)
    rows = {}
    for name, rec in flights.items():
        path = out / f"{name}.npz"
        log = FlightLog.from_columns(*rec)
        log.save_npz(path)
        n = len(next(iter(log.series.values())).t_s)
        rows[name] = {"path": str(path), "samples": n}
        print(f"{name:<16} {n:>7} samples  {path}")
    print(json.dumps({"out_dir": str(out), "noise": args.noise, "seed": args.seed, "flights": rows}))
    return 0


if __name__ == "__main__":
    sys.exit(main())

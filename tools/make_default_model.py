"""Identify the bundled default model (models/data/hybrid_default.yaml) from the real PX4
S250 flight: a 250-size quad, pilot-flown in MANUAL (attitude) mode.

    python tools/make_default_model.py [PX4_CSV] [--out models/data/hybrid_default.yaml]

It runs `mavquad fit` on every airborne MANUAL second of the flight with:
- FOPDT process models for roll, pitch and yaw rate (on this flight they validate better
  than the GP-NARX and the ARX baseline: see tools/ident_report.py), ARX stored as reference;
- a static gain for thrust, thrust_norm -> -m f_z: the log has no thrust, only the
  accelerometer's specific force, so the mass is a scale choice (0.5 kg, a typical 250
  quad with its 3S pack; only T/m enters the kinematics);
- the autopilot's reference clamps seen in the log: 35 deg tilt, 120 deg/s yaw rate.
What the data cannot identify: no GPS or motion capture (no horizontal position/velocity,
so no translational drag or Table II), attitude is PX4's own estimate, thrust to
acceleration is weak (vibration on f_z), and the throttle map is only seen near hover.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
DEFAULT_CSV = REPO.parent / "shared" / "data" / "real" / "px4_s250aq_2016-12-13.csv.gz"
DEFAULT_OUT = REPO / "models" / "data" / "hybrid_default.yaml"


def fit_args(csv: str, out: str) -> list[str]:
    return ["fit", csv, "--out", out, "--mode", "MANUAL", "--airborne", "--window", "0:278.8", "--rate-hz", "100",
            "--roll", "pm", "--pitch", "pm", "--yaw-rate", "pm", "--thrust", "pm", "--thrust-pm", "static",
            "--mass-kg", "0.5", "--tilt-max-deg", "35", "--yaw-rate-max-deg-s", "120", "--name", "px4_s250aq",
            "--notes", "Identified from px4_s250aq_2016-12-13.csv.gz (kd0aij/impulse-response, GPL-3.0 data, not "
            "shipped), its airborne MANUAL time to 278.8 s (airborne found from the data), by tools/make_default_model.py = mavquad fit ... --mode MANUAL --airborne --window 0:278.8 "
            "--rate-hz 100 --roll pm --pitch pm --yaw-rate pm --thrust pm --mass-kg 0.5 "
            "--tilt-max-deg 35 --yaw-rate-max-deg-s 120. Thrust is -m f_z with m = 0.5 kg chosen (the log has "
            "no thrust); no GPS/mocap, so translation is pure kinematics without drag."]


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("csv", nargs="?", default=str(DEFAULT_CSV))
    p.add_argument("--out", default=str(DEFAULT_OUT))
    args = p.parse_args(argv)
    from ground.cli import main as mavquad

    argv2 = fit_args(args.csv, args.out)
    print("mavquad " + " ".join(a if " " not in a else repr(a) for a in argv2), file=sys.stderr)
    return mavquad(argv2)


if __name__ == "__main__":
    sys.exit(main())

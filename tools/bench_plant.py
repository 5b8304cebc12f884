"""Physics-vehicle steps per second (stability controller + mixer + RK4 plant) at dt = 1 ms.

Prints a table, then one JSON line. Floor (issue 2): >= 25 000 steps/s, 25x real time at 1 kHz.
Anchor: the plant alone written with numpy 3-vectors, same equations, same run — the
ratio shows what plain floats buy in this hot path.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time

import numpy as np

from models import plant
from models.physics_vehicle import PhysicsVehicle
from models.quad_params import QuadParams
from models.vehicle import PilotCommand, VehicleState

FLOOR_STEPS_S = 25_000


def bench_vehicle(n: int, dt: float) -> float:
    v = PhysicsVehicle()
    v.reset(VehicleState(pos_ned_m=(0.0, 0.0, -20.0), on_ground=False))
    cmd = PilotCommand(0.05, -0.03, 0.2, v.hover_thrust_norm)
    t0 = time.perf_counter()
    for _ in range(n):
        v.step(cmd, dt)
    return n / (time.perf_counter() - t0)


def bench_plant_floats(n: int, dt: float) -> float:
    p = QuadParams()
    w = p.hover_rotor_speed_rad_s
    s = plant.PlantState(pos_ned_m=(0.0, 0.0, -20.0), rotor_rad_s=(w,) * 4)
    cmd = (w + 5, w - 5, w + 3, w - 3)
    t0 = time.perf_counter()
    for _ in range(n):
        s = plant.step(s, cmd, p, dt)
    return n / (time.perf_counter() - t0)


def _numpy_deriv(x, wc, p, inertia):
    v, q, om, w = x[3:6], x[6:10], x[10:13], x[13:17]
    s = w * w
    a_t = p.thrust_coeff_n_s2 * s.sum() / p.mass_kg
    qw, qx, qy, qz = q
    acc = -a_t * np.array([2 * (qx * qz + qw * qy), 2 * (qy * qz - qw * qx), 1 - 2 * (qx * qx + qy * qy)])
    acc[2] += p.gravity_m_s2
    bl = p.thrust_coeff_n_s2 * p.arm_length_m
    tau = np.array([bl * (s[3] - s[1]), bl * (s[0] - s[2]), p.drag_coeff_n_m_s2 * (s[0] + s[2] - s[1] - s[3])])
    dom = (tau - np.cross(om, inertia * om)) / inertia
    omq = np.array([[0, -om[0], -om[1], -om[2]], [om[0], 0, om[2], -om[1]], [om[1], -om[2], 0, om[0]],
                    [om[2], om[1], -om[0], 0]])
    dq = 0.5 * omq @ q
    return np.concatenate([v, acc, dq, dom, (wc - w) / p.motor_time_constant_s])


def bench_plant_numpy(n: int, dt: float) -> float:
    p = QuadParams()
    inertia = np.array([p.ixx_kg_m2, p.iyy_kg_m2, p.izz_kg_m2])
    w = p.hover_rotor_speed_rad_s
    x = np.array([0, 0, -20, 0, 0, 0, 1, 0, 0, 0, 0, 0, 0, w, w, w, w], float)
    wc = np.array([w + 5, w - 5, w + 3, w - 3])
    t0 = time.perf_counter()
    for _ in range(n):
        k1 = _numpy_deriv(x, wc, p, inertia)
        k2 = _numpy_deriv(x + 0.5 * dt * k1, wc, p, inertia)
        k3 = _numpy_deriv(x + 0.5 * dt * k2, wc, p, inertia)
        k4 = _numpy_deriv(x + dt * k3, wc, p, inertia)
        x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        x[6:10] /= np.linalg.norm(x[6:10])
    return n / (time.perf_counter() - t0)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--steps", type=int, default=20_000, help="steps per repeat")
    ap.add_argument("--repeats", type=int, default=7, help="repeats; the median is reported")
    ap.add_argument("--dt", type=float, default=0.001, help="step [s]")
    a = ap.parse_args(argv)
    rows = {}
    for name, fn, n in (("physics vehicle (ctrl+mixer+plant)", bench_vehicle, a.steps),
                        ("plant only, plain floats", bench_plant_floats, a.steps),
                        ("plant only, numpy anchor", bench_plant_numpy, max(a.steps // 5, 1000))):
        runs = [fn(n, a.dt) for _ in range(a.repeats)]
        rows[name] = statistics.median(runs)
        print(f"  {name:<38} {rows[name]:>10.0f} steps/s", file=sys.stderr)
    veh = rows["physics vehicle (ctrl+mixer+plant)"]
    real_time = veh * a.dt
    ratio = rows["plant only, plain floats"] / rows["plant only, numpy anchor"]
    print(f"\n{'what':<40}{'steps/s':>12}{'x real time':>14}")
    for name, v in rows.items():
        print(f"{name:<40}{v:>12.0f}{v * a.dt:>14.1f}")
    print(f"\nfloor {FLOOR_STEPS_S} steps/s: {'PASS' if veh >= FLOOR_STEPS_S else 'FAIL'}; "
          f"plain floats vs numpy anchor: {ratio:.1f}x")
    print(json.dumps({"dt_s": a.dt, "repeats": a.repeats, "vehicle_steps_per_s": round(veh),
                      "vehicle_x_real_time": round(real_time, 2),
                      "plant_floats_steps_per_s": round(rows["plant only, plain floats"]),
                      "plant_numpy_steps_per_s": round(rows["plant only, numpy anchor"]),
                      "floats_over_numpy_ratio": round(ratio, 2), "floor_steps_per_s": FLOOR_STEPS_S,
                      "pass": veh >= FLOOR_STEPS_S}))
    return 0


if __name__ == "__main__":
    sys.exit(main())

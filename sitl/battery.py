"""A small battery: capacity drawn by a current that follows the thrust command.

Pure: `step(state, current_a, dt)`. Open-circuit voltage is linear in the charge left
(4.2 V full .. 3.5 V empty per cell) minus an internal-resistance sag; good enough for
BATTERY_STATUS / SYS_STATUS to move plausibly, not a cell model.
"""

from __future__ import annotations

from typing import NamedTuple

IDLE_CURRENT_A = 0.5
FULL_THRUST_CURRENT_A = 40.0
CELL_FULL_V, CELL_EMPTY_V = 4.2, 3.5
CELL_RESISTANCE_OHM = 0.005


class BatteryState(NamedTuple):
    consumed_mah: float = 0.0
    current_a: float = 0.0


def current_for_thrust(thrust_norm: float, armed: bool) -> float:
    if not armed:
        return 0.2
    t = min(max(thrust_norm, 0.0), 1.0)
    return IDLE_CURRENT_A + FULL_THRUST_CURRENT_A * t**1.5  # power ~ thrust^1.5 (momentum theory)


def step(state: BatteryState, current_a: float, dt: float) -> BatteryState:
    return BatteryState(state.consumed_mah + current_a * dt / 3.6, current_a)


def remaining_frac(state: BatteryState, capacity_mah: float) -> float:
    return min(1.0, max(0.0, 1.0 - state.consumed_mah / capacity_mah))


def voltage_v(state: BatteryState, capacity_mah: float, cells: int) -> float:
    ocv = CELL_EMPTY_V + (CELL_FULL_V - CELL_EMPTY_V) * remaining_frac(state, capacity_mah)
    return cells * (ocv - state.current_a * CELL_RESISTANCE_OHM)

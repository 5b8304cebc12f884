"""When was the vehicle in the air? From the autopilot's landed state, else from the data.

Sources, in the order they are trusted:
1. `landed_state`: what the reader found (meta `airborne_intervals_s`: the autopilot's
   landed state / land detector, or a column map's explicit airborne rule).
2. `at_rest`: from the data. On the ground the vehicle is at rest: its accelerometer reads
   gravity, constant to within the sensor noise, whatever the thrust command does, because
   the ground carries the weight. In the air the specific force follows the thrust and the
   controller's corrections. So a stretch whose specific force is as quiet as the quietest
   second of the log, with the thrust command below what the vehicle flies at, is ground
   contact; without a thrust command it must also stand still (horizontal velocity within
   its noise) and lie nearer the lowest such stretch's height than the flight's. The rest
   of the armed time is airborne. Without an accelerometer the height is the
   quiet signal. A log with no such stretch never touched the ground: airborne throughout.
   With a height, each airborne stretch next to a rest then starts where the height leaves
   that rest's ground level and ends where it returns to it (motors spooling on the ground).
3. `thrust_vs_hover`: no accelerometer, no height, but a thrust command and an identified
   hover thrust (a model): airborne where the command gives at least half the weight.

Never a fixed throttle fraction: a racing quad hovers at 10 %, a heavy one at 70 %.
Every threshold below is relative to this log's own noise or to the identified hover.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ground.flightlog import FlightLog, MissingSignals
from ground.intervals import Interval
from ground.intervals import complement as _complement, intersect as _intersect, merge as _merge
from ground.names import SPECIFIC_FORCE
from ground.readers.common import intervals_from_mask
from models.vehicle import GRAVITY_M_S2


# Length of the window over which "quiet" is judged [s]: long enough to average a few
# hundred accelerometer samples at 100 Hz+, shorter than the pause before a take-off.
REST_WINDOW_S = 1.0
# A window is at rest when the spread of its quiet signal is at most this many times the
# log's noise floor (the spread of its quietest windows): a resting vehicle's spread is
# the sensor's (factor ~1); the controller's corrections in flight give several times it
# (measured: S250AQ 0.018 m/s² at rest vs 0.085 for the quietest 5 % of flight).
REST_NOISE_FACTOR = 3.0
# The noise floor is this percentile of the windows' spreads, not the minimum: a log that
# repeats samples (dropouts, quantised values) has windows of zero spread.
NOISE_FLOOR_PERCENTILE = 1.0
MAD_TO_SD = 1.4826  # median absolute deviation -> standard deviation of a normal distribution
# Thrust source: airborne while the command gives at least this fraction of the weight. A
# vehicle below half its weight falls at more than g/2, which no controlled flight holds
# for long; idle on the ground sits far below it (thrust grows ~ with the square of the
# rotor speed, so idle throttle gives a small fraction of hover thrust).
THRUST_AIRBORNE_WEIGHT_FRACTION = 0.5

# With a command below THRUST_AIRBORNE_WEIGHT_FRACTION of hover, a vehicle in the air feels
# |f| = thrust / mass < that fraction of g; resting on the ground it feels g. Half-way
# between (0.75 g) separates the two with room for the thrust curve's shape.
SUPPORTED_FORCE_FRACTION = 0.5 * (1.0 + THRUST_AIRBORNE_WEIGHT_FRACTION)


@dataclass(frozen=True)
class Airborne:
    """Airborne time of one log and how it was found (for the verdicts)."""

    intervals_s: tuple[Interval, ...]
    source: str  # landed_state | at_rest | no_ground_contact | thrust_vs_hover
    detail: str  # one line a user reads

    def to_json(self) -> dict:
        return {"intervals_s": [list(iv) for iv in self.intervals_s], "source": self.source, "detail": self.detail}


def detect(log: FlightLog, hover_thrust_norm: float | None = None,
           thrust_norm_of_weight=None) -> Airborne:
    """Airborne time of `log`.

    hover_thrust_norm: the identified hover command (from a model), used to tell resting
    from hovering and, when the log has neither accelerometer nor height, as the source.
    thrust_norm_of_weight: optional callable u -> thrust / weight (a model's thrust map);
    default: thrust proportional to the command, u / hover_thrust_norm.
    MissingSignals when the log carries nothing to decide from.
    """
    src = log.meta.get("source", "log")
    if "airborne_intervals_s" in log.meta and log.meta["airborne_intervals_s"] is not None:
        iv = tuple((float(a), float(b)) for a, b in log.meta["airborne_intervals_s"])
        return Airborne(iv, "landed_state", f"the log's own airborne state ({log.meta.get('reader', 'reader')})")
    armed = _armed(log)
    quiet_name = "specific force" if log.has(*SPECIFIC_FORCE) else ("height" if log.has("z_ned_m") else None)
    if quiet_name is not None:
        return _from_rest(log, armed, quiet_name, hover_thrust_norm)
    if log.has("thrust_ref_norm") and hover_thrust_norm is not None and 0 < hover_thrust_norm < 1:
        s = log.series["thrust_ref_norm"]
        tw = (thrust_norm_of_weight(s.v) if thrust_norm_of_weight is not None else s.v / hover_thrust_norm)
        iv = _intersect(intervals_from_mask(s.t_s, tw >= THRUST_AIRBORNE_WEIGHT_FRACTION), armed)
        return Airborne(tuple(iv), "thrust_vs_hover",
                        f"thrust command ≥ {THRUST_AIRBORNE_WEIGHT_FRACTION:g} of the weight "
                        f"(identified hover {hover_thrust_norm:.3f})")
    raise MissingSignals(f"{src}: cannot tell airborne time: the log has no landed state, no accelerometer "
                         "(fx/fy/fz) and no height (z), and no model hover thrust was given")


def _armed(log: FlightLog) -> list[Interval]:
    lo, hi = log.t_range_s
    if not log.segments:
        return [(lo, hi)]
    return _merge([(g.t_start_s, g.t_end_s) for g in log.segments if g.armed])


def window_stats(t: np.ndarray, v: np.ndarray, before_s: float, after_s: float) -> tuple[np.ndarray, np.ndarray]:
    """Mean and standard deviation of v over [t - before_s, t + after_s] at every sample of
    t (sorted); the deviation is NaN where the window holds fewer than 3 samples."""
    v = np.asarray(v, float)
    c1 = np.concatenate([[0.0], np.cumsum(v)])
    c2 = np.concatenate([[0.0], np.cumsum(v * v)])
    a = np.searchsorted(t, t - before_s, side="left")
    b = np.searchsorted(t, t + after_s, side="right")
    n = np.maximum(b - a, 1)
    mean = (c1[b] - c1[a]) / n
    sd = np.sqrt(np.maximum((c2[b] - c2[a]) / n - mean * mean, 0.0))
    sd[(b - a) < 3] = np.nan
    return mean, sd


def _from_rest(log: FlightLog, armed: list[Interval], quiet_name: str, hover: float | None) -> Airborne:
    if quiet_name == "specific force":
        fs = [log.series[k] for k in SPECIFIC_FORCE]
        t = fs[0].t_s
        f = np.stack([np.interp(t, s.t_s, s.v) for s in fs], axis=-1)
        q = np.linalg.norm(f, axis=-1)
    else:
        t, q = log.series["z_ned_m"].t_s, log.series["z_ned_m"].v
    # a sample is quiet when the window ending at it or the one starting at it is: so a
    # rest ends at the lift-off itself, not half a window before it
    back, fwd = window_stats(t, q, REST_WINDOW_S, 0.0)[1], window_stats(t, q, 0.0, REST_WINDOW_S)[1]
    ok = np.isfinite(back) | np.isfinite(fwd)
    if ok.sum() < 3:
        raise MissingSignals(f"{log.meta.get('source', 'log')}: too few {quiet_name} samples to tell airborne time")
    both = np.concatenate([back[np.isfinite(back)], fwd[np.isfinite(fwd)]])
    floor = float(np.percentile(both, NOISE_FLOOR_PERCENTILE))
    limit = REST_NOISE_FACTOR * max(floor, np.finfo(float).tiny)
    rest = (np.nan_to_num(back, nan=np.inf) <= limit) | (np.nan_to_num(fwd, nan=np.inf) <= limit)
    why = [f"{quiet_name} as quiet as its noise floor ({floor:.3g}) for {REST_WINDOW_S:g} s"]
    if not log.has("thrust_ref_norm"):
        # no command to say the ground carries the weight: a quiet hover or a low pass looks
        # like a rest (a simulator's IMU is as quiet in the air as on the ground), so resting
        # must also be standing still and at the ground level
        rest, said = _still_and_lowest(log, t, rest, ok)
        why += said
    if log.has("thrust_ref_norm"):
        # resting on the ground needs the ground to carry the weight: a command that gives
        # at least half of it would be holding a quiet hover, not resting
        u = log.series["thrust_ref_norm"]
        u_at = np.interp(t, u.t_s, u.v)
        if hover is not None and 0 < hover < 1:
            h, said = hover, f"identified hover command {hover:.3f}"
        else:
            # what the vehicle flies at: the median command where it is not quiet
            moving = ok & ~rest
            h = float(np.median(u_at[moving])) if moving.any() else np.inf
            said = f"median in-flight command {h:.3f}"
        low = u_at < THRUST_AIRBORNE_WEIGHT_FRACTION * h
        rest &= low
        why.append(f"thrust command below {THRUST_AIRBORNE_WEIGHT_FRACTION:g} x the {said}")
        if quiet_name == "specific force":
            # motors idling on the ground shake the accelerometer (not quiet), but the ground
            # still carries the weight: in the air |f| is thrust / mass, under half of g with
            # that command; on the ground it stays at g
            mean_f = window_stats(t, q, REST_WINDOW_S / 2, REST_WINDOW_S / 2)[0]
            rest |= low & (mean_f > SUPPORTED_FORCE_FRACTION * GRAVITY_M_S2)
            why.append(f"or that command with |f| above {SUPPORTED_FORCE_FRACTION:g} g (the ground carries the weight)")
    ground = [(a, b) for a, b in intervals_from_mask(t, rest) if b - a >= REST_WINDOW_S / 2]
    lo, hi = log.t_range_s
    air = [(a, b) for a, b in _intersect(_complement(ground, lo, hi), armed) if b - a >= REST_WINDOW_S / 2]
    if not ground:
        return Airborne(tuple(air), "no_ground_contact",
                        f"no stretch at rest on the ground ({'; '.join(why)}): airborne throughout the armed time")
    if log.has("z_ned_m"):
        air, said = _at_ground_level(log.series["z_ned_m"], ground, air)
        if said:
            why.append(said)
    return Airborne(tuple(air), "at_rest", "on the ground where " + "; ".join(why))


def _still_and_lowest(log: FlightLog, t: np.ndarray, rest: np.ndarray, ok: np.ndarray) -> tuple[np.ndarray, list[str]]:
    """Without a thrust command, keep as rest only what stands still and lies at the ground:
    - still: each horizontal velocity's mean over the window within REST_NOISE_FACTOR x that
      velocity's noise floor (the 1st percentile of its window spreads): a low pass or a
      drifting hover moves, a vehicle on the ground does not;
    - at the ground: a quiet stretch whose median height is nearer the lowest quiet
      stretch's than the flight's median height (half-way between the two): a hover higher
      up is not a rest. Not a band from the height's noise: a vehicle rests centimetres apart
      on a pad and on the floor, and motion capture resolves a tenth of a millimetre."""
    said = []
    flying = ok & ~rest  # not even quiet: in the air, whatever the tests below decide
    vel = [log.series[k] for k in ("vx_ned_m_s", "vy_ned_m_s") if log.has(k)]
    for s in vel:
        v_at = np.interp(t, s.t_s, s.v)
        mean, sd = window_stats(t, v_at, REST_WINDOW_S / 2, REST_WINDOW_S / 2)
        good = np.isfinite(sd)
        if good.sum() >= 3:
            noise = max(float(np.percentile(sd[good], NOISE_FLOOR_PERCENTILE)), np.finfo(float).tiny)
            rest &= np.abs(mean) <= REST_NOISE_FACTOR * noise
    if vel:
        said.append("standing still (horizontal velocity within its noise)")
    if not log.has("z_ned_m"):
        return rest, said
    z = log.series["z_ned_m"]
    z_at = np.interp(t, z.t_s, z.v)
    stretches = [(a, b) for a, b in intervals_from_mask(t, rest) if b - a >= REST_WINDOW_S / 2]
    if not stretches:
        return rest, said
    levels = [float(np.median(z_at[(t >= a) & (t <= b)])) for a, b in stretches]
    ground_z = max(levels)  # NED: the lowest quiet stretch
    if not flying.any():
        return rest, said
    flight_h = ground_z - float(np.median(z_at[flying]))  # the flight's typical height above it
    for (a, b), med in zip(stretches, levels):
        if ground_z - med > 0.5 * flight_h:  # nearer the flight's height than the ground's
            rest &= ~((t >= a) & (t <= b))
    said.append(f"nearer the lowest quiet stretch's height than the flight's ({flight_h:.3g} m above it)")
    return rest, said


def _at_ground_level(z, ground: list[Interval], air: list[Interval]) -> tuple[list[Interval], str]:
    """Lift-off and touch-down from the height: the motors spool up before a take-off and
    down after a landing while the ground still carries the vehicle (not quiet, command
    rising past half the hover), so each airborne stretch next to a rest starts where the
    height first leaves that rest's ground level and ends where it last does. "Leaves" is
    by more than the height's own spread: the larger of the quietest second in flight (the
    height hold's wander) and REST_NOISE_FACTOR x its spread at rest (the sensor's)."""
    t, v = z.t_s, z.v
    if t.size < 3:
        return air, ""
    sd = window_stats(t, v, REST_WINDOW_S, 0.0)[1]
    inside = np.zeros(t.size, bool)
    for a, b in air:  # windows wholly in the air
        inside |= (t >= a + REST_WINDOW_S) & (t <= b)
    flying = sd[inside & np.isfinite(sd)]
    if flying.size < 3:
        return air, ""
    wander = float(np.percentile(flying, NOISE_FLOOR_PERCENTILE))
    tol = 2.0 * float(np.median(np.diff(t)))  # a ground stretch ends within a sample or two of the flight
    out, bands = [], []

    def level(g: Interval) -> tuple[float, float] | None:
        """Ground level and band of a rest: median and MAD, as a barometer's height jumps when
        the rotors stop (prop wash) in the first samples of the rest after a landing."""
        m = (t >= g[0]) & (t <= g[1])
        if m.sum() < 3:
            return None
        med = float(np.median(v[m]))
        spread = MAD_TO_SD * float(np.median(np.abs(v[m] - med)))
        return med, max(wander, REST_NOISE_FACTOR * spread)

    def clear(a: float, b: float, lv: tuple[float, float]) -> list[Interval]:
        """Stretches of [a, b] held above the ground level for a whole rest window: a noisy
        sample, or a barometer's wander in the rotors' wash, past the band is not a lift-off."""
        m = (t >= a) & (t <= b)
        return [iv for iv in intervals_from_mask(t[m], lv[0] - v[m] > lv[1])  # NED: up is -z
                if iv[1] - iv[0] >= REST_WINDOW_S]

    for a, b in air:
        before = [g for g in ground if abs(g[1] - a) <= tol]
        after = [g for g in ground if abs(g[0] - b) <= tol]
        # a height that never clears its band (a low hop, a GPS height) cannot place the
        # lift-off: the accelerometer's edge stands
        if before and (lv := level(before[-1])) is not None and (up := clear(a, b, lv)):
            a = up[0][0]
            bands.append(lv[1])
        if after and (lv := level(after[0])) is not None and (up := clear(a, b, lv)):
            b = up[-1][1]
            bands.append(lv[1])
        if b - a >= REST_WINDOW_S / 2:
            out.append((a, b))
    if not bands:
        return air, ""
    return out, (f"lift-off and touch-down where the height leaves the ground level by more than "
                 f"{max(bands):.3g} m (its spread)")

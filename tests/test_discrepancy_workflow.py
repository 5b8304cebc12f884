"""Discrepancy workflow on flights with a known hidden effect (issue 6 "must hold").

Truth: the physics vehicle with an effect switched on, mocap-level noise on what is
recorded. Base model: the thesis's hybrid model *identified* from effect-free flights
(process models, first-order thrust), so the base has its own, honest, modelling error.
Identification and held-out flights are different routes (different seeds).
"""

import math

import numpy as np
import pytest

from ground.discrepancy import candidates as C
from ground.discrepancy import report
from ground.discrepancy import workflow as W
from ground.discrepancy.flights import fly_hidden, identified_base
from ground.discrepancy.simulate import flight_data, residual, simulate
from models import effects as E
from models.experiment import NoiseSpec
from models.physics_vehicle import PhysicsVehicle

# One hidden strength per effect: typical magnitudes (DESIGN §6). Ground effect with a large
# rotor (R = 0.25 m): at R = 0.12 m it is named too, but the identified base's own vertical
# error (~0.05 m/s²) is as large as the effect, so the held-out cut stays near 20 %.
HIDDEN = {
    "linear_drag": E.LinearDrag(0.4, 0.45, 0.2),
    "rotor_drag": E.RotorDrag(0.4, 0.2),
    "quadratic_drag": E.QuadraticDrag(0.05),
    "ground_effect": E.GroundEffect(0.25),
    "thrust_lag": E.ThrustLag(0.05),
    "battery_sag": E.BatterySag(0.003),
    "wind": E.Wind(3.0, -2.0),
    "thrust_curve": E.ThrustCurve(0.3),
    "attitude_bias": E.AttitudeBias(0.03, -0.02),
    "delay": E.CommandDelay(0.06),
}
DURATION_S, RATE_HZ = 30.0, 50.0
MOCAP = NoiseSpec.mocap()


@pytest.fixture(scope="module")
def base():
    return identified_base(DURATION_S, RATE_HZ, MOCAP)


def flights(effects, seed, noise=MOCAP, profile="route"):
    idf = fly_hidden(effects, DURATION_S, RATE_HZ, noise, seed, profile)
    ho = fly_hidden(effects, DURATION_S, RATE_HZ, noise, seed + 1000)
    return flight_data(idf), flight_data(ho)


def run(base, effects, seed=3, noise=MOCAP, profile="route"):
    idd, hod = flights(effects, seed, noise, profile)
    return W.run(base, base.to_dict(), idd, hod)


def test_library_covers_every_effect():
    assert set(HIDDEN) == set(E.EFFECTS)


@pytest.mark.parametrize("name", sorted(HIDDEN))
def test_hidden_effect_is_named_estimated_and_closes_the_gap(base, name):
    hidden = HIDDEN[name]
    res = run(base, (hidden,))
    sel = res.selection
    assert sel.named, f"{name}: nothing named; first round: {[(e.name, e.why_not) for e in sel.rounds[0]]}"
    first = sel.named[0]
    assert first.name == name
    main = hidden.MAIN
    assert first.fit.params[main] == pytest.approx(hidden.params()[main], rel=0.2)
    # held-out RMSE over the signals the effect acts on, re-simulated (not linearised)
    assert res.cut(tuple(hidden.ACTS_ON)) >= 0.5
    assert len(sel.named) == 1, f"{name}: also named {[e.name for e in sel.named[1:]]}"


@pytest.mark.parametrize("seed", [3, 11, 23])
def test_no_hidden_effect_names_none(base, seed):
    res = run(base, (), seed=seed)
    assert res.selection.outcome == "no significant missing effect"
    assert res.augmented_doc is None


def _sized(name: str, x: float) -> E.Effect:
    """The effect with its main parameter at x, its other size parameters in typical proportion."""
    cls = E.EFFECTS[name]
    main = cls.MAIN
    typ, unit = abs(cls.TYPICAL[main]), cls.PARAMS[main].unit
    return cls(**{**cls.TYPICAL, **{k: v / typ * x for k, v in cls.TYPICAL.items() if cls.PARAMS[k].unit == unit}})


@pytest.mark.parametrize("name", ["ground_effect", "battery_sag"])  # solved by bisection / in closed form
def test_not_found_reports_the_size_the_flight_would_have_named(base, name):
    """What "not found" rules out is a size: the smallest one an effect-free flight reports is
    named when the same flight carries three times it, and not at a third of it."""
    res0 = run(base, (), seed=3)
    x0 = res0.selection.detectable[name]
    assert x0 is not None and x0 > 0
    assert f"{name}: {E.EFFECTS[name].MAIN} ≥ {x0:.3g}" in report.text(res0)
    assert [e.name for e in run(base, (_sized(name, 3.0 * x0),), seed=3).selection.named] == [name]
    assert run(base, (_sized(name, x0 / 3.0),), seed=3).selection.named == []


def test_two_hidden_effects_both_named(base):
    res = run(base, (E.LinearDrag(0.45, 0.45, 0.2), E.GroundEffect(0.25)), seed=5)
    named = [e.name for e in res.selection.named]
    assert set(named) == {"linear_drag", "ground_effect"}
    assert res.cut(("ax_ned_m_s2", "ay_ned_m_s2", "az_ned_m_s2")) > 0.5


def test_exact_base_and_noise_free_data_recover_parameters_exactly():
    """With the true vehicle as base and no noise, fits are exact: the workflow's own error."""
    b = PhysicsVehicle()
    res = run(b, (HIDDEN["attitude_bias"],), noise=None)
    assert [e.name for e in res.selection.named] == ["attitude_bias"]
    assert res.selection.named[0].fit.params["pitch_bias_rad"] == pytest.approx(-0.02, rel=1e-3)
    assert res.cut() > 0.99


@pytest.mark.parametrize("name", ["linear_drag", "ground_effect"])
def test_flight_that_does_not_excite_the_effect_says_so(base, name):
    """A hover at 5 m shows no ground and little speed. Identifiability comes from the
    information the flight carries (not a fixed speed gate): either the effect is found with
    its size, or it is declared not identifiable -- and no other effect is invented to explain
    what little residual there is."""
    hidden = HIDDEN[name]
    res = run(base, (hidden,), seed=7, profile="hover")
    sel = res.selection
    if sel.named:
        assert [e.name for e in sel.named] == [name]
        assert sel.named[0].fit.params[hidden.MAIN] == pytest.approx(hidden.params()[hidden.MAIN], rel=0.2)
    else:
        assert name in sel.not_identifiable
        assert "to reveal it" in sel.not_identifiable[name]
    if name == "ground_effect":  # never below 3 m: no information about the ground at all
        assert sel.outcome == "no significant missing effect"
        assert "low passes" in sel.not_identifiable[name]


def test_a_reset_is_left_out_for_as_long_as_the_model_remembers_it(base):
    """The samples after a full reset are invalid for the slowest loop's Td + 4 Tp (2 % left of
    the reset's mismatch), not a fixed time: a slow vehicle's transient must not become a residual."""
    from dataclasses import replace

    from ground.discrepancy.simulate import DEFAULT_SETTLE_S, settle_time
    from models.hybrid import HybridVehicle
    from models.process import Fopdt

    slow = HybridVehicle(replace(base.config, roll=replace(base.config.roll, pm=Fopdt(1.0, 0.2, 0.05))))
    assert settle_time(slow) == pytest.approx(max(0.05 + 4 * 0.2, settle_time(base)))
    assert settle_time(PhysicsVehicle()) == DEFAULT_SETTLE_S
    d = flight_data(fly_hidden((), 5.0, RATE_HZ, None, 1))
    p = simulate(slow, d)
    first = int(np.argmax(p.valid))
    assert first == math.ceil(settle_time(slow) * RATE_HZ - 1e-9)


def test_an_effect_acting_in_one_regime_is_not_called_absorbed_by_the_rest_of_the_flight(base):
    """A joint refit's last effect is dropped as absorbed when it moves the prediction by less
    than the floor where it acts; a ground effect that acts only in the low passes is measured
    there, not averaged over the flight and all six signals."""
    from ground.discrepancy.selection import FLOOR, SCALE, SIGNALS, absorbed

    d = flight_data(fly_hidden((), DURATION_S, RATE_HZ, MOCAP, 3))
    ctx = C.Context(d, simulate(base, d), base.hover_thrust_norm)
    az = SIGNALS.index("az_ned_m_s2")
    h = d.height_m[ctx.idx]
    found = 0
    for r in np.geomspace(0.02, 0.25, 25):
        ge = E.GroundEffect(float(r))
        dn = C.delta(ge, ctx) / SCALE
        diluted = float(np.sqrt(np.mean(dn ** 2)))  # the old measure: every sample, six signals
        low = h < 4.0 * r  # two rotor diameters: where ground effect acts
        if diluted < FLOOR and low.any() and np.sqrt(np.mean(dn[low, az] ** 2)) >= 2.0 * FLOOR:
            assert not absorbed(ge, ctx), r
            found += 1
    assert found, "no rotor radius between the old and the new measure on this flight"
    assert absorbed(E.GroundEffect(0.01), ctx)  # a 1 cm rotor at these heights: nothing to do


def test_anchored_simulation_of_the_true_model_is_exact():
    hidden = HIDDEN["linear_drag"]
    d = flight_data(fly_hidden((hidden,), 10.0, RATE_HZ, seed=1))
    for window in (2.0, math.inf):
        p = simulate(PhysicsVehicle(), d, (hidden,), window)
        assert np.abs(residual(d, p)[p.valid]).max() < 1e-6
    base = simulate(PhysicsVehicle(), d, (), 2.0)
    assert np.sqrt(np.mean(residual(d, base)[base.valid, 3:5] ** 2)) > 0.3


def test_linearised_delta_matches_resimulation():
    """The candidates' cheap predictions (around the base model's prediction, at the measured
    state) agree with re-simulating the model with the effect, on a flight that has it."""
    base = PhysicsVehicle()
    for eff in (HIDDEN["linear_drag"], HIDDEN["ground_effect"], HIDDEN["thrust_lag"], HIDDEN["delay"],
                HIDDEN["battery_sag"], HIDDEN["attitude_bias"]):
        d = flight_data(fly_hidden((eff,), 12.0, RATE_HZ, seed=2))
        p0 = simulate(base, d)
        ctx = C.Context(d, p0, base.hover_thrust_norm)
        p1 = simulate(base, d, (eff,))
        real = (p1.out - p0.out)[ctx.idx]
        lin = C.delta(eff, ctx)
        err = np.sqrt(np.mean((real - lin) ** 2, axis=0))
        size = np.sqrt(np.mean(real ** 2, axis=0))
        acted = size > 1e-2 * size.max()
        if not isinstance(eff, E.CommandDelay):  # thrust/force effects: judged on accelerations
            acted[:3] = False  # (their small knock-on on attitude through the mixer is not modelled)
        # thrust lag: the vehicle's rotor-speed lag and mixer are not linear in thrust, so lag
        # and vehicle do not quite commute; selection.refine re-simulates to remove the bias
        # delay: the vehicle's yaw-rate loop saturates now and then, which a pure shift misses
        tol = {"thrust_lag": 0.5, "delay": 0.2}.get(eff.NAME, 0.1)
        assert np.all(err[acted] < tol * size[acted]), (eff.NAME, err, size)


def test_constant_heading_cannot_tell_attitude_bias_from_wind():
    """Never turning, a body-fixed thrust tilt and a world-fixed push look alike: the joint
    fit of the two candidates is strongly correlated (the selection then reports both fitted
    rather than picking one silently); with the heading turning they separate."""
    from ground.discrepancy import selection as S

    d = flight_data(fly_hidden((E.Wind(3.0, -2.0, 0.5, 0.0),), 12.0, RATE_HZ, seed=2))
    held = d.take(np.arange(len(d)))
    held.euler_rad[:, 2] = 0.3  # as if the flight had held one heading throughout
    base = PhysicsVehicle()
    corr = {}
    for label, data in (("turning", d), ("held", held)):
        ctx = C.Context(data, simulate(base, data), base.hover_thrust_norm)
        r = residual(data, ctx.pred)
        fits = [C.fit(cls, ctx, r) for cls in (E.Wind, E.AttitudeBias)]
        corr[label] = abs(S.correlation(fits[0], fits[1], ctx, C.noise_sigma(r, ctx)))
    assert corr["held"] >= S.CONFOUNDED
    assert corr["turning"] < corr["held"]

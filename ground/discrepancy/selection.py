"""Naming the missing effect(s): fit on the identification flight, judge on held-out data.

Each round fits every candidate not yet chosen to the current residual of the
identification flight, then scores it on the held-out flight (a different flight, or the
held-out blocks of the same one: contiguous time, never shuffled samples):
- held-out gain: the fraction of the held-out normalised squared residual it removes, on
  the signals and samples it moves (candidates are ranked by the absolute reduction);
- blocked folds: the held-out flight is cut into contiguous time blocks; in the blocks where
  the effect moves the signals by more than the noise, it must help in all but at most one
  (a fluke fit helps some blocks and hurts others);
- evidence: ΔBIC on the identification flight with the effective sample size of its
  (correlated) residual, n(1-ρ)/(1+ρ), plus the held-out predictive log-likelihood ratio,
  ≤ -10 ("very strong", Kass & Raftery 1995);
- plausibility: a fit that runs to the edge of the effect's plausible range is rejected.
Among the passing candidates the one with the largest held-out reduction leads; candidates
the flights cannot tell from it (evidence difference < 10 and canonical correlation of their
joint fit ≥ CONFOUNDED: wind vs attitude bias at one heading, linear vs rotor drag, lag vs
delay) are reported with it, both fitted, and the one with fewer parameters is named. The
named effect is re-simulated for real (not linearised) and the round repeats. No candidate
passing in the first round is the clear outcome "no significant missing effect". A
candidate that does not pass is reported "not identifiable" when an effect of typical size
would not reach the evidence on this flight (candidates.information), with the flight that
would reveal it, instead of being judged absent.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ground.discrepancy import candidates as C
from ground.discrepancy.simulate import SCALE, SIGNALS, FlightData, residual, simulate
from models import effects as E

MIN_GAIN = 0.05  # held-out normalised SSE an effect must remove to be worth naming
MAX_BIC = -C.EVIDENCE  # "very strong" evidence on the Kass-Raftery scale
FOLDS = 5
# |correlation| of two candidates' parameters in their joint fit above which, when the flights'
# evidence does not prefer one either, the flight cannot tell them apart (0.9: the joint fit's
# standard errors are inflated ≥ 2.3×, 1/sqrt(1 - 0.9²))
CONFOUNDED = 0.9
AMBIGUOUS = 0.9  # runner-up held-out gain within this fraction of the winner's: ambiguous
# Residual RMS (SCALE units: 0.01 m/s², 0.001 rad) below which nothing is worth naming: gains
# are measured against at least this much, so a model that already fits to within it (e.g.
# noise-free data of the right model) reports no missing effect rather than fitting round-off.
FLOOR = 0.1


@dataclass
class Evidence:
    fit: C.CandidateFit
    holdout_gain: float = 0.0
    fold_gains: list[float] = field(default_factory=list)
    delta_bic: float = 0.0  # ΔBIC on the identification flight (effective sample size)
    delta_ll_holdout: float = 0.0  # predictive -2 Δlog-likelihood on the held-out flight
    holdout_reduction: float = 0.0  # absolute drop of the normalised held-out SSE: the ranking
    acted: list[str] = field(default_factory=list)
    passed: bool = False
    why_not: str = ""

    @property
    def name(self) -> str:
        return self.fit.name

    @property
    def evidence(self) -> float:
        """Evidence from both flights (independent, so their log-likelihoods add): ΔBIC on the
        identification flight, where the parameters were fitted, plus the predictive
        log-likelihood ratio on the held-out one, where they were not (no penalty)."""
        return self.delta_bic + self.delta_ll_holdout

    def to_dict(self) -> dict:
        f = self.fit
        return {"effect": f.name, "identifiable": f.identifiable, "params": f.params, "stderr": f.stderr,
                "fit_gain": round(f.gain, 6), "holdout_gain": round(self.holdout_gain, 6),
                "holdout_reduction": round(self.holdout_reduction, 3), "judged_on": self.acted,
                "fold_gains": [round(g, 4) for g in self.fold_gains], "delta_bic": round(self.delta_bic, 2),
                "delta_ll_holdout": round(self.delta_ll_holdout, 2), "evidence": round(self.evidence, 2),
                "passed": self.passed, "why_not": self.why_not or f.reason}


@dataclass
class Selection:
    named: list[Evidence]
    rounds: list[list[Evidence]]
    not_identifiable: dict[str, str]
    ambiguous: dict[str, str]  # named effect -> the alternative the flight barely tells apart
    verified_gain: dict[str, float]  # named effect -> held-out gain after real re-simulation
    # named effect -> the alternatives this flight cannot tell from it (joint-fit correlation,
    # both fitted), e.g. wind vs attitude bias, linear vs quadratic drag, thrust lag vs delay
    confounded: dict[str, list[dict]] = field(default_factory=dict)
    replaced: dict[str, str] = field(default_factory=dict)  # named effect -> the one it took over
    # first-round candidates that did not pass -> the smallest size of their main parameter this
    # flight would have shown (None: none in the plausible range): what "not found" rules out
    detectable: dict[str, float | None] = field(default_factory=dict)

    @property
    def effects(self) -> tuple[E.Effect, ...]:
        return tuple(ev.fit.effect for ev in self.named)

    @property
    def suggestive(self) -> list[Evidence]:
        """First-round candidates that helped the held-out flight but lacked the evidence to be
        named (e.g. ΔBIC): worth a longer or richer flight, not an effect yet."""
        named = {ev.name for ev in self.named}
        return [ev for ev in (self.rounds[0] if self.rounds else [])
                if not ev.passed and ev.name not in named and ev.fit.identifiable and ev.holdout_gain >= MIN_GAIN
                and not ev.fit.at_bound]

    @property
    def outcome(self) -> str:
        if self.named:
            return "named: " + ", ".join(ev.name for ev in self.named)
        return "no significant missing effect"


def _sse(r_norm: np.ndarray) -> float:
    return float(np.sum(r_norm * r_norm))


def _gain(before: np.ndarray, after: np.ndarray) -> float:
    floor = before.size * FLOOR**2
    return (_sse(before) - _sse(after)) / max(_sse(before), floor)


def _ll(n_eff: float, before: np.ndarray, after: np.ndarray) -> float:
    floor = before.size * FLOOR**2
    return float(n_eff * math.log(max(_sse(after), floor) / max(_sse(before), floor)))


def absorbed(effect: E.Effect, ctx: C.Context) -> bool:
    """True when `effect`, refitted jointly with those named before it, moves the prediction
    by less than FLOOR where it acts: it was only patching an earlier fit. Judged on the
    signals and samples it moves (as `judge`), not diluted by those it never touches (a drag
    on ax/ay, a ground effect in the low passes)."""
    dn = C.delta(effect, ctx) / SCALE
    acted, where = C.moved(dn)
    return not where.any() or float(np.sqrt(np.mean(dn[where][:, acted] ** 2))) < FLOOR


def judge(fit: C.CandidateFit, ctx_id: C.Context, r_id: np.ndarray, ctx_ho: C.Context, r_ho: np.ndarray,
          min_gain: float = MIN_GAIN, folds: int = FOLDS, off_id: np.ndarray | None = None,
          off_ho: np.ndarray | None = None) -> Evidence:
    """Score a fitted candidate; `off_*` are the changes of a named effect it would replace
    (its net change is its own minus those)."""
    ev = Evidence(fit)
    if not fit.identifiable:
        ev.why_not = "not identifiable from this flight: " + fit.reason
        return ev
    rn = r_ho[ctx_ho.idx] / SCALE
    dn = (C.delta(fit.effect, ctx_ho) - (0.0 if off_ho is None else off_ho)) / SCALE
    # judged on the signals it moves: an effect on thrust alone must not have its gain
    # diluted by, say, a yaw-rate mismatch that no thrust effect could touch
    # ... and on the samples it moves: an effect of a regime (ground effect in the low passes)
    # is judged where it acts, not diluted by the rest of the flight
    acted, where = C.moved(dn)
    ev.acted = [s for s, a in zip(SIGNALS, acted) if a]
    rn, dn = rn[:, acted], dn[:, acted]
    ev.holdout_gain = _gain(rn[where], rn[where] - dn[where])
    ev.holdout_reduction = _sse(rn) - _sse(rn - dn)
    blocks = [b for b in np.array_split(np.arange(rn.shape[0]), folds) if b.size]
    ev.fold_gains = [_gain(rn[b], rn[b] - dn[b]) for b in blocks]
    # a block counts where the effect moves the signals by more than the noise there (an effect
    # of a regime -- low passes, the end of a battery -- is absent from some blocks)
    sig = np.maximum(np.sqrt(np.mean((rn - dn) ** 2, axis=0)), FLOOR)
    ratio_ho = C.effective_n((rn - dn) / sig) / max(rn.shape[0], 1)
    informative = [float(np.sum((dn[b] / sig) ** 2)) * ratio_ho >= 1.0 for b in blocks]
    n_inf = sum(informative)
    helped = sum(g > 0 for g, i in zip(ev.fold_gains, informative) if i)
    rid = r_id[ctx_id.idx][:, acted] / SCALE[acted]
    did = (C.delta(fit.effect, ctx_id) - (0.0 if off_id is None else off_id))[:, acted] / SCALE[acted]
    after = rid - did
    n_eff = C.effective_n(after)
    ev.delta_bic = _ll(n_eff, rid, after) + fit.k * math.log(n_eff)
    ev.delta_ll_holdout = _ll(ratio_ho * rn.shape[0], rn, rn - dn)
    problems = []
    if fit.at_bound:
        problems.append(f"implausible: {', '.join(fit.at_bound)} ran to the edge of its plausible range")
    if ev.holdout_gain < min_gain:
        problems.append(f"held-out gain {ev.holdout_gain:.1%} < {min_gain:.0%}")
    if n_inf == 0:
        problems.append("below the noise in every held-out time block")
    elif helped < max(n_inf - 1, 1):
        problems.append(f"helps only {helped} of the {n_inf} held-out time blocks it acts in")
    if ev.evidence > MAX_BIC:
        problems.append(f"evidence ΔBIC {ev.delta_bic:.1f} + held-out {ev.delta_ll_holdout:.1f} > {MAX_BIC:g}")
    ev.passed = not problems
    ev.why_not = "; ".join(problems)
    return ev


def _jacobian(fit: C.CandidateFit, ctx: C.Context, noise: np.ndarray, names=None) -> np.ndarray:
    """(m, k) change of the noise-weighted signals per unit of each free parameter (or of
    `names`; central differences at the fitted values, steps of 1e-3 of the plausible range)."""
    cls = type(fit.effect)
    cols = []
    for name in names or C.free_params(cls):
        spec = cls.PARAMS[name]
        h = 1e-3 * (spec.hi - spec.lo)
        x = fit.effect.params()[name]
        up, dn = min(x + h, spec.hi), max(x - h, spec.lo)
        d_up = C.delta(cls(**{**fit.effect.params(), name: up}), ctx)
        d_dn = C.delta(cls(**{**fit.effect.params(), name: dn}), ctx)
        cols.append(((d_up - d_dn) / SCALE / noise).ravel() / (up - dn))
    return np.column_stack(cols)


def correlation(a: C.CandidateFit, b: C.CandidateFit, ctx: C.Context, noise: np.ndarray,
                names_a=None) -> float:
    """How far this flight can tell two candidates apart: the largest correlation, in their
    joint fit, between a combination of `a`'s parameters and one of `b`'s (the first canonical
    correlation of their sensitivity columns, noise-weighted; independent of how each effect is
    parameterised). 1 when some change of one is exactly a change of the other."""
    qs = []
    for f, names in ((a, names_a), (b, None)):
        j = _jacobian(f, ctx, noise, names)
        j = j[:, np.linalg.norm(j, axis=0) > 0]  # a parameter the flight does not move carries nothing
        if j.shape[1] == 0:
            return 0.0
        u, sv, _ = np.linalg.svd(j, full_matrices=False)
        qs.append(u[:, sv > sv[0] * 1e-8])
    return float(np.linalg.svd(qs[0].T @ qs[1], compute_uv=False)[0])


def tells_apart(best: Evidence, other: Evidence) -> bool:
    """Whether the flights prefer `best` over `other` with the evidence a named effect needs:
    the two explanations' likelihoods (identification flight, with the parameter-count
    penalty, plus held-out) differ by ≥ EVIDENCE."""
    return best.evidence - other.evidence <= MAX_BIC


# Command-side effects whose linearised fit is measurably biased (tests/test_discrepancy_*:
# thrust lag ~10 %, delay ~5 % -- enough for a second, spurious effect to patch the rest;
# curve and sag fit to < 1 % without help).
REFINE = (E.ThrustLag, E.CommandDelay)


def refine(model, data: FlightData, current: tuple[E.Effect, ...], fit: C.CandidateFit,
           window_s: float) -> C.CandidateFit:
    """Polish a command-side effect's parameter by re-simulating the identification flight.

    Their linearisation assumes the model's thrust response is linear and time-invariant;
    the vehicle's mixer and rotor map are not quite, which biases the linear fit by up to
    ~10 %. A bounded 1-D search around it on the simulated residual removes that bias."""
    eff = fit.effect
    if not isinstance(eff, REFINE) or len(C.free_params(type(eff))) != 1:
        return fit
    from dataclasses import replace

    from scipy.optimize import minimize_scalar

    name = C.free_params(type(eff))[0]
    spec = eff.PARAMS[name]
    x0 = getattr(eff, name)

    def cost(x: float) -> float:
        p = simulate(model, data, current + (replace(eff, **{name: float(x)}),), window_s)
        return _sse(residual(data, p)[p.valid] / SCALE)

    lo, hi = sorted((x0 * 0.6, x0 * 1.5))
    lo, hi = max(lo, spec.lo), min(hi, spec.hi)
    if not hi > lo:
        return fit
    sol = minimize_scalar(cost, bounds=(lo, hi), method="bounded", options={"xatol": 0.005 * abs(x0) + 1e-6,
                                                                             "maxiter": 8})
    if sol.fun >= cost(x0):
        return fit
    new = replace(eff, **{name: float(sol.x)})
    return C.CandidateFit(fit.name, new, new.params(), fit.stderr, fit.sse_before, min(fit.sse_after, sol.fun),
                          fit.n, fit.k, True, "refined by re-simulation", fit.at_bound)


def _replaced(cls: type[E.Effect], current: tuple[E.Effect, ...]) -> int | None:
    """Index of a named effect `cls` contains and would take over (a wind fit contains drag)."""
    return next((i for i, e in enumerate(current) if e.NAME in cls.REPLACES), None)


def _choose(passing: list[Evidence], ctx_id: C.Context, noise: np.ndarray) -> tuple[Evidence, list[dict]]:
    """The effect to name among the passing ones (largest held-out reduction first), and the
    alternatives the flights cannot tell from it. Among those, the one with the fewest
    parameters is named (Occam: a wind fit that finds no wind is a drag), and all are
    reported with their fits and the correlation of their joint fit."""
    best = passing[0]
    alike = [ev for ev in passing[1:] if not tells_apart(best, ev)
             and abs(correlation(best.fit, ev.fit, ctx_id, noise)) >= CONFOUNDED]
    simplest = min([best] + alike, key=lambda ev: (ev.fit.k, -ev.holdout_reduction))
    group = [ev for ev in [best] + alike if ev is not simplest]
    conf = [{"effect": ev.name, "params": ev.fit.params, "stderr": ev.fit.stderr,
             "holdout_gain": ev.holdout_gain,
             "correlation": correlation(simplest.fit, ev.fit, ctx_id, noise)} for ev in group]
    return simplest, conf


def _nested_alternatives(best: Evidence, ctx_id: C.Context, r_id: np.ndarray, noise: np.ndarray) -> list[dict]:
    """For an effect that contains a simpler one (wind contains rotor drag), the effects that
    explain its extra part as well: the simpler one plus another force effect (a world-fixed
    wind push and a body-fixed thrust tilt look alike while the heading stays put). Each is
    fitted on the residual left by the simpler part; confounded when the canonical correlation
    of the extra parameters with its parameters reaches CONFOUNDED and the flight's evidence does
    not prefer one."""
    eff = best.fit.effect
    part = eff.nested_part()
    if part is None:
        return []
    extra = [n for n in C.free_params(type(eff)) if n in eff.EXTRA]
    off = -C.delta(part, ctx_id)
    n_eff = C.effective_n(r_id[ctx_id.idx] / SCALE)
    out = []
    for cls in E.EFFECTS.values():
        if not cls.has_force_hooks() or cls.NAME in eff.NESTS or cls.NAME in eff.REPLACES or cls is type(eff):
            continue
        alt = C.fit(cls, ctx_id, r_id, offset=off)
        if not alt.identifiable or alt.at_bound:
            continue
        rho = correlation(best.fit, alt, ctx_id, noise, extra)
        worse = n_eff * math.log(max(alt.sse_after, 1e-12) / max(best.fit.sse_after, 1e-12)) + (
            alt.k + len(C.free_params(type(part))) - best.fit.k) * math.log(n_eff)
        if rho >= CONFOUNDED and worse < C.EVIDENCE:
            out.append({"effect": f"{part.NAME}+{cls.NAME}", "params": {**part.params(), **alt.params},
                        "stderr": alt.stderr, "holdout_gain": None, "correlation": rho})
    return out


def select(model, id_data: FlightData, ho_data: FlightData, max_effects: int = 3, window_s: float = 1.0,
           min_gain: float = MIN_GAIN, candidates: tuple[type[E.Effect], ...] | None = None,
           progress=None) -> Selection:
    """Greedy forward selection of effects missing from `model` (see the module docstring)."""
    pool = list(candidates or E.EFFECTS.values())
    chosen: list[Evidence] = []
    rounds: list[list[Evidence]] = []
    not_ident: dict[str, str] = {}
    ambiguous: dict[str, str] = {}
    confounded: dict[str, list[dict]] = {}
    replaced: dict[str, str] = {}
    detectable: dict[str, float | None] = {}
    verified: dict[str, float] = {}
    uh = model.hover_thrust_norm
    current: tuple[E.Effect, ...] = ()
    pred_id = simulate(model, id_data, current, window_s)
    pred_ho = simulate(model, ho_data, current, window_s)
    base_ctx, base_r = C.Context(id_data, pred_id, uh), residual(id_data, pred_id)
    while len(chosen) < max_effects:
        ctx_id, ctx_ho = C.Context(id_data, pred_id, uh), C.Context(ho_data, pred_ho, uh)
        r_id, r_ho = residual(id_data, pred_id), residual(ho_data, pred_ho)
        evs = []
        for cls in pool:
            if any(isinstance(e, cls) for e in current):
                continue
            if progress:
                progress(f"round {len(rounds) + 1}: fitting {cls.NAME}")
            rep = _replaced(cls, current)
            off_id = off_ho = None
            if rep is not None:
                off_id, off_ho = C.delta(current[rep], ctx_id), C.delta(current[rep], ctx_ho)
            fit = C.fit(cls, ctx_id, r_id, offset=off_id)
            ev = judge(fit, ctx_id, r_id, ctx_ho, r_ho, min_gain, off_id=off_id, off_ho=off_ho)
            if not ev.passed and not rounds:
                if not C.structural_problem(cls, ctx_id) and cls.TYPICAL.get(cls.MAIN):  # else: said why
                    detectable[cls.NAME] = C.smallest_detectable(cls, ctx_id, r_id, min_gain)
                why = fit.reason if not fit.identifiable else C.not_identifiable_reason(cls, ctx_id, r_id)
                if why:
                    not_ident[cls.NAME] = why
                    if fit.identifiable:
                        ev.why_not = f"{ev.why_not}; not identifiable from this flight: {why}"
            evs.append(ev)
        evs.sort(key=lambda e: -e.holdout_reduction)
        rounds.append(evs)
        passing = [e for e in evs if e.passed]
        if not passing:
            break
        noise = C.noise_sigma(r_id, ctx_id)
        best, conf = _choose(passing, ctx_id, noise)
        conf += _nested_alternatives(best, ctx_id, r_id, noise)
        if progress:
            progress(f"round {len(rounds)}: {best.name} leads; refining it by re-simulation")
        best.fit = refine(model, id_data, current, best.fit, window_s)
        # the linearised gain must survive a real re-simulation of the held-out flight
        rep = _replaced(type(best.fit.effect), current)
        kept = tuple(e for i, e in enumerate(current) if i != rep)
        trial = kept + (best.fit.effect,)
        new_ho = simulate(model, ho_data, trial, window_s)
        cols = [SIGNALS.index(x) for x in best.acted]
        real_gain = _gain((residual(ho_data, pred_ho)[pred_ho.valid] / SCALE)[:, cols],
                          (residual(ho_data, new_ho)[new_ho.valid] / SCALE)[:, cols])
        if real_gain < 0.5 * min_gain:
            best.passed = False
            best.why_not = f"re-simulated held-out gain only {real_gain:.1%} (linearised {best.holdout_gain:.1%})"
            break
        verified[best.name] = real_gain
        if conf:
            confounded[best.name] = conf
            ambiguous[best.name] = conf[0]["effect"]
        else:
            rival = next((e for e in evs if e is not best and e.passed), None)
            if rival is not None and rival.holdout_reduction >= AMBIGUOUS * best.holdout_reduction:
                ambiguous[best.name] = rival.name
        if rep is not None:
            gone = chosen.pop(rep)
            replaced[best.name] = gone.name
            verified.pop(gone.name, None)
        chosen.append(best)
        current = trial
        if len(chosen) > 1:  # refit all chosen together around the base model's prediction
            current = tuple(C.joint_refit(list(current), base_ctx, base_r, keep=REFINE))
            for ev, eff in zip(chosen, current):
                ev.fit.effect, ev.fit.params = eff, eff.params()
            if absorbed(current[-1], base_ctx):
                chosen.pop()
                verified.pop(best.name, None)
                ambiguous.pop(best.name, None)
                confounded.pop(best.name, None)
                best.passed = False
                best.why_not = "absorbed: refitting the effects already named together leaves it nothing to do"
                current = tuple(ev.fit.effect for ev in chosen)
                break
            new_ho = simulate(model, ho_data, current, window_s)
        pred_ho = new_ho
        pred_id = simulate(model, id_data, current, window_s)
    return Selection(chosen, rounds, not_ident, ambiguous, verified, confounded, replaced, detectable)

"""The discrepancy report: text, JSON and PNG plots (before/after residuals, residual vs regime)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from ground.discrepancy.residuals import regime_values
from ground.discrepancy.simulate import SIGNALS, UNITS, residual
from ground.discrepancy.workflow import Result, _plain
from models import effects as E


def summary(res: Result) -> dict[str, Any]:
    sel = res.selection
    named = []
    for ev in sel.named:
        e = ev.fit.effect
        named.append({**ev.to_dict(), "reading": e.READING, "main": e.MAIN,
                      "main_value": ev.fit.params[e.MAIN], "main_stderr": ev.fit.stderr.get(e.MAIN),
                      "unit": e.PARAMS[e.MAIN].unit,
                      "verified_holdout_gain": sel.verified_gain.get(ev.name),
                      "ambiguous_with": sel.ambiguous.get(ev.name),
                      "cannot_tell_from": sel.confounded.get(ev.name, []),
                      "replaces": sel.replaced.get(ev.name)})
    return _plain({
        "outcome": sel.outcome,
        "named": named,
        "not_identifiable": sel.not_identifiable,
        "smallest_detectable": {name: {"param": E.EFFECTS[name].MAIN, "value": v,
                                       "unit": E.EFFECTS[name].PARAMS[E.EFFECTS[name].MAIN].unit}
                                for name, v in sel.detectable.items()
                                if name not in {ev.name for ev in sel.named}},
        "suggestive": [ev.to_dict() for ev in sel.suggestive],
        "rounds": [[ev.to_dict() for ev in r] for r in sel.rounds],
        "holdout_rmse": {s: {"before": res.rmse_before[s], "after": res.rmse_after[s], "unit": u}
                         for s, u in zip(SIGNALS, UNITS)},
        "holdout_rmse_free_run": {s: {"before": res.free_before[s], "after": res.free_after[s]} for s in SIGNALS},
        "holdout_cut_all_signals": res.cut(),
        "holdout_cut_acted_signals": res.cut(res.acted_signals()),
        "acted_signals": list(res.acted_signals()),
        "localisation_before": res.loc_before.to_dict(),
        "localisation_after": res.loc_after.to_dict(),
        "settings": res.settings,
        "identification": {"source": res.id_data.meta.get("source"), "samples": len(res.id_data),
                           "ground_known": res.id_data.ground_known},
        "holdout": {"source": res.ho_data.meta.get("source"), "samples": len(res.ho_data)},
    })


def text(res: Result) -> str:
    s = summary(res)
    out = [f"Discrepancy: {s['outcome']}"]
    for n in s["named"]:
        err = n["main_stderr"]
        out.append(f"  {n['effect']}: {n['reading']}")
        out.append("    " + ", ".join(f"{k} = {v:.4g}" + (f" ± {n['stderr'][k]:.2g}" if k in n["stderr"] else "")
                                      for k, v in n["params"].items()))
        out.append(f"    held-out gain {n['holdout_gain']:.1%} (re-simulated {n['verified_holdout_gain']:.1%}), "
                   f"ΔBIC {n['delta_bic']:.0f}, folds helped {sum(g > 0 for g in n['fold_gains'])}/"
                   f"{len(n['fold_gains'])}" + (f"; main ± {err:.2g}" if err is not None else ""))
        for c in n["cannot_tell_from"]:
            out.append(f"    this flight cannot tell it from {c['effect']} (joint-fit correlation "
                       f"{c['correlation']:+.2f}); {c['effect']} fitted: "
                       + ", ".join(f"{k} = {v:.4g}" + (f" ± {c['stderr'][k]:.2g}" if k in c["stderr"] else "")
                                   for k, v in c["params"].items())
                       + (f", held-out gain {c['holdout_gain']:.1%}" if c["holdout_gain"] is not None else ""))
        if n["ambiguous_with"] and not n["cannot_tell_from"]:
            out.append(f"    caution: this flight barely tells it from {n['ambiguous_with']}")
        if n["replaces"]:
            out.append(f"    contains (and replaces) the {n['replaces']} named in an earlier round")
    if res.settings.get("base_retrimmed"):
        out.append(f"  base re-identified: {res.settings['base_retrimmed']}")
    if not s["named"]:
        out.append("  no candidate passed: held-out gain, blocked folds, ΔBIC and plausibility (see rounds)")
    if sel_suggestive := res.selection.suggestive:
        out.append("Suggestive, not significant (helped the held-out flight; evidence too weak to name):")
        out += [f"  {ev.name}: held-out {ev.holdout_gain:.1%}; {ev.why_not}" for ev in sel_suggestive]
    if s["not_identifiable"]:
        out.append("Not identifiable from this flight:")
        out += [f"  {k}: {v}" for k, v in s["not_identifiable"].items()]
    if s["smallest_detectable"]:  # what "not found" rules out depends on the vehicle: say the size
        out.append("Not found, so not this large (the smallest size this flight would have shown):")
        out += [f"  {k}: {d['param']} ≥ {d['value']:.3g} {d['unit']}" if d["value"] is not None else
                f"  {k}: no size in its plausible range would show" for k, d in s["smallest_detectable"].items()]
    out.append("Held-out RMSE            re-anchored windows: before  after    cut | free run: before  after")
    for sig, u in zip(SIGNALS, UNITS):
        b, a = res.rmse_before[sig], res.rmse_after[sig]
        out.append(f"  {sig:15s} [{u:5s}] {b:21.4g} {a:9.4g} {(1 - a / b) if b > 0 else 0:7.1%} |"
                   f" {res.free_before[sig]:15.4g} {res.free_after[sig]:9.4g}")
    out.append(f"  all signals (normalised) cut {s['holdout_cut_all_signals']:.1%}; "
               f"signals the effects act on cut {s['holdout_cut_acted_signals']:.1%}")
    out.append("Where the residual concentrated before (η² = share explained by the regime):")
    for sig, reg, eta in res.loc_before.top[:5]:
        out.append(f"  {sig:18s} vs {reg:12s} η² = {eta:.2f}")
    out.append("First round (fitted on the identification flight, judged on the held-out one):")
    for ev in res.selection.rounds[0] if res.selection.rounds else []:
        mark = "PASS" if ev.passed else "    "
        out.append(f"  {mark} {ev.name:15s} held-out {ev.holdout_gain:8.1%}  ΔBIC {ev.delta_bic:9.1f}  "
                   f"{ev.why_not[:110]}")
    return "\n".join(out)


def write(res: Result, out_dir: Path, plots: bool = True) -> dict[str, str]:
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = {"text": out_dir / "report.txt", "json": out_dir / "report.json"}
    paths["text"].write_text(text(res) + "\n")
    paths["json"].write_text(json.dumps(summary(res), indent=1, allow_nan=False, default=str))
    if plots:
        paths.update(write_plots(res, out_dir))
        paths.update(write_effect_plots(res, out_dir))
    return {k: str(v) for k, v in paths.items()}


def write_plots(res: Result, out_dir: Path) -> dict[str, Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    d = res.ho_data
    t = d.t_s
    rb, ra = residual(d, res.pred_before), residual(d, res.pred_after)
    vb, va = res.pred_before.valid, res.pred_after.valid
    fig, axes = plt.subplots(len(SIGNALS), 1, figsize=(10, 12), sharex=True)
    for j, (ax, sig, u) in enumerate(zip(axes, SIGNALS, UNITS)):
        ax.plot(t[vb], rb[vb, j], ".", ms=1.5, label="before", color="tab:red")
        ax.plot(t[va], ra[va, j], ".", ms=1.5, label="after", color="tab:blue")
        ax.set_ylabel(f"{sig}\n[{u}]", fontsize=8)
    axes[0].legend(loc="upper right", markerscale=6)
    axes[0].set_title("held-out residual (measured − model): before / after the named effects")
    axes[-1].set_xlabel("time [s]")
    fig.tight_layout()
    p1 = out_dir / "residuals_before_after.png"
    fig.savefig(p1, dpi=90)
    plt.close(fig)
    reg = regime_values(d)
    fig, axes = plt.subplots(len(SIGNALS), len(reg), figsize=(3 * len(reg), 12), sharex="col", squeeze=False)
    for c, (name, x) in enumerate(reg.items()):
        for j, sig in enumerate(SIGNALS):
            ax = axes[j, c]
            ax.plot(x[vb], rb[vb, j], ".", ms=1, color="tab:red", alpha=0.4)
            ax.plot(x[va], ra[va, j], ".", ms=1, color="tab:blue", alpha=0.4)
            if c == 0:
                ax.set_ylabel(sig, fontsize=8)
        axes[-1, c].set_xlabel(name)
    fig.suptitle("held-out residual vs regime (red before, blue after)")
    fig.tight_layout()
    p2 = out_dir / "residual_vs_regime.png"
    fig.savefig(p2, dpi=80)
    plt.close(fig)
    return {"plot_residuals": p1, "plot_regimes": p2}


# the regime each effect's signature is plotted against (residuals.regime_values names)
REGIME_OF = {"speed": "speed_m_s", "height": "height_m", "time": "time_s", "thrust": "thrust_norm",
             "heading": "speed_m_s", "dynamics": "time_s"}


def write_effect_plots(res: Result, out_dir: Path) -> dict[str, Path]:
    """One PNG per named effect: the held-out residual of the signals it acts on against the
    regime that explains it, before (red) and after (blue), with the binned RMS."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    d = res.ho_data
    reg = regime_values(d)
    rb, ra = residual(d, res.pred_before), residual(d, res.pred_after)
    vb, va = res.pred_before.valid, res.pred_after.valid
    out = {}
    for ev in res.selection.named:
        eff = ev.fit.effect
        name = REGIME_OF.get(eff.REVEALED_BY, "time_s")
        if name not in reg:
            name = "time_s"
        x = reg[name]
        sigs = [s for s in eff.ACTS_ON if s in SIGNALS]
        fig, axes = plt.subplots(len(sigs), 1, figsize=(7, 2.6 * len(sigs)), squeeze=False)
        for ax, sig in zip(axes[:, 0], sigs):
            j = SIGNALS.index(sig)
            for r, v, col, lab in ((rb, vb, "tab:red", "before"), (ra, va, "tab:blue", "after")):
                ax.plot(x[v], r[v, j], ".", ms=1.5, color=col, alpha=0.35)
                edges = np.unique(np.quantile(x[v], np.linspace(0, 1, 11)))
                if edges.size > 2:
                    k = np.clip(np.searchsorted(edges, x[v], side="right") - 1, 0, edges.size - 2)
                    rms = [np.sqrt(np.mean(r[v, j][k == b] ** 2)) if np.any(k == b) else np.nan
                           for b in range(edges.size - 1)]
                    ax.plot(0.5 * (edges[1:] + edges[:-1]), rms, "-o", color=col, ms=3, label=f"{lab}: binned RMS")
            ax.set_ylabel(f"{sig} [{UNITS[j]}]", fontsize=8)
            ax.legend(fontsize=7, loc="upper right")
        axes[-1, 0].set_xlabel(name)
        axes[0, 0].set_title(f"{eff.NAME}: held-out residual vs {name}, before / after", fontsize=9)
        fig.tight_layout()
        p = out_dir / f"effect_{eff.NAME}.png"
        fig.savefig(p, dpi=80)
        plt.close(fig)
        out[f"plot_{eff.NAME}"] = p
    return out

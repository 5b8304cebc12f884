"""PNG plots of validation errors vs time, one figure per variable (thesis figs 15-21)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ground.identify import UNIT

LABEL = {"roll": "roll [rad]", "pitch": "pitch [rad]", "yaw_rate": "yaw rate [rad/s]", "thrust": "thrust [N]",
         "ax": "ax [m/s²]", "ay": "ay [m/s²]", "az": "az [m/s²]"}


def error_plots(report, out_dir: str | Path) -> list[Path]:
    """One PNG per variable: model - measurement over time for every method, with RMSE."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for name, (t, y, preds) in report.traces.items():
        fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(9, 5.5), sharex=True)
        ax1.plot(t, y, color="k", lw=1.0, label="measured")
        for m, p in preds.items():
            e = p - y
            r = float(np.sqrt(np.nanmean(e * e)))
            ax1.plot(t, p, lw=0.8, label=m)
            ax2.plot(t, e, lw=0.8, label=f"{m} (RMSE {r:.3g})")
        ax1.set_ylabel(LABEL.get(name, name))
        ax1.legend(loc="upper right", fontsize=8)
        ax2.set_ylabel(f"error [{UNIT.get(name, 'm/s²')}]")
        ax2.set_xlabel("time [s]")
        ax2.axhline(0.0, color="k", lw=0.5)
        ax2.legend(loc="upper right", fontsize=8)
        fig.suptitle(f"{LABEL.get(name, name)}: model minus measurement ({report.source})", fontsize=9)
        fig.tight_layout()
        path = out / f"error_{name}.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        written.append(path)
    return written

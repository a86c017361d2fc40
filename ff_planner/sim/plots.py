"""Figure of closed-loop runs: the errors over time with and without tracking.

Three panels, one line per run: (a) the predicted miss, |grasp frame at the executing plan's
end - the true grasp feature at that instant| (what the arm would miss by if nothing changed
any more; it drops at each re-plan that takes effect), (b) the joint tracking error
max_j |q_ref - q|, (c) the estimate's errors (position, spin rate) of the first run.
The contact errors are in the legend.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from ff_planner.sim.closed_loop import SimResult

__all__ = ["plot_simulation"]


def _label(r: SimResult) -> str:
    mode = f"tracking {r.settings.tracking_rate_hz:g} Hz" if r.settings.tracking_rate_hz > 0 else "open loop"
    if r.contact is None:
        return f"{mode}: no plan ({r.failure})"
    c = r.contact
    return f"{mode}: contact {1000 * c.position_error_m:.1f} mm, {1000 * c.velocity_error_mps:.1f} mm/s, {c.axis_error_deg:.2f} deg"


def plot_simulation(results: Sequence[SimResult], path: str | Path, *, title: str | None = None) -> Path:
    """Draw ``results`` (e.g. the same seed with and without tracking) into ``path`` (PNG)."""
    fig, (a_miss, a_track, a_est) = plt.subplots(3, 1, figsize=(10, 11), sharex=True)
    for r in results:
        t = np.asarray(r.series["t"])
        (line,) = a_miss.semilogy(t, np.maximum(1e-4, np.asarray(r.series["predicted_miss_m"])) * 1000, label=_label(r))
        a_track.semilogy(t, np.maximum(1e-7, np.asarray(r.series["tracking_error_rad"])), color=line.get_color())
        for p in r.replans[1:]:
            if p.used:
                a_miss.axvline(p.t_join_s, color=line.get_color(), alpha=0.15, lw=0.8)
    a_miss.axhline(10.0, color="k", ls=":", lw=1, label="1 cm")
    a_miss.set_ylabel("predicted miss at contact [mm]")
    a_miss.legend(fontsize=8)
    a_miss.set_title(title or f"{results[0].scenario}, seed {results[0].seed}, noise {results[0].noise.name}")
    a_track.set_ylabel("joint tracking error [rad]")
    if results and results[0].estimates:
        e = results[0].estimates
        te = [x.t for x in e]
        a_est.plot(te, [1000 * x.position_m for x in e], label="position [mm]")
        a_est.plot(te, [100 * x.spin_rate_deg_s for x in e], label="spin rate [0.01 deg/s]")
        a_est.plot(te, [10 * x.attitude_deg for x in e], label="attitude [0.1 deg]")
        a_est.legend(fontsize=8)
    a_est.set_ylabel("estimate error")
    a_est.set_xlabel("t [s]")
    fig.tight_layout()
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out

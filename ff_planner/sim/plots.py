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

__all__ = ["plot_simulation", "plot_sweep"]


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


def plot_sweep(summary: dict, folder: str | Path) -> list[Path]:
    """The figures of a sweep (``ff_planner.sim.sweep``) into ``folder``:

    * ``errors.png``: the distributions (histograms, log-spaced bins) of the contact's
      position error [mm] and velocity error [mm/s] over the cases with a contact, with the
      capture bar (1 cm, 1 cm/s) and the median / 95th percentile;
    * ``success.png``: the captures over each drawn error magnitude of the first estimate
      (position [mm], attitude [deg], spin rate [deg/s], grasp point [mm]): the contact's
      position error of each case against it, captures and misses marked, and the capture
      rate per quartile of the magnitude.
    """
    out = Path(folder)
    rows = summary["table"]
    contact = [r for r in rows if r["grasp_error_m"] is not None]
    bar = summary["capture_bar"]
    title = (
        f"{Path(summary['scenario']).stem}: {summary['cases']} cases, seed {summary['seed']}, noise {summary['noise']['name']}, "
        f"success {100 * summary['success_rate']:.1f} %"
    )

    fig, axes = plt.subplots(1, 2, figsize=(12, 4.5))
    for ax, key, scale, unit, limit in (
        (axes[0], "grasp_error_m", 1000.0, "mm", bar["position_m"]),
        (axes[1], "grasp_velocity_error_mps", 1000.0, "mm/s", bar["velocity_mps"]),
    ):
        values = np.array([r[key] for r in contact], dtype=float) * scale
        if len(values):
            lo, hi = max(1e-3, values.min() / 1.5), max(values.max() * 1.5, limit * scale * 1.5)
            ax.hist(values, bins=np.geomspace(lo, hi, 30), color="tab:blue", alpha=0.8)
            ax.set_xscale("log")
            stats = summary[key]
            ax.axvline(stats["median"] * scale, color="k", ls="--", label=f"median {stats['median'] * scale:.2f} {unit}")
            ax.axvline(stats["p95"] * scale, color="k", ls=":", label=f"95 % {stats['p95'] * scale:.2f} {unit}")
        ax.axvline(limit * scale, color="tab:red", label=f"capture bar {limit * scale:g} {unit}")
        ax.set_xlabel(f"contact {'position' if key == 'grasp_error_m' else 'velocity'} error [{unit}]")
        ax.set_ylabel("cases")
        ax.legend(fontsize=8)
        ax.grid(True, which="both", alpha=0.3)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    p_err = out / "errors.png"
    fig.savefig(p_err, dpi=110)
    plt.close(fig)

    fig, axes = plt.subplots(1, 4, figsize=(16, 4.2), sharey=True)
    panels = (
        ("estimate_position_m", 1000.0, "first estimate's position error [mm]"),
        ("estimate_attitude_deg", 1.0, "first estimate's attitude error [deg]"),
        ("estimate_spin_rate_deg_s", 1.0, "first estimate's spin-rate error [deg/s]"),
        ("initial_grasp_point_m", 1000.0, "grasp point offset [mm]"),
    )
    err = np.array([r["grasp_error_m"] if r["grasp_error_m"] is not None else np.nan for r in rows], dtype=float) * 1000
    ok = np.array([r["captured"] for r in rows], dtype=bool)
    for ax, (key, scale, label) in zip(axes, panels, strict=True):
        x = np.array([r[key] for r in rows], dtype=float) * scale
        shown = np.where(np.isnan(err), np.nanmax(err) if np.any(~np.isnan(err)) else 1.0, err)
        ax.scatter(x[ok], shown[ok], s=12, color="tab:green", label="captured")
        ax.scatter(x[~ok], shown[~ok], s=16, color="tab:red", marker="x", label="missed or no plan")
        ax.set_yscale("log")
        ax.axhline(bar["position_m"] * 1000, color="tab:red", lw=0.8)
        ax.set_xlabel(label)
        if len(x) >= 4:
            edges = np.quantile(x, [0.0, 0.25, 0.5, 0.75, 1.0])
            twin = ax.twinx()
            centres, rates = [], []
            for lo, hi in zip(edges[:-1], edges[1:], strict=True):
                sel = (x >= lo) & (x <= hi)
                if sel.any():
                    centres.append(0.5 * (lo + hi))
                    rates.append(100.0 * ok[sel].mean())
            twin.plot(centres, rates, "o-", color="tab:purple", label="capture rate per quartile")
            twin.set_ylim(0, 105)
            if ax is axes[-1]:
                twin.set_ylabel("capture rate [%]")
            else:
                twin.set_yticklabels([])
        ax.grid(True, which="both", alpha=0.3)
    axes[0].set_ylabel("contact position error [mm]")
    axes[0].legend(fontsize=8, loc="upper left")
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    p_ok = out / "success.png"
    fig.savefig(p_ok, dpi=110)
    plt.close(fig)
    return [p_err, p_ok]

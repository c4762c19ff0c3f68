"""Figures of the chapter-6 experiments (dentical.runtime.experiments summaries)."""

from __future__ import annotations

import os

from dentical.plots._figure import pyplot, save_png

__all__ = ["plot_admittance", "plot_alignment", "plot_repetitive"]


def plot_admittance(doc: dict, path: str | os.PathLike) -> None:
    """Heat maps over M × B: tracking RMS (mm) and peak hand force (N); the best cell boxed."""
    import numpy as np

    plt = pyplot()
    grid = doc["grid"]
    masses = sorted({g["mass_kg"] for g in grid})
    dampings = sorted({g["damping_Ns_m"] for g in grid})
    rms = np.full((len(masses), len(dampings)), np.nan)
    force = np.full_like(rms, np.nan)
    stops = np.zeros_like(rms, dtype=bool)
    for g in grid:
        i, j = masses.index(g["mass_kg"]), dampings.index(g["damping_Ns_m"])
        rms[i, j] = np.nan if g["tracking_rms_mm"] is None else g["tracking_rms_mm"]
        force[i, j] = g["max_force_N"]
        stops[i, j] = g["safety_stops"] > 0
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.4))
    best = doc.get("best")
    for ax, data, title, unit, cmap in ((axes[0], rms, "tracking RMS", "mm", "viridis"),
                                         (axes[1], force, "peak hand force", "N", "magma")):
        im = ax.imshow(data, origin="lower", cmap=cmap, aspect="auto")
        ax.set_xticks(range(len(dampings)), [f"{b:g}" for b in dampings])
        ax.set_yticks(range(len(masses)), [f"{m:g}" for m in masses])
        ax.set_xlabel("damping B [N·s/m]")
        ax.set_ylabel("mass M [kg]")
        ax.set_title(f"{title} [{unit}]")
        fig.colorbar(im, ax=ax, label=unit)
        finite = data[np.isfinite(data)]
        mid = float(np.median(finite)) if finite.size else 0.0
        for i in range(len(masses)):
            for j in range(len(dampings)):
                v = data[i, j]
                text = "—" if not np.isfinite(v) else f"{v:.3g}"
                if stops[i, j]:
                    text += "\nstop"
                ax.text(j, i, text, ha="center", va="center", fontsize=8,
                        color="white" if np.isfinite(v) and v < mid else "black")
        if best is not None:
            i, j = masses.index(best["mass_kg"]), dampings.index(best["damping_Ns_m"])
            ax.add_patch(plt.Rectangle((j - 0.5, i - 0.5), 1, 1, fill=False, lw=2.5,
                                       ec="tab:red"))
    fig.suptitle(f"Admittance experiment: drag tracking, {doc['trials_per_cell']} run(s) of "
                 f"{doc['duration_s']:g} s per cell at {doc['rate_hz']:g} Hz (red: best)",
                 fontsize=10)
    fig.tight_layout()
    save_png(fig, path)


def _hist(ax, values, label: str, unit: str, color: str) -> None:
    v = [x for x in values if x is not None]
    if v:
        ax.hist(v, bins=min(20, max(5, len(v) // 2)), color=color, alpha=0.85, edgecolor="white")
    else:
        ax.text(0.5, 0.5, "no run", ha="center", va="center", transform=ax.transAxes)
    ax.set_xlabel(f"{label}" + (f" [{unit}]" if unit else ""))
    ax.set_ylabel("runs")
    ax.grid(alpha=0.3)


def plot_alignment(doc: dict, path: str | os.PathLike) -> None:
    """Histograms of alignment error, time to length and completeness; error vs drawn tilt."""
    plt = pyplot()
    runs = doc["runs"]
    fig, axes = plt.subplots(2, 2, figsize=(10, 7))
    _hist(axes[0, 0], [r["alignment_error_deg"] for r in runs], "final alignment error", "deg",
          "tab:blue")
    _hist(axes[0, 1], [r["time_to_length_s"] for r in runs], "time to working length", "s",
          "tab:green")
    _hist(axes[1, 0], [r["completeness"] for r in runs], "completeness (fraction of length)", "",
          "tab:purple")
    ax = axes[1, 1]
    for broke, marker, color, label in ((False, "o", "tab:blue", "intact"),
                                        (True, "x", "tab:red", "fractured")):
        pts = [(r["canal_tilt_deg"], r["alignment_error_deg"]) for r in runs
               if bool(r["fractured"]) == broke and r["canal_tilt_deg"] is not None
               and r["alignment_error_deg"] is not None]
        if pts:
            ax.scatter(*zip(*pts), marker=marker, color=color, label=label, s=22)
    lim = max([r["canal_tilt_deg"] or 0.0 for r in runs] + [1.0])
    ax.plot([0, lim], [0, lim], "k--", lw=0.8, label="no alignment (error = tilt)")
    ax.set_xlabel("canal tilt from the starting tool axis [deg]")
    ax.set_ylabel("final alignment error [deg]")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    fig.suptitle(f"Alignment experiment: {doc['trials']} drill runs, {doc['reached_length']} "
                 f"reached working length, {doc['fractures']} fracture(s)", fontsize=10)
    fig.tight_layout()
    save_png(fig, path)


def plot_repetitive(doc: dict, path: str | os.PathLike) -> None:
    """Outcome counts with and without auto-reverse, and the peak torques."""
    plt = pyplot()
    arms = (("with reverse", doc["with_reverse"], True), ("without reverse", doc["without_reverse"], False))
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    ax = axes[0]
    cats = (("fractured", "fractures", "tab:red"), ("reached length", "reached_length", "tab:green"),
            ("rotation alarm", "rotation_alarms", "tab:orange"))
    width = 0.25
    for k, (label, key, color) in enumerate(cats):
        xs = [i + (k - 1) * width for i in range(len(arms))]
        ys = [a[key] for _, a, _ in arms]
        bars = ax.bar(xs, ys, width, label=label, color=color)
        ax.bar_label(bars, fontsize=8)
    ax.set_xticks(range(len(arms)), [name for name, _, _ in arms])
    ax.set_ylabel("runs")
    ax.set_title(f"{doc['with_reverse']['trials']} canals, each drilled both ways")
    ax.legend(fontsize=8)
    ax.grid(axis="y", alpha=0.3)
    ax = axes[1]
    data = [[r["max_torque_Ncm"] for r in doc["runs"] if r["reverse"] == rev] for _, _, rev in arms]
    ax.boxplot(data)
    ax.set_xticks(range(1, len(arms) + 1), [name for name, _, _ in arms])
    ax.set_ylabel("peak file torque [N·cm]")
    ax.set_title("peak torque per run")
    ax.grid(axis="y", alpha=0.3)
    fig.suptitle("Repetitive experiment: auto-reverse against the bare motor", fontsize=10)
    fig.tight_layout()
    save_png(fig, path)

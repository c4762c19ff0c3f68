"""Figures of replayed rig data: a rotation trace with the guard's decisions.

docs/replay.md#rotation-traces shows one. The current is drawn on a log scale, so that the idle
current (tens of mA), the threshold (hundreds), the jams (a few A) and the artefacts (up to 10 A)
are all readable on one axis.
"""

from __future__ import annotations

import os

import numpy as np

from dentical.control.rotation import STATES
from dentical.plots._figure import pyplot, save_png
from dentical.runtime.replay_rotation import RotationReplay

__all__ = ["plot_rotation_replay"]

#: the log current axis starts here (mA), under the idle current's dips; lower currents (a
#: stopped motor reads a few mA) are drawn at it
AXIS_MIN_MA = 10.0


def plot_rotation_replay(result: RotationReplay, path: str | os.PathLike) -> None:
    """Draw the trace, its median, the threshold, the reversals and the ignored spikes.

    Parameters
    ----------
    result : RotationReplay
        From :func:`dentical.runtime.replay_rotation.replay_rotation`.
    path : str or PathLike
        PNG written atomically.
    """
    plt = pyplot()
    tr = result.trace
    t = tr.t
    raw = np.maximum(tr.current * 1e3, AXIS_MIN_MA)
    med = np.maximum(result.median * 1e3, AXIS_MIN_MA)
    thr = result.params.threshold * 1e3
    fig, (ax, ax_s) = plt.subplots(2, 1, sharex=True, figsize=(11, 6),
                                   gridspec_kw={"height_ratios": [3, 1]})
    ax.plot(t, raw, lw=0.5, color="0.6", label="current (raw)")
    ax.plot(t, med, lw=0.8, color="tab:blue", label="median of 3 (what the detector sees)")
    ax.axhline(thr, color="tab:red", ls="--", lw=1.0, label=f"threshold {thr:g} mA")
    rev = result.reversals
    if rev:
        ax.plot([e.t for e in rev], [e.peak * 1e3 for e in rev], "v", color="tab:red", ms=8,
                label=f"reversal ({len(rev)})")
        for e in rev:
            ax.annotate(f"{e.duration * 1e3:.0f} ms", (e.t, e.peak * 1e3), xytext=(0, 8),
                        textcoords="offset points", ha="center", fontsize=7, color="tab:red")
    k = np.flatnonzero(result.spike)
    if len(k):
        ax.plot(t[k], raw[k], "x", color="tab:orange", ms=7, mew=1.5,
                label=f"ignored spike ({len(k)})")
    names = result.state_names
    retract = np.flatnonzero(names == "RETRACT")
    if len(retract):
        ax.axvline(t[retract[0]], color="k", lw=1.0, ls=":", label="RETRACT (alarm)")
    ax.set_yscale("log")
    ax.set_ylim(AXIS_MIN_MA, max(raw.max(), thr) * 2.0)
    ax.set_ylabel("motor current [mA]")
    fig.suptitle(f"replay rotation: {tr.source} ({len(t)} samples at {tr.rate_hz:.4g} Hz) — "
                 f"{len(rev)} reversal(s), {result.spikes_ignored} spike(s) ignored, "
                 f"{result.retracts} retract(s)", fontsize=9)
    # above the axes, where it hides no spike
    ax.legend(loc="lower center", bbox_to_anchor=(0.5, 1.0), fontsize=7, ncol=6, frameon=False)
    ax.grid(True, which="both", alpha=0.25)

    ax_s.step(t, result.states, where="post", lw=0.8, color="tab:purple")
    ax_s.set_yticks(range(len(STATES)), STATES, fontsize=7)
    ax_s.set_ylim(-0.5, len(STATES) - 0.5)
    ax_s.set_xlabel("t [s]")
    ax_s.set_ylabel("state")
    ax_s.grid(True, alpha=0.25)
    fig.tight_layout()
    save_png(fig, path)

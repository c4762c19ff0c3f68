"""A ``dentical run`` log read back, summarised and drawn (docs/logs.md).

:func:`read_run_log` reads any log that ``dentical run --log`` writes (every tick, or one in
``--log-every``) through :func:`dentical.io.csvio.read_table`, and refuses a file that is not
one (a missing column, an unknown state, time going backwards) in one line naming the line
and the column. :func:`summarize` gives what a reader of the log wants first (reversals, the
stop, the peaks), and :func:`plot_run_log` draws it: stacked panels on one time axis

* the compensated tool-tip force (fx, fy, fz, \\|f\\|) with the supervisor's soft and hard
  limits, and the tip torque;
* drilling only: the depth along the start's tool axis against the target depth (the working
  length), and the motor current with the jam threshold and the reversals;
* the rotation state, the drill phase and the safety state as coloured bands, the stop marked.

Long logs (a 60 s run at 1 kHz is 60 000 rows) are drawn from per-pixel min/max envelopes
(:func:`envelope`): the drawing stays fast and a one-sample spike stays visible.

Units: SI inside (s, N, N·m, m, A); the figure speaks mm, N·mm and mA.
"""

from __future__ import annotations

import math
import os
import re
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from dentical.control.drilling import PHASES, DrillParams
from dentical.control.rotation import STATES, RotationParams
from dentical.control.supervisor import SafetyLimits
from dentical.errors import InputError
from dentical.io.csvio import read_table
from dentical.plots._figure import pyplot, save_png
from dentical.sim.canal import CanalParams

__all__ = [
    "LogSummary",
    "PHASE_VALUES",
    "ROTATION_VALUES",
    "RunLog",
    "TIP_WRENCH",
    "drawn_limits",
    "envelope",
    "plot_run_log",
    "read_run_log",
    "reversal_starts",
    "summarize",
]

#: the compensated tool-tip wrench columns of a run log (N, N·m)
TIP_WRENCH = ("fx_tip_N", "fy_tip_N", "fz_tip_N", "tx_tip_Nm", "ty_tip_Nm", "tz_tip_Nm")
#: what the loop writes in ``rotation``: the guard's states, ``STOPPED`` after a safe stop and
#: ``-`` where no guard runs (dragging)
ROTATION_VALUES = (*STATES, "STOPPED", "-")
#: what the loop writes in ``phase``: ``tare``, the drill's phases, ``-`` (dragging, stopped)
PHASE_VALUES = ("tare", *PHASES, "-")
_SAFETY_RE = re.compile(r"ok|stop:[a-z]+")
#: the drill's phases proper: a log with one of them is a drilling log
_DRILLING = frozenset(PHASES)
#: columns drawn per panel at most: about two per pixel of a 12-inch figure at 110 dpi
_BINS = 1500


@dataclass(frozen=True)
class RunLog:
    """The columns of a run log that :func:`plot_run_log` draws (SI).

    Attributes
    ----------
    source : str
        File name, for messages and the title.
    t : ndarray, shape (N,)
        Time (s), increasing.
    wrench : ndarray, shape (N, 6)
        Compensated wrench at the tool tip (N, N·m), TRF axes; NaN on ticks without a sample.
    depth : ndarray, shape (N,)
        Tip depth along the start's tool axis (m).
    current : ndarray, shape (N,)
        Motor current (A).
    rotation, phase, safety : ndarray of str, shape (N,)
        The rotation guard's state, the drill phase, and ``ok`` or ``stop:REASON``.
    lines : ndarray of int, shape (N,)
        1-based line of each row in the file.
    """

    source: str
    t: np.ndarray
    wrench: np.ndarray
    depth: np.ndarray
    current: np.ndarray
    rotation: np.ndarray
    phase: np.ndarray
    safety: np.ndarray
    lines: np.ndarray

    def __len__(self) -> int:
        return len(self.t)

    @property
    def mode(self) -> str:
        """``"drill"`` if any row is in a drill phase, else ``"drag"``."""
        return "drill" if not _DRILLING.isdisjoint(np.unique(self.phase).tolist()) else "drag"

    def window(self, t_from: float | None = None, t_to: float | None = None) -> RunLog:
        """The rows with ``t_from ≤ t ≤ t_to`` (s; None: the log's own start or end).

        Raises
        ------
        InputError
            An empty or reversed window, named with the log's time span.
        """
        if t_from is None and t_to is None:
            return self
        lo = -math.inf if t_from is None else float(t_from)
        hi = math.inf if t_to is None else float(t_to)
        span = f"the log runs from {self.t[0]:g} to {self.t[-1]:g} s"
        if not lo < hi:
            raise InputError(f"--from {lo:g} s is not before --to {hi:g} s")
        i = int(np.searchsorted(self.t, lo, side="left"))
        j = int(np.searchsorted(self.t, hi, side="right"))
        if j - i < 1:
            where = (f"after {lo:g} s" if t_to is None else f"before {hi:g} s"
                     if t_from is None else f"between {lo:g} and {hi:g} s")
            raise InputError(f"no rows {where} ({span})")
        cut = slice(i, j)
        return replace(self, **{k: getattr(self, k)[cut] for k in (
            "t", "wrench", "depth", "current", "rotation", "phase", "safety", "lines")})


def read_run_log(path: str | os.PathLike) -> RunLog:
    """Read a ``dentical run --log`` file.

    Parameters
    ----------
    path : str or path-like
        The log (``-``: standard input).

    Returns
    -------
    RunLog

    Raises
    ------
    InputError
        One line: a missing column, no rows, a cell that is not a number (line and column),
        a non-finite depth, an unknown state, or time that does not increase.
    """
    table = read_table(path, numbers=(*TIP_WRENCH, "depth_mm"),
                       text=("rotation", "phase", "safety"))
    name = table.source
    missing = [h for c, h in (("t", "t_s"), ("current", "current_mA")) if c not in table.columns]
    if missing:
        raise InputError(f"{name}: missing column(s) {', '.join(missing)} (not a "
                         "'dentical run --log' file?)")
    t = table.columns["t"]
    lines = table.lines
    depth = table.numbers["depth_mm"] * 1e-3
    bad = ~np.isfinite(depth)
    if bad.any():
        i = int(np.argmax(bad))
        raise InputError(f"{table.where(i)}, column depth_mm: {table.extra['depth_mm'][i]!r} "
                         "is not a finite number")
    back = np.flatnonzero(np.diff(t) <= 0.0)
    if len(back):
        i = int(back[0]) + 1
        raise InputError(f"{table.where(i)}, column t_s: time {t[i]:g} s does not increase "
                         f"(the row before is at {t[i - 1]:g} s)")
    states = {}
    for col, known in (("rotation", ROTATION_VALUES), ("phase", PHASE_VALUES),
                       ("safety", None)):
        kinds, codes = table.categories(col)  # a few states: checked once each
        wrong = [v for v in kinds
                 if (v not in known if known is not None else not _SAFETY_RE.fullmatch(v))]
        if wrong:
            i = int(np.argmax(codes == kinds.index(wrong[0])))
            expected = ", ".join(known) if known is not None else "ok or stop:REASON"
            raise InputError(f"{table.where(i)}, column {col}: unknown state {wrong[0]!r} "
                             f"(expected {expected})")
        states[col] = np.array(kinds, dtype=str)[codes]
    wrench = np.column_stack([table.numbers[h] for h in TIP_WRENCH])
    return RunLog(source=name, t=t, wrench=wrench, depth=depth, current=table.columns["current"],
                  lines=lines, **states)


def reversal_starts(rotation: np.ndarray) -> np.ndarray:
    """Indices of the rows where the guard enters ``REVERSE`` (a first row in it counts).

    Parameters
    ----------
    rotation : ndarray of str, shape (N,)

    Returns
    -------
    ndarray of int, shape (K,)
    """
    rev = rotation == "REVERSE"
    return np.flatnonzero(rev & ~np.concatenate(([False], rev[:-1])))


@dataclass(frozen=True)
class LogSummary:
    """What a log says at a glance (SI).

    Attributes
    ----------
    rows : int
    mode : str
        ``"drill"`` or ``"drag"`` (:attr:`RunLog.mode`).
    t_start, t_end, duration : float
        First and last time, and their difference (s).
    period : float
        Median time between rows (s): the control period times ``--log-every``.
    reversals : int
        Entries into ``REVERSE`` (a decimated log can miss a reversal shorter than its period).
    reversal_times : tuple of float
        When each began (s).
    retract : bool
        The guard reached ``RETRACT`` (three jams within its window).
    stop_reason : str or None
        The safety stop in the ``safety`` column (``"force"``, ``"sensor"``...), or None when
        the log ends without one (completed, the duration ran out, or a simulated fracture).
    stop_time : float or None
        When the stop was latched (s).
    max_force, max_torque : float
        Largest \\|f\\| (N) and \\|τ\\| (N·m) at the tool tip; NaN if no row has a sample.
    max_depth : float
        Deepest tip (m along the start's tool axis).
    max_current : float
        Largest motor current (A).
    """

    rows: int
    mode: str
    t_start: float
    t_end: float
    duration: float
    period: float
    reversals: int
    reversal_times: tuple[float, ...]
    retract: bool
    stop_reason: str | None
    stop_time: float | None
    max_force: float
    max_torque: float
    max_depth: float
    max_current: float


def _nanmax(a: np.ndarray) -> float:
    return float(np.nanmax(a)) if np.isfinite(a).any() else math.nan


def summarize(log: RunLog) -> LogSummary:
    """The summary of a log (or of a :meth:`RunLog.window` of it)."""
    starts = reversal_starts(log.rotation)
    stopped = np.flatnonzero(log.safety != "ok")
    stop = int(stopped[0]) if len(stopped) else None
    t = log.t
    return LogSummary(
        rows=len(log), mode=log.mode, t_start=float(t[0]), t_end=float(t[-1]),
        duration=float(t[-1] - t[0]),
        period=float(np.median(np.diff(t))) if len(t) > 1 else math.nan,
        reversals=len(starts), reversal_times=tuple(t[starts].tolist()),
        retract=bool(np.any(log.rotation == "RETRACT")),
        stop_reason=None if stop is None else str(log.safety[stop]).removeprefix("stop:"),
        stop_time=None if stop is None else float(t[stop]),
        max_force=_nanmax(np.linalg.norm(log.wrench[:, :3], axis=1)),
        max_torque=_nanmax(np.linalg.norm(log.wrench[:, 3:], axis=1)),
        max_depth=float(np.max(log.depth)), max_current=float(np.max(log.current)),
    )


def envelope(t: np.ndarray, y: np.ndarray, bins: int = _BINS) -> tuple[np.ndarray, np.ndarray]:
    """Decimate a trace for drawing, keeping each bin's minimum and maximum.

    Parameters
    ----------
    t, y : ndarray, shape (N,)
        Times and values (any units); NaN in ``y`` is skipped within a bin and kept where a
        whole bin is NaN (a gap stays a gap).
    bins : int
        Bins over the rows (about the pixel columns of the panel).

    Returns
    -------
    tx, ty : ndarray, shape (2·bins,), or the input when N ≤ 2·bins
        Per bin, its minimum then its maximum, both at the bin's middle time: a line through
        them covers every value of the bin, so a one-sample spike is drawn at full height.
    """
    n = len(t)
    if n <= 2 * bins:
        return t, y
    starts = np.linspace(0, n, bins + 1).astype(np.intp)[:-1]
    ends = np.concatenate((starts[1:], [n]))
    lo = np.fmin.reduceat(y, starts)  # fmin/fmax: NaN only where the whole bin is NaN
    hi = np.fmax.reduceat(y, starts)
    mid = t[(starts + ends - 1) // 2]
    return np.repeat(mid, 2), np.column_stack((lo, hi)).ravel()


# -- drawing ---------------------------------------------------------------------------------

_ROTATION_COLOURS = {"IDLE": "#d9d9d9", "START": "#9ecae1", "CUT": "#4daf4a",
                     "REVERSE": "#e41a1c", "RESUME": "#ff7f00", "RETRACT": "#984ea3",
                     "STOPPED": "#404040", "-": "#f2f2f2"}
_PHASE_COLOURS = {"tare": "#d9d9d9", "advance": "#1f78b4", "retract": "#a6cee3",
                  "pull_back": "#ff7f00", "done": "#33a02c", "withdraw": "#b15928",
                  "withdrawn": "#ffff99", "-": "#f2f2f2"}


def _runs(t: np.ndarray, values: np.ndarray, period: float):
    """(value, start time, duration) of each run of equal values; the last lasts one period."""
    change = np.flatnonzero(values[1:] != values[:-1]) + 1
    first = np.concatenate(([0], change))
    t_end = np.concatenate((t[change], [t[-1] + period]))
    return values[first], t[first], t_end - t[first]


def _strip(ax, t, values, period, colours, label):
    vals, t0, width = _runs(t, values, period)
    for v in dict.fromkeys(vals.tolist()):
        k = vals == v
        ax.broken_barh(list(zip(t0[k].tolist(), width[k].tolist())), (0, 1),
                       facecolors=colours(v), label="none" if v == "-" else v,
                       edgecolor="none")
    ax.set_yticks([0.5], [label])
    ax.set_ylim(0, 1)
    ax.tick_params(axis="y", length=0)
    ax.legend(loc="center left", bbox_to_anchor=(1.005, 0.5), fontsize=7, ncol=3,
              frameon=False, handlelength=1.0, columnspacing=0.8)


def _trace(ax, t, y, **kw):
    tx, ty = envelope(t, y)
    return ax.plot(tx, ty, **kw)


def plot_run_log(
    log: RunLog,
    path: str | os.PathLike,
    *,
    title: str | None = None,
    limits: SafetyLimits | None = None,
    threshold: float | None = None,
    target_depth: float | None = None,
) -> None:
    """Draw a run log and write it as a PNG, atomically.

    Parameters
    ----------
    log : RunLog
        The rows to draw (a :meth:`RunLog.window` for part of a run).
    path : str or path-like
        The PNG.
    title : str, optional
        Default: the log's file name, mode, length and stop.
    limits : SafetyLimits, optional
        The supervisor's force and torque limits drawn (N, N·m); default its defaults
        (3 N soft, 5 N hard, 0.5 N·m).
    threshold : float, optional
        The jam current drawn (A); default :class:`RotationParams`' 0.400 A.
    target_depth : float, optional
        The drill's target depth along the start's tool axis (m); default
        :class:`DrillParams`' 18 mm (the canal entrance 3 mm below plus a 15 mm working
        length).
    """
    limits = limits or SafetyLimits()
    threshold = RotationParams().threshold if threshold is None else threshold
    target_depth = DrillParams().target_depth if target_depth is None else target_depth
    s = summarize(log)
    drilling = s.mode == "drill"
    t = log.t
    period = s.period if math.isfinite(s.period) else 1e-3
    plt = pyplot()

    heights = [3.0, 2.0] + ([2.2, 2.6] if drilling else []) + [0.6, 0.6, 0.6]
    fig, axes = plt.subplots(len(heights), 1, sharex=True, figsize=(12.5, 2.0 + sum(heights)),
                             gridspec_kw={"height_ratios": heights, "hspace": 0.12})
    it = iter(axes)

    ax = next(it)
    f = log.wrench[:, :3]
    for j, (name, colour) in enumerate(zip(("fx", "fy", "fz"), ("C0", "C1", "C2"))):
        _trace(ax, t, f[:, j], lw=0.7, color=colour, label=name)
    _trace(ax, t, np.linalg.norm(f, axis=1), lw=1.1, color="k", label="|f|")
    ax.axhline(limits.force_soft, color="orange", ls="--", lw=1,
               label=f"soft limit {limits.force_soft:g} N (drill: no deeper)")
    ax.axhline(limits.force_hard, color="red", ls="--", lw=1,
               label=f"hard limit {limits.force_hard:g} N (stop)")
    ax.set_ylabel("tip force [N]")
    ax.legend(loc="center left", bbox_to_anchor=(1.005, 0.5), fontsize=8, frameon=False)

    ax = next(it)
    tau = log.wrench[:, 3:] * 1e3  # N·m → N·mm
    for j, (name, colour) in enumerate(zip(("tx", "ty", "tz"), ("C0", "C1", "C2"))):
        _trace(ax, t, tau[:, j], lw=0.7, color=colour, label=name)
    hard = limits.torque_hard * 1e3
    peak = s.max_torque * 1e3 if math.isfinite(s.max_torque) else 0.0
    if peak > 0.3 * hard:
        ax.axhline(hard, color="red", ls="--", lw=1, label=f"hard limit {hard:g} N·mm")
        ax.axhline(-hard, color="red", ls="--", lw=1)
    else:  # the limit would flatten the trace: name it instead
        ax.plot([], [], color="red", ls="--", lw=1, label=f"hard limit {hard:g} N·mm (off scale)")
    ax.set_ylabel("tip torque [N·mm]")
    ax.legend(loc="center left", bbox_to_anchor=(1.005, 0.5), fontsize=8, frameon=False)

    if drilling:
        ax = next(it)
        _trace(ax, t, log.depth * 1e3, lw=1.0, color="C0", label="depth")
        ax.axhline(target_depth * 1e3, color="C2", ls="--", lw=1,
                   label=f"working length (target {target_depth * 1e3:g} mm)")
        entrance = CanalParams().entrance_distance * 1e3
        ax.axhline(entrance, color="0.5", ls=":", lw=1,
                   label=f"canal entrance (sim. {entrance:g} mm)")
        ax.set_ylabel("depth [mm]")
        ax.invert_yaxis()  # deeper is down, as in the canal
        ax.legend(loc="center left", bbox_to_anchor=(1.005, 0.5), fontsize=8, frameon=False)

        ax = next(it)
        mA = log.current * 1e3
        _trace(ax, t, mA, lw=0.6, color="C4", label="current")
        ax.axhline(threshold * 1e3, color="red", ls="--", lw=1,
                   label=f"jam threshold {threshold * 1e3:g} mA")
        starts = reversal_starts(log.rotation)
        if len(starts):
            ax.plot(t[starts], np.full(len(starts), threshold * 1e3), "v", color="red", ms=7,
                    label=f"reversal ({len(starts)})")
        retract = np.flatnonzero(log.rotation == "RETRACT")
        if len(retract):
            ax.plot(t[retract[:1]], [threshold * 1e3], "X", color="#984ea3", ms=9,
                    label="RETRACT (alarm)")
        # symlog: idle tens of mA, the threshold and 10 A artefact spikes all readable
        ax.set_yscale("symlog", linthresh=100.0, linscale=0.8)
        ax.set_ylim(bottom=0.0)  # below zero is the current sensor's noise alone
        ax.set_ylabel("current [mA]")
        ax.legend(loc="center left", bbox_to_anchor=(1.005, 0.5), fontsize=8, frameon=False)

    _strip(next(it), t, log.rotation, period, _ROTATION_COLOURS.__getitem__, "rotation")
    _strip(next(it), t, log.phase, period, _PHASE_COLOURS.__getitem__, "phase")
    ax = next(it)
    _strip(ax, t, log.safety, period,
           lambda v: "#4daf4a" if v == "ok" else "#e41a1c", "safety")
    ax.set_xlabel("time [s]")
    ax.set_xlim(t[0], t[-1] + period)

    if s.stop_time is not None:
        for a in axes:
            a.axvline(s.stop_time, color="red", lw=1.2, alpha=0.8)
        axes[0].annotate(f"stop: {s.stop_reason} at {s.stop_time:.3f} s",
                         xy=(s.stop_time, 1.0), xycoords=("data", "axes fraction"),
                         xytext=(-4, -4), textcoords="offset points", ha="right", va="top",
                         color="red", fontsize=9, fontweight="bold")
    for a in axes[:-3]:
        a.grid(alpha=0.3, lw=0.5)

    if title is None:
        stop = f"stop: {s.stop_reason}" if s.stop_reason else "no safety stop"
        title = (f"{Path(log.source).name}: {s.mode}, {s.rows} rows over {s.duration:.2f} s, "
                 f"{s.reversals} reversal(s), {stop}")
    fig.suptitle(title, x=0.02, ha="left", fontsize=11)
    fig.subplots_adjust(left=0.07, right=0.80, top=0.95, bottom=0.05)
    save_png(fig, path)


def drawn_limits(threshold_mA: float = 400.0,
                 force_limit: float | None = None) -> tuple[SafetyLimits, float]:
    """The limits a run with these ``dentical run`` options used, to draw them.

    The log does not record them; this applies ``run``'s own validation and soft-limit rule
    (:func:`dentical.runtime.config.run_config`) rather than a copy of it.

    Parameters
    ----------
    threshold_mA : float
        ``--threshold-mA`` (mA).
    force_limit : float, optional
        ``--force-limit`` (N); None: the supervisor's defaults.

    Returns
    -------
    limits : SafetyLimits
    threshold : float
        The jam current (A).

    Raises
    ------
    InputError
        An option out of range, named as ``run`` names it.
    """
    from dentical.runtime.config import run_config

    cfg = run_config(mode="drag", duration=1.0, rate=1000.0, seed=0, profile=None,
                     threshold_mA=threshold_mA, force_limit=force_limit)
    return cfg.limits, cfg.rotation.threshold

"""Calibration inputs from files: a TCP solved from a recording, a tip from any source.

A tip (the tool-centre point in the flange frame) can come from a pose or joints CSV (solved as
:func:`solve_tcp_file` does), a saved TCP result (JSON with ``tcp`` in mm and, optionally,
``cov_tcp`` in mm² or ``sigma_tcp`` in mm), a ``[tcp.NAME]`` entry of the calibration profile, or
three numbers ``x,y,z`` in mm. Everything comes back in SI.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from dentical.calibration.tcp import TcpResult, solve_tcp
from dentical.errors import Advice, GeometryError, InputError
from dentical.io.csvio import Table, read_table
from dentical.io.profile import Profile
from dentical.kinematics.model_files import load_robot_model
from dentical.kinematics.poses import T_base_flange_from_table

__all__ = ["Tip", "load_tip", "solve_tcp_file"]


def solve_tcp_file(source: str, *, robust: bool = False, force: bool = False,
                   threshold: float | None = None,
                   robot_model: str | None = None,
                   notes: list[str] | None = None) -> tuple[Table, TcpResult]:
    """Read a pose or joints CSV and solve its TCP.

    Parameters
    ----------
    source : str
        CSV path, or ``"-"`` for standard input.
    robust, force : bool
        As :func:`dentical.calibration.tcp.solve_tcp`.
    threshold : float, optional
        Fixed outlier distance (m).
    robot_model : str, optional
        Robot model file for joint columns (default the Meca500 R3).
    notes : list of str, optional
        Collects a note when the file has both pose and joint columns.

    Returns
    -------
    (Table, TcpResult)

    Raises
    ------
    GeometryError
        Prefixed with the file name, with a hint when the angles look like radians.
    """
    table = read_table(source, one_of=("pose", "joints"))
    robot = load_robot_model(robot_model) if table.has("joints") or robot_model else None
    T = T_base_flange_from_table(table, robot, notes)
    try:
        res = solve_tcp(T, robust=robust, force=force, threshold=threshold,
                        where=[f"line {int(n)}" for n in table.lines])
    except GeometryError as exc:
        raise GeometryError(f"{table.source}: {exc}{_radians_hint(table, str(exc))}",
                            remedy=exc.remedy) from None
    return table, res


def _radians_hint(table: Table, message: str) -> str:
    """A hint when a spread refusal is probably radians read as degrees (all angles ≤ π)."""
    if "orientation spread" not in message or not table.has("pose"):
        return ""
    if any(table.units.get(c) != "deg" for c in ("alpha", "beta", "gamma")):
        return ""
    if float(np.max(np.abs(np.degrees(table.poses()[:, 3:])))) > math.pi + 1e-9:
        return ""
    return ("; every angle is within ±3.15: if they are radians, name the columns "
            "alpha_rad,beta_rad,gamma_rad")


@dataclass(frozen=True)
class Tip:
    """A tool tip and what is known of its uncertainty.

    Attributes
    ----------
    tip : ndarray, shape (3,)
        In the flange frame (m).
    cov : ndarray, shape (3, 3) or None
        Covariance (m²); None when unknown (plain numbers).
    label : str
        Where it came from, for messages and the profile.
    warnings : list of str
    """

    tip: np.ndarray
    cov: np.ndarray | None
    label: str
    warnings: tuple[str, ...] = ()


def load_tip(src: str, what: str, profile: Profile | None = None, *,
             robot_model: str | None = None, robust: bool = False) -> Tip:
    """One tip from any accepted source (see the module docstring).

    Parameters
    ----------
    src : str
        A file name, ``x,y,z`` in mm, or a profile TCP entry name.
    what : str
        What the caller calls this input, for messages (``"--long"``, ``"long tip"``).
    profile : Profile, optional
        Where TCP entry names are looked up.
    """
    p = Path(src)
    if src != "-" and p.is_file():
        text = p.read_text(encoding="utf-8-sig", errors="replace")
        if p.suffix.lower() == ".json" or text.lstrip().startswith("{"):
            return _tip_from_json(src, text)
        notes: list[str] = []
        table, res = solve_tcp_file(src, robust=robust, robot_model=robot_model, notes=notes)
        return Tip(res.tcp, res.cov_tcp, src,
                   (*notes, *(Advice.where(src, w) for w in res.warnings)))
    if p.is_dir():
        raise InputError(f"{what} {src!r}: is a directory, expected a file, x,y,z or an entry name")
    if any(ch.isdigit() for ch in src) and ("," in src or ";" in src):
        return Tip(_numbers(src.replace(";", ","), what) * 1e-3, None, src)
    if profile is not None and src in profile.tcp:
        entry = profile.tcp[src]
        return Tip(entry.tcp, entry.cov_tcp, f"{profile.path}: tcp.{src}")
    hint = f" and no [tcp.{src}] in {profile.path}" if profile is not None else ""
    raise InputError(f"{what} {src!r}: no such file, not x,y,z in mm{hint}")


def _numbers(text: str, what: str) -> np.ndarray:
    parts = [s.strip() for s in text.split(",")]
    if len(parts) != 3:
        raise InputError(f"{what}: expected 3 comma-separated numbers (mm), got {len(parts)} "
                         f"({text!r})")
    try:
        v = np.array([float(s) for s in parts])
    except ValueError:
        raise InputError(f"{what}: {text!r} is not three numbers") from None
    if not np.all(np.isfinite(v)):
        raise InputError(f"{what}: {text!r}: values must be finite")
    return v


def _tip_from_json(src: str, text: str) -> Tip:
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as exc:
        raise InputError(f"{src}: not valid JSON (line {exc.lineno}: {exc.msg})") from None
    if not isinstance(doc, dict) or "tcp" not in doc:
        raise InputError(f"{src}: no 'tcp' key: expected a saved TCP result (JSON)")
    tip = _three(doc["tcp"], f"{src}: tcp")
    cov = None
    if doc.get("cov_tcp") is not None:
        cov = _covariance_mm2(doc["cov_tcp"], f"{src}: cov_tcp")
    elif doc.get("sigma_tcp") is not None:
        # per-axis 1σ only; the profile and cov_tcp keep the full covariance
        sig = _three(doc["sigma_tcp"], f"{src}: sigma_tcp")
        if np.any(sig < 0):
            raise InputError(f"{src}: sigma_tcp must not be negative, got {sig.tolist()}")
        cov = np.diag(sig**2) * 1e-6
    return Tip(tip * 1e-3, cov, src)


def _covariance_mm2(value, what: str) -> np.ndarray:
    """A 3×3 tip covariance given in mm², checked, returned in m²."""
    try:
        c = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        c = np.full(1, np.nan)
    if c.shape != (3, 3) or not np.all(np.isfinite(c)):
        raise InputError(f"{what} must be a 3×3 list")
    scale = max(float(np.abs(c).max()), 1e-300)
    if not np.allclose(c, c.T, rtol=0, atol=1e-9 * scale) or (
        np.linalg.eigvalsh(c)[0] < -1e-9 * scale
    ):
        raise InputError(f"{what} is not a covariance (symmetric, no negative eigenvalue); "
                         "solve the TCP again")
    return 0.5 * (c + c.T) * 1e-6


def _three(v, what: str) -> np.ndarray:
    try:
        a = np.asarray(v, dtype=float).reshape(3)
    except (TypeError, ValueError):
        raise InputError(f"{what}: expected 3 numbers, got {v!r}") from None
    if not np.all(np.isfinite(a)):
        raise InputError(f"{what}: values must be finite, got {v!r}")
    return a

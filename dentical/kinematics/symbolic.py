"""Symbolic forward kinematics and Jacobians (sympy), printing, and generated numpy code.

From a modified-DH table this derives, with q1..qn the robot's own joint angles (the offsets
folded in, so ``cos(q2 − π/2)`` appears as ``sin(q2)``):

* ``T`` = T₀ₙ, the flange in the base frame (lengths in **mm**);
* ``Jg0``: flange-origin velocity and angular velocity in the base frame (thesis Jg0);
* ``Jg6``: both in the flange frame, ``diag(Rᵀ, Rᵀ)·Jg0`` (thesis Jg6, eq 3.11 corrected).

Jg0's linear columns are ``z_i × (p_n − p_i) = ∂p_n/∂q_i`` and its angular columns the joint
axes z_i; Jg6 is derived directly in the flange frame from the tail transforms ``T_{i,n}``
(``[R_{i,n}ᵀ(e_z × p_{i,n}); R_{i,n}ᵀ e_z]``), which keeps its entries short. This replaces
the thesis's Appendix 8 (see docs/kinematics.md for its errata).

The result is turned into vectorised numpy source (``fk_jacobians(q)`` in SI) that is
cached, keyed by a hash of the DH table, under ``$XDG_CACHE_HOME/dentical`` (or
``~/.cache/dentical``); the Meca500 R3's module ships in ``dentical/kinematics/_generated``.
"""

from __future__ import annotations

import hashlib
import json
import os
import time
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType

import numpy as np

from dentical.errors import InputError
from dentical.io.units import DEG, MM
from dentical.kinematics.robot import SerialRobot

#: bump when the derivation or the generated code changes, to invalidate caches
GENERATOR_VERSION = 2
GENERATED_DIR = Path(__file__).parent / "_generated"
SHIPPED = {"meca500_r3": GENERATED_DIR / "meca500_r3.py"}


# --- the DH table, exactly --------------------------------------------------------------------


def _snap(v: float) -> float:
    """``v`` rounded to 9 decimals if that only removes unit-conversion noise, else ``v``.

    ``-90°`` comes back from radians as ``-89.99999999999999``: snapping it keeps the printed
    entries exact (``-90``). A value that is not round (``alpha_rad = 0.5`` is
    28.64788975654116°) is kept to the last bit: rounding it to 1e-9 would move the symbolic
    arm away from the numeric one by more than the check's 1e-9 mm tolerance.
    """
    r = round(v, 9)
    return (r if abs(r - v) <= 1e-14 * max(1.0, abs(v)) else v) + 0.0


def dh_table_mm_deg(robot: SerialRobot) -> list[list[float]]:
    """The DH rows ``[α_{i-1} deg, a_{i-1} mm, d_i mm, offset_i deg]`` (see :func:`_snap`)."""
    if robot.dh is None:
        raise InputError(
            f"{robot.source}: the symbolic derivation needs a DH table (.toml), not a URDF"
        )
    scale = np.array([DEG, MM, MM, DEG])
    return [[_snap(float(v)) for v in row] for row in np.asarray(robot.dh) / scale]


def dh_hash(robot: SerialRobot) -> str:
    """A short hash of the DH table and the generator version (the cache key)."""
    text = json.dumps({"v": GENERATOR_VERSION, "dh": dh_table_mm_deg(robot)})
    return hashlib.sha256(text.encode()).hexdigest()[:16]


# --- derivation -------------------------------------------------------------------------------


@dataclass
class SymbolicKinematics:
    """The symbolic result.

    Attributes
    ----------
    q : tuple of sympy.Symbol
        q1..qn (rad), the robot's joint angles.
    T : sympy.Matrix, shape (4, 4)
        Flange in base; translation in mm.
    Jg0, Jg6 : sympy.Matrix, shape (6, n)
        Linear rows in mm/rad, angular rows in rad/rad.
    seconds : float
        Time the derivation took (0 when loaded from a cache).
    name, key : str
        Robot name and :func:`dh_hash`.
    """

    q: tuple
    T: object
    Jg0: object
    Jg6: object
    seconds: float
    name: str
    key: str

    def entries(self) -> list[tuple[str, int, int, object]]:
        """``(matrix name, row, column (1-based), expression)`` for T (rows 1–3), Jg0, Jg6."""
        out = []
        for name, M, rows in (("T06", self.T, 3), ("Jg0", self.Jg0, 6), ("Jg6", self.Jg6, 6)):
            for i in range(rows):
                for j in range(M.shape[1]):
                    out.append((name, i + 1, j + 1, M[i, j]))
        return out


def _exact(value: float, angle: bool):
    """An exact sympy number: degrees → a rational multiple of π, mm → a rational.

    ``value`` comes from :func:`dh_table_mm_deg`; its shortest repr is the decimal taken.
    """
    import sympy as sp

    r = sp.Rational(repr(value))
    return r * sp.pi / 180 if angle else r


def _parallel_groups(dh: list[list[float]], q) -> dict:
    """``{q_i + q_{i+1} (+ …): fresh symbol}`` for runs of consecutive parallel joint axes.

    Parallel axes (α = 0 between them) make their angles appear only as sums; treating a sum
    as one symbol keeps ``sin(q2 + q3)`` intact when other sums are expanded.
    """
    import sympy as sp

    groups = {}
    i = 0
    n = len(dh)
    while i < n:
        j = i
        while j + 1 < n and dh[j + 1][0] == 0.0:
            j += 1
        if j > i:
            for k in range(i + 1, j + 1):
                total = sum(q[i : k + 1])
                groups[total] = sp.Symbol("q" + "".join(str(m + 1) for m in range(i, k + 1)),
                                          real=True)
        i = j + 1
    return groups


def _simp(e):
    import sympy as sp

    return sp.factor_terms(sp.trigsimp(sp.expand(e)))


def _tidy(e, groups: dict):
    """Expand trig functions of sums (other than parallel-axis groups) into products.

    trigsimp sometimes prefers product-to-sum forms like ``cos(q4 − q5 + q6)/2``: correct
    but unreadable next to a textbook derivation. Those are expanded and collected.
    """
    import sympy as sp

    back = {v: k for k, v in groups.items()}
    g = e.subs({k: v for k, v in sorted(groups.items(), key=lambda kv: -len(kv[0].args))})
    trig = [f for f in g.atoms(sp.sin, sp.cos) if isinstance(f.args[0], sp.Add)]
    if not trig:
        return e
    x = sp.factor_terms(sp.expand(sp.expand_trig(g)))
    return x.subs(back)


def derive_symbolic(robot: SerialRobot) -> SymbolicKinematics:
    """Derive T₀ₙ, Jg0 and Jg6 of a DH robot with sympy (≈ 10 s for a 6R arm)."""
    import sympy as sp

    t0 = time.perf_counter()
    dh = dh_table_mm_deg(robot)
    n = len(dh)
    q = sp.symbols(f"q1:{n + 1}", real=True)
    links = []
    for i, (al, a, d, off) in enumerate(dh):
        alpha = _exact(al, True)
        ca, sa = sp.cos(alpha), sp.sin(alpha)
        a_, d_ = _exact(a, False), _exact(d, False)
        th = q[i] + _exact(off, True)
        ct, st = sp.cos(th), sp.sin(th)
        links.append(sp.Matrix([
            [ct, -st, 0, a_],
            [st * ca, ct * ca, -sa, -sa * d_],
            [st * sa, ct * sa, ca, ca * d_],
            [0, 0, 0, 1],
        ]))
    frames, T = [], sp.eye(4)
    for L in links:
        T = (T * L).applyfunc(_simp)
        frames.append(T)
    # Jg0: for a revolute joint z_i × (p_n − p_i) = ∂p_n/∂q_i, and differentiating the already
    # simplified p_n needs no further trigsimp (the slow step); the angular columns are z_i
    lin = T[:3, 3].jacobian(q).applyfunc(sp.factor_terms)
    Jg0 = sp.Matrix.vstack(lin, sp.Matrix.hstack(*[frames[i][:3, 2] for i in range(n)]))
    # Jg6 in the flange frame from the tails T_{i → n} (joint i's frame to the flange):
    # column i = [R_{i,n}ᵀ (e_z × p_{i,n}); R_{i,n}ᵀ e_z], the latter being row 3 of R_{i,n}
    tails, Tt = [None] * n, sp.eye(4)
    for i in range(n - 1, -1, -1):
        tails[i] = Tt
        if i > 0:  # T_{0 → n} itself is not needed
            Tt = (links[i] * Tt).applyfunc(_simp)
    cols = []
    for i in range(n):
        R, p = tails[i][:3, :3], tails[i][:3, 3]
        v = (R[1, :] * p[0] - R[0, :] * p[1]).T  # R_{i,n}ᵀ·(−p_y, p_x, 0)
        cols.append(sp.Matrix.vstack(v.applyfunc(_simp), R[2, :].T))
    Jg6 = sp.Matrix.hstack(*cols)
    groups = _parallel_groups(dh, q)
    T, Jg0, Jg6 = (M.applyfunc(lambda e: _tidy(e, groups)) for M in (T, Jg0, Jg6))
    return SymbolicKinematics(q, T, Jg0, Jg6, time.perf_counter() - t0, robot.name, dh_hash(robot))


# --- printing ---------------------------------------------------------------------------------


def format_entries(sym: SymbolicKinematics, latex: bool = False) -> str:
    """Every entry on its own line, plain text (sympy ``sstr``) or LaTeX (``align*`` lines)."""
    import sympy as sp

    unit = "lengths in mm, angles in rad; q_i are the robot's joint readings"
    if latex:
        lines = [f"% {sym.name}: T06, Jg0, Jg6 from the modified DH table ({unit})",
                 r"\begin{align*}"]
        for name, i, j, e in sym.entries():
            sub = {"T06": "T_{06}", "Jg0": "J_{g0}", "Jg6": "J_{g6}"}[name]
            lines.append(rf"  {sub}[{i},{j}] &= {sp.latex(e)} \\")
        lines.append(r"\end{align*}")
    else:
        lines = [f"# {sym.name}: T06, Jg0, Jg6 from the modified DH table ({unit})"]
        lines += [f"{name}[{i},{j}] = {sp.sstr(e)}" for name, i, j, e in sym.entries()]
    return "\n".join(lines) + "\n"


# --- code generation --------------------------------------------------------------------------


def generate_source(sym: SymbolicKinematics) -> str:
    """Python source of a module with ``fk_jacobians(q) -> (T, Jg0, Jg6)`` in SI, vectorised.

    The module also records the expressions (``EXPRESSIONS``, sympy strings in mm) so the
    derivation need not be repeated for printing.
    """
    import sympy as sp
    from sympy.printing.numpy import NumPyPrinter

    n = len(sym.q)
    targets = []  # (lhs, expression, scale to SI)
    for i in range(3):
        for j in range(4):
            targets.append((f"T[:, {i}, {j}]", sym.T[i, j], 1e-3 if j == 3 else 1.0))
    for name, M in (("Jg0", sym.Jg0), ("Jg6", sym.Jg6)):
        for i in range(6):
            for j in range(n):
                targets.append((f"{name}[:, {i}, {j}]", M[i, j], 1e-3 if i < 3 else 1.0))
    exprs = [e for _, e, _ in targets]
    replacements, reduced = sp.cse(exprs, symbols=sp.numbered_symbols("x"), optimizations=None)
    printer = NumPyPrinter({"fully_qualified_modules": False, "allow_unknown_functions": False})
    body = []
    for s, e in replacements:
        body.append(f"    {s} = {printer.doprint(e)}")
    for (lhs, _, scale), e in zip(targets, reduced):
        if e == 0:
            continue  # arrays start at zero
        rhs = printer.doprint(e)
        if scale != 1.0:
            rhs = f"1e-3 * ({rhs})"
        body.append(f"    {lhs} = {rhs}")
    expressions = {
        "T06": [[sp.sstr(sym.T[i, j]) for j in range(4)] for i in range(4)],
        "Jg0": [[sp.sstr(sym.Jg0[i, j]) for j in range(n)] for i in range(6)],
        "Jg6": [[sp.sstr(sym.Jg6[i, j]) for j in range(n)] for i in range(6)],
    }
    header = [
        f'"""Generated by dentical.kinematics.symbolic for {sym.name!r}: do not edit.',
        "",
        "Regenerate with ``dentical kinematics codegen``.",
        '"""',
        "",
        "# ruff: noqa",
        "from numpy import asarray, cos, pi, sin, sqrt, tan, zeros",
        "",
        f"NAME = {sym.name!r}",
        f"DH_HASH = {sym.key!r}",
        f"GENERATOR_VERSION = {GENERATOR_VERSION}",
        f"N_JOINTS = {n}",
        f"EXPRESSIONS = {json.dumps(expressions, indent=1)}",
        "",
        "",
        "#: configurations per block: small enough for the temporaries to stay in cache",
        "BLOCK = 4096",
        "",
        "",
        "def _block(q, T, Jg0, Jg6):",
        '    """One block: q (n, B) rad, contiguous per joint; writes into T, Jg0, Jg6 (B, ...)."""',
    ]
    header += [f"    q{i + 1} = q[{i}]" for i in range(n)]
    footer = [
        "",
        "",
        "def fk_jacobians(q):",
        '    """q (..., n) rad → T (..., 4, 4) m, Jg0 (..., 6, n), Jg6 (..., 6, n); m/rad, rad/rad."""',
        "    q = asarray(q, dtype=float)",
        "    shape = q.shape[:-1]",
        f"    qf = q.reshape(-1, {n})",
        "    M = qf.shape[0]",
        "    T = zeros((M, 4, 4))",
        "    T[:, 3, 3] = 1.0",
        f"    Jg0 = zeros((M, 6, {n}))",
        f"    Jg6 = zeros((M, 6, {n}))",
        "    for s in range(0, M, BLOCK):",
        "        e = s + BLOCK",
        "        _block(qf[s:e].T.copy(), T[s:e], Jg0[s:e], Jg6[s:e])",
        f"    return T.reshape(shape + (4, 4)), Jg0.reshape(shape + (6, {n})), "
        f"Jg6.reshape(shape + (6, {n}))",
        "",
    ]
    return "\n".join(header + body + footer)


def cache_dir() -> Path:
    """``$XDG_CACHE_HOME/dentical`` or ``~/.cache/dentical``."""
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "dentical"


def _module_from_source(source: str, label: str) -> ModuleType:
    mod = ModuleType(f"dentical_generated_{label}")
    exec(compile(source, label, "exec"), mod.__dict__)  # noqa: S102 - our own generated code
    return mod


def generated_module(robot: SerialRobot, *, use_cache: bool = True) -> ModuleType:
    """The generated numpy module for ``robot``: shipped, cached, or derived now and cached.

    ``use_cache=False`` derives afresh and writes nothing. The module's ``ORIGIN`` says
    where it came from.

    Raises
    ------
    InputError
        If the robot has no DH table.
    """
    key = dh_hash(robot)
    if use_cache and key in _LOADED:
        return _LOADED[key]
    mod = _find_or_derive(robot, key, use_cache)
    if use_cache and mod.ORIGIN.startswith("shipped"):
        _LOADED[key] = mod  # the package's own files do not change under a running process
    return mod


#: shipped generated modules already loaded in this process, by :func:`dh_hash`
_LOADED: dict[str, ModuleType] = {}


#: arms with more joints than this take minutes to derive with sympy (7 joints: about 30 s)
QUICK_DERIVATION_JOINTS = 7


def is_derived(robot: SerialRobot) -> bool:
    """True when the generated module for ``robot`` is shipped or cached (no sympy needed)."""
    key = dh_hash(robot)
    if key in _LOADED or (cache_dir() / f"kinematics-{key}.py").exists():
        return True
    for path in SHIPPED.values():
        if path.exists() and f"DH_HASH = {key!r}" in path.read_text(encoding="utf-8"):
            return True
    return False


def _find_or_derive(robot: SerialRobot, key: str, use_cache: bool) -> ModuleType:
    if use_cache:
        for path in SHIPPED.values():
            if path.exists():
                mod = _module_from_source(path.read_text(encoding="utf-8"), str(path))
                if mod.DH_HASH == key:
                    mod.ORIGIN = f"shipped module {path.name}"
                    return mod
    path = cache_dir() / f"kinematics-{key}.py"
    if use_cache and path.exists():
        try:
            mod = _module_from_source(path.read_text(encoding="utf-8"), str(path))
            if getattr(mod, "DH_HASH", None) == key:
                mod.ORIGIN = f"cache {path}"
                return mod
        except Exception:  # noqa: BLE001 - a corrupt cache file is just regenerated
            pass
    sym = derive_symbolic(robot)
    source = generate_source(sym)
    if use_cache:
        from dentical.io.atomic import write_text_atomic

        try:
            write_text_atomic(path, source)
        except OSError:
            pass  # an unwritable cache costs time, not correctness
    mod = _module_from_source(source, str(path))
    mod.ORIGIN = f"derived now in {sym.seconds:.1f} s"
    mod.DERIVATION_SECONDS = sym.seconds
    return mod


def symbolic_from_module(mod: ModuleType) -> SymbolicKinematics:
    """Rebuild :class:`SymbolicKinematics` from a generated module's ``EXPRESSIONS``."""
    import sympy as sp

    n = mod.N_JOINTS
    q = sp.symbols(f"q1:{n + 1}", real=True)
    loc = {str(s): s for s in q}

    def mat(rows):
        return sp.Matrix([[sp.sympify(e, locals=loc) for e in r] for r in rows])

    ex = mod.EXPRESSIONS
    return SymbolicKinematics(q, mat(ex["T06"]), mat(ex["Jg0"]), mat(ex["Jg6"]), 0.0,
                              mod.NAME, mod.DH_HASH)


def load_symbolic(robot: SerialRobot, *, use_cache: bool = True) -> SymbolicKinematics:
    """The symbolic result for ``robot``, from the shipped module or the cache when possible."""
    return symbolic_from_module(generated_module(robot, use_cache=use_cache))


__all__ = [
    "SymbolicKinematics",
    "derive_symbolic",
    "format_entries",
    "generate_source",
    "generated_module",
    "load_symbolic",
    "dh_hash",
]

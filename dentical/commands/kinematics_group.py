"""``dentical kinematics``: robot model, symbolic derivation, code generation and cross-checks."""

from __future__ import annotations

import click

from dentical.commands._common import (
    SEED,
    check_output_path,
    check_outputs,
    console,
    deliver,
    emit_json,
    fmt,
    json_option,
    make_table,
    output_option,
    parse_trf,
    robot_model_option,
    trf_option,
    warn,
    write_output,
)


def _robot(path):
    from dentical.kinematics.model_files import load_robot_model

    return load_robot_model(path)


def _T_flange_tool(trf: str | None):
    """``--trf x,y,z,α,β,γ`` (mm, deg) → 4×4 in m, or None."""
    if trf is None:
        return None
    from dentical.kinematics.api import tool_transform_from_settrf

    return tool_transform_from_settrf(parse_trf(trf))


def _print_wide(renderable, width: int = 100) -> None:
    """Print to stdout; pipes and CliRunner get ``width`` columns instead of rich's 80."""
    con = console()
    if not con.is_terminal and con.width < width:
        con.width = width
    con.print(renderable)


def _progress(long: bool = True):
    """A context giving ``step(message)``: each stage of a job shown on stderr, a spinner on a
    terminal; elsewhere (a pipe, a log) one line per stage with its time, if ``long``."""
    import contextlib
    import sys
    import time

    @contextlib.contextmanager
    def run():
        t0 = time.perf_counter()
        if sys.stderr.isatty():
            with _err_console().status("kinematics check …") as status:
                yield lambda msg: status.update(f"kinematics check: {msg} …")
        elif long:
            yield lambda msg: click.echo(f"dentical: {time.perf_counter() - t0:6.1f} s  {msg}",
                                         err=True)
        else:
            yield lambda msg: None

    return run()


def _err_console():
    """Progress spinners go to stderr, so stdout stays clean for --json and pipes."""
    from rich.console import Console

    return Console(stderr=True)


@click.group()
def kinematics() -> None:
    """Symbolic derivation, generated code and cross-checks (numpy, sympy, Pinocchio)."""


# --- model ------------------------------------------------------------------------------------


@kinematics.command("model")
@robot_model_option
@json_option
@output_option()
def model_cmd(robot_model, as_json, output):
    """Print the robot model: DH table (mm, deg), joint limits (deg) and speed limits (deg/s)."""
    import numpy as np

    from dentical.kinematics.rotations import pose_from_transform

    check_outputs({"-o": output}, inputs=[robot_model])
    robot = _robot(robot_model)
    joints = []
    for i in range(robot.n):
        j = {
            "joint": i + 1,
            "min_deg": float(np.degrees(robot.lower[i])),
            "max_deg": float(np.degrees(robot.upper[i])),
            "vmax_deg_s": float(np.degrees(robot.vmax[i])),
        }
        if robot.dh is not None:
            al, a, d, off = robot.dh[i]
            j.update(alpha_deg=float(np.degrees(al)), a_mm=float(a * 1e3), d_mm=float(d * 1e3),
                     offset_deg=float(np.degrees(off)))
        else:
            p = pose_from_transform(robot.fixed[i])
            j["fixed_pose_mm_deg"] = [float(v) for v in np.concatenate([p[:3] * 1e3,
                                                                      np.degrees(p[3:])])]
        joints.append(j)
    pf = pose_from_transform(robot.T_last_flange)
    result = {
        "robot": robot.name,
        "source": robot.source,
        "convention": "modified DH (Craig)" if robot.dh is not None else "URDF serial chain",
        "joints": joints,
        "last_joint_to_flange_mm_deg": [float(v) for v in np.concatenate([pf[:3] * 1e3,
                                                                          np.degrees(pf[3:])])],
    }
    deliver(output, as_json, result, lambda: _print_wide(_model_table(robot, joints)))


def _model_table(robot, joints):
    if robot.dh is not None:
        cols = ["joint", "α_{i-1} °", "a_{i-1} mm", "d_i mm", "offset °", "min °", "max °",
                "vmax °/s"]
        rows = [[j["joint"], fmt(j["alpha_deg"], 2), fmt(j["a_mm"], 3), fmt(j["d_mm"], 3),
                 fmt(j["offset_deg"], 2), fmt(j["min_deg"], 1), fmt(j["max_deg"], 1),
                 fmt(j["vmax_deg_s"], 1)] for j in joints]
        title = f"{robot.name}: modified DH (θ_i = q_i + offset_i) — {robot.source}"
    else:
        cols = ["joint", "x mm", "y mm", "z mm", "α °", "β °", "γ °", "min °", "max °",
                "vmax °/s"]
        rows = [[j["joint"], *[fmt(v, 2) for v in j["fixed_pose_mm_deg"]], fmt(j["min_deg"], 1),
                 fmt(j["max_deg"], 1), fmt(j["vmax_deg_s"], 1)] for j in joints]
        title = (f"{robot.name}: fixed transform before each joint (pose, mobile XYZ), "
                 f"then RotZ(q) — {robot.source}")
    return make_table(title, cols, rows)


# --- symbolic ---------------------------------------------------------------------------------


@kinematics.command("symbolic")
@click.option("--latex", is_flag=True, help="LaTeX (align* lines) instead of plain text.")
@click.option("--fresh", is_flag=True, help="Derive again instead of using the shipped/cached result.")
@robot_model_option
@json_option
@output_option("the derivation as text or LaTeX")
def symbolic_cmd(latex, fresh, robot_model, as_json, output):
    """Print T06, Jg0 and Jg6 entry by entry (the corrected Appendix 8 of the thesis).

    Lengths in mm, q_i in rad (the robot's own joint readings: offsets folded in).
    Jg0: flange-origin velocity and angular velocity in the base frame; Jg6: both in the
    flange frame. With -o the plain text (or LaTeX) goes to the file.
    """
    check_output_path(output)
    robot = _robot(robot_model)
    from dentical.kinematics import symbolic as S

    # a cache miss derives (≈ 10 s for a 6R arm): show a spinner meanwhile
    with _err_console().status("loading or deriving T06, Jg0, Jg6 with sympy …"):
        mod = S.generated_module(robot, use_cache=not fresh)
    sym = S.symbolic_from_module(mod)
    if as_json:
        import sympy as sp

        res = {
            "robot": robot.name,
            "origin": mod.ORIGIN,
            "units": "lengths mm, angles rad; linear Jacobian rows mm/rad",
            "T06": [[sp.sstr(sym.T[i, j]) for j in range(4)] for i in range(4)],
            "Jg0": [[sp.sstr(sym.Jg0[i, j]) for j in range(robot.n)] for i in range(6)],
            "Jg6": [[sp.sstr(sym.Jg6[i, j]) for j in range(robot.n)] for i in range(6)],
        }
        if latex:
            res["latex"] = S.format_entries(sym, latex=True)
        emit_json(res, output)
        return
    text = S.format_entries(sym, latex=latex)
    if output:
        write_output(output, text)
        click.echo(f"wrote {len(sym.entries())} entries to {output} ({mod.ORIGIN})", err=True)
        return
    if latex:
        click.echo(text, nl=False)
        return
    from rich.markup import escape
    from rich.text import Text

    con = console()
    con.print(f"[bold]{escape(robot.name)}[/bold]: T06, Jg0, Jg6 — lengths in mm, q in rad "
              f"({escape(mod.ORIGIN)})")
    current = None
    for name, i, j, e in sym.entries():
        if name != current:
            current = name
            con.rule(name)
        line = Text(f"{name}[{i},{j}] = ", style="bold cyan")
        line.append(str(e))
        con.print(line)


# --- codegen ----------------------------------------------------------------------------------


@kinematics.command("codegen")
@robot_model_option
@click.option("--check", "check_only", is_flag=True,
              help="Only compare a fresh derivation with the shipped module; exit 1 if they differ.")
@json_option
@output_option("the generated Python module")
def codegen_cmd(robot_model, check_only, as_json, output):
    """Derive afresh and write the generated numpy module (SI, vectorised over N).

    Default target: the shipped module for the built-in Meca500 R3, otherwise the cache
    ($XDG_CACHE_HOME/dentical). -o writes the module elsewhere.
    """
    check_output_path(output)
    robot = _robot(robot_model)
    from pathlib import Path

    from dentical.io.atomic import write_text_atomic
    from dentical.kinematics import symbolic as S

    key = S.dh_hash(robot)
    shipped = S.SHIPPED["meca500_r3"]
    with _err_console().status("deriving T06, Jg0, Jg6 with sympy …"):
        sym = S.derive_symbolic(robot)
        source = S.generate_source(sym)
    if robot.source == "built-in" or (shipped.exists() and _shipped_hash(S, shipped) == key):
        default_target = shipped  # the Meca500 R3 table, built in or loaded from an identical file
    else:
        default_target = S.cache_dir() / f"kinematics-{key}.py"
    if check_only:
        # the module this robot would use: the shipped one, or its cache file
        same = default_target.exists() and default_target.read_text(encoding="utf-8") == source
        res = {"robot": robot.name, "hash": key, "module": str(default_target), "identical": same,
               "derivation_seconds": sym.seconds}
        if as_json:
            emit_json(res, output)
        else:
            click.echo(f"{default_target}: {'identical to' if same else 'DIFFERS from'} a fresh "
                       f"derivation ({sym.seconds:.1f} s)")
        if not same:
            again = "" if robot_model is None else f" --robot-model {robot_model}"
            raise click.ClickException(
                f"{default_target} is stale or missing: run 'dentical kinematics codegen{again}'")
        return
    target = Path(output) if output else default_target
    write_text_atomic(target, source)
    target.chmod(0o644)
    res = {"robot": robot.name, "hash": key, "path": str(target),
           "derivation_seconds": sym.seconds, "bytes": len(source)}
    if as_json:
        emit_json(res)
    else:
        click.echo(f"wrote {target} ({len(source)} bytes; derivation {sym.seconds:.1f} s)")


def _shipped_hash(S, path):
    try:
        return S._module_from_source(path.read_text(encoding="utf-8"), str(path)).DH_HASH
    except Exception:  # noqa: BLE001 - a broken shipped file is simply overwritten
        return None


def _sci(v: float, digits: int = 1) -> str:
    """Compact scientific notation: 1.2e-7 (and 0 for an exact zero)."""
    if v == 0:
        return "0"
    t = f"{v:.{digits}e}"
    mant, exp = t.split("e")
    return f"{mant}e{int(exp)}"


# --- check ------------------------------------------------------------------------------------


@kinematics.command("check")
@click.option("--n", "n", type=click.IntRange(1, 100_000), default=1000, show_default=True,
              help="Number of random configurations within the joint limits.")
@click.option("--seed", type=SEED, default=0, show_default=True,
              help="Random seed (a non-negative integer).")
@click.option("--symbolic/--no-symbolic", default=None,
              help="Include the sympy-generated code. Default: yes, unless it is not derived yet "
                   "and deriving it (an arm of more than 7 joints) would take minutes.")
@robot_model_option
@trf_option
@json_option
@output_option()
def check_cmd(n, seed, symbolic, robot_model, trf, as_json, output):
    """Cross-check FK and Jacobians: numpy, Pinocchio, sympy-generated code, finite differences.

    Exits 1 if any deviation exceeds its tolerance: FK 1e-9 mm and 1e-12 (rotation entries);
    Jacobians 1e-9 between methods and 1e-6 against central differences (h = 1e-6 rad),
    in mm/rad for linear rows and rad/rad for angular rows.
    """
    check_outputs({"-o": output}, inputs=[robot_model])
    robot = _robot(robot_model)
    T_flange_tool = _T_flange_tool(trf)
    from dentical.kinematics import symbolic as S
    from dentical.kinematics.check import check_kinematics

    methods = ["numpy", "pinocchio"]
    if symbolic is None and robot.dh is not None:
        symbolic = robot.n <= S.QUICK_DERIVATION_JOINTS or S.is_derived(robot)
        if not symbolic:
            warn(f"symbolic skipped: deriving a {robot.n}-joint arm with sympy takes minutes "
                 "(--symbolic derives it once and caches it)")
    if symbolic or (symbolic is None and robot.dh is None):
        methods.append("symbolic")
    slow = n > 20_000 or ("symbolic" in methods and robot.dh is not None and not S.is_derived(robot))
    with _progress(long=slow) as step:
        result = check_kinematics(robot, T_flange_tool, n=n, seed=seed, methods=tuple(methods),
                                  on_step=step)
    for note in result.notes:
        warn(note)
    deliver(output, as_json, result.to_dict(), lambda: _print_wide(_check_table(result)))
    if not result.passed:
        worst = max(result.failures(), key=lambda r: r.max_deviation / r.tolerance)
        q = ",".join(f"{v:.3f}" for v in worst.worst_q_deg)
        raise click.ClickException(
            f"kinematics check failed: {worst.quantity}, {worst.a} vs {worst.b}: "
            f"{worst.max_deviation:.3g} > {worst.tolerance:g} {worst.unit} at q = {q} deg"
        )


def _check_table(result):
    from dentical.kinematics.check import QUANTITIES

    pairs = []
    for r in result.rows:
        if (r.a, r.b) not in pairs:
            pairs.append((r.a, r.b))
    cells = {(r.quantity, r.a, r.b): r for r in result.rows}
    short = {"numpy": "np", "pinocchio": "pin", "symbolic": "sym", "finite differences": "FD"}
    label = dict(zip([q for q, _ in QUANTITIES],
                     ["p flange", "R flange", "p tool", "R tool", "Jg0", "Jg6", "J tool",
                      "J analytic"]))
    tol = result.tolerances
    cols = ["quantity", *[f"{short[a]}–{short[b]}" for a, b in pairs], "tol"]
    rows = []
    for qty, unit in QUANTITIES:
        row = [label[qty]]
        for a, b in pairs:
            c = cells.get((qty, a, b))
            if c is None:
                row.append("–")
            else:
                txt = _sci(c.max_deviation)
                row.append(txt if c.ok else f"[red]{txt} ✗[/red]")
        if unit == "mm":
            row.append(_sci(tol.fk_position_mm, 0))
        elif unit == "1":
            row.append(_sci(tol.fk_rotation, 0))
        else:
            row.append(f"{_sci(tol.jacobian_methods, 0)} / FD {_sci(tol.jacobian_fd, 0)}")
        rows.append(row)
    verdict = "PASS" if result.passed else "FAIL"  # make_table escapes titles: no markup
    title = (f"{result.robot}: largest deviations at {result.n} configurations "
             f"(seed {result.seed}) — {verdict} in {result.seconds:.2f} s")
    caption = (f"TRF {','.join(f'{v:g}' for v in result.trf_mm_deg)} (mm, deg). Max |difference| "
               "of any entry: p in mm, R entries, Jacobian linear rows mm/rad and angular "
               f"rows rad/rad. tol: between methods / against FD (h = {tol.fd_step_rad:g} rad).")
    from rich import box

    # markup=True so that failing cells are red (every cell is a number, "–" or a label)
    table = make_table(title, cols, rows, markup=True, box=box.SIMPLE_HEAD,
                       caption=caption, caption_justify="left")
    for col in table.columns:
        col.no_wrap = True
    return table

"""``make bench``: run every ``bench/bench_*.py`` and print its figures beside their floors.

Each line: the figure's median, the median of its floor (the bare library call or process
doing the same job, timed in the same run), their ratio and the goal for that ratio. Goals
are ratios so that they mean the same on any machine. ``--json`` also prints the rows as JSON;
``--only NAME`` runs one suite (``csv``, ``gravity``...).
"""

from __future__ import annotations

import importlib.util
import json
import math
import sys
from pathlib import Path

HERE = Path(__file__).parent
sys.path.insert(0, str(HERE))


def _num(v: float) -> str:
    if not math.isfinite(v):
        return "—"
    return f"{v:.3g}" if abs(v) < 1000 else f"{v:.0f}"


def format_row(r: dict, width: int = 72) -> str:
    """One aligned line: figure, median, floor, ratio, goal and whether it is met."""
    unit = r["unit"]
    ratio = "—" if not math.isfinite(r["ratio"]) else f"{r['ratio']:.2f}"
    return (f"{r['figure']:<{width}}  {_num(r['median']):>6} {unit:<2}  "
            f"floor {_num(r['floor']):>6} {unit:<2}  ratio {ratio:>6}  "
            f"goal ≤ {r['goal_ratio']:<4g}  {'ok' if r['ok'] else 'NO'}")


def main(argv: list[str]) -> int:
    only = argv[argv.index("--only") + 1] if "--only" in argv else None
    rows = []
    for path in sorted(HERE.glob("bench_*.py")):
        suite = path.stem.removeprefix("bench_")
        if only and suite != only:
            continue
        spec = importlib.util.spec_from_file_location(path.stem, path)
        mod = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(mod)
        print(f"{suite}", flush=True)
        for r in mod.run():
            r = {"suite": suite, **r}
            rows.append(r)
            print("  " + format_row(r), flush=True)
    missed = [r["figure"] for r in rows if not r["ok"]]
    print(f"\n{len(rows) - len(missed)}/{len(rows)} figures within their goal (medians; "
          "ratio = figure / floor, both timed in this run)")
    if "--json" in argv:
        print(json.dumps(rows, indent=2, ensure_ascii=False))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))

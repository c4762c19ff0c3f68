"""``make bench``: run every ``bench/bench_*.py`` and print its figures as medians."""

from __future__ import annotations

import importlib.util
import json
import sys
from pathlib import Path

from rich.console import Console
from rich.table import Table

HERE = Path(__file__).parent
sys.path.insert(0, str(HERE))


def main() -> int:
    rows = []
    for path in sorted(HERE.glob("bench_*.py")):
        spec = importlib.util.spec_from_file_location(path.stem, path)
        mod = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(mod)
        for r in mod.run():
            rows.append({"suite": path.stem.removeprefix("bench_"), **r})
    table = Table(title="dentical bench (medians)", title_justify="left")
    for c in ("suite", "figure", "median", "goal", "ok"):
        table.add_column(c, justify="right" if c in ("median", "goal") else "left")
    for r in rows:
        table.add_row(
            r["suite"], r["figure"], f"{r['median']:.3g} {r['unit']}",
            f"≤ {r['goal']:g} {r['unit']}", "yes" if r["ok"] else "[red]NO[/red]",
        )
    Console(width=160).print(table)
    if "--json" in sys.argv:
        print(json.dumps(rows, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())

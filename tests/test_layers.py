"""The package's import rules, checked on the source (imports inside functions included).

Layers, lowest first; a module may import its own package and lower layers only::

    errors, __init__ → io → kinematics → calibration | control → sim → backends → runtime
    → plots → commands → cli

calibration and control share a layer and never import each other: what both need (the
payload model) lives in kinematics. Inside a package, modules import each other without cycles.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "dentical"

RANK = {
    "dentical": 0, "dentical.errors": 0,
    "dentical.io": 1,
    "dentical.kinematics": 2,
    "dentical.calibration": 3, "dentical.control": 3,
    "dentical.sim": 4,
    "dentical.backends": 5,
    "dentical.runtime": 6,
    "dentical.plots": 7,
    "dentical.commands": 8,
    "dentical.cli": 9, "dentical.__main__": 10,
}


def module_name(path: Path) -> str:
    rel = path.relative_to(PACKAGE.parent).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def layer(module: str) -> str:
    """The layer a dotted module name belongs to (its top-level sub-package)."""
    parts = module.split(".")
    return ".".join(parts[:2]) if len(parts) > 1 else parts[0]


def imports(path: Path) -> list[tuple[int, str]]:
    """Every ``dentical`` module imported anywhere in the file: (line, dotted name)."""
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    me = module_name(path)
    package = me if path.name == "__init__.py" else me.rsplit(".", 1)[0]
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [(node.lineno, a.name) for a in node.names if a.name.split(".")[0] == "dentical"]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - node.level + 1]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            if mod.split(".")[0] != "dentical":
                continue
            # "from dentical.kinematics import robot" imports the module dentical.kinematics.robot
            for a in node.names:
                sub = f"{mod}.{a.name}"
                is_module = (PACKAGE.parent / Path(*sub.split("."))).with_suffix(".py").exists() or (
                    PACKAGE.parent / Path(*sub.split(".")) / "__init__.py").exists()
                out.append((node.lineno, sub if is_module else mod))
    return out


SOURCES = sorted(PACKAGE.rglob("*.py"))
GRAPH = {module_name(p): imports(p) for p in SOURCES}


def test_every_module_is_in_a_layer():
    unknown = sorted({layer(m) for m in GRAPH} - set(RANK))
    assert not unknown, f"add these to RANK (and to the docstring's picture): {unknown}"


@pytest.mark.parametrize("module", sorted(GRAPH))
def test_imports_point_down(module):
    mine = layer(module)
    wrong = [
        f"line {line}: {target}"
        for line, target in GRAPH[module]
        if layer(target) != mine and RANK[layer(target)] >= RANK[mine]
    ]
    assert not wrong, f"{module} ({mine}) imports upward or sideways: {wrong}"


def test_no_import_cycles():
    edges = {m: {t for _, t in deps if t in GRAPH and t != m} for m, deps in GRAPH.items()}
    # a package's __init__ re-exporting its modules is not a cycle with them
    for m in edges:
        edges[m] = {t for t in edges[m] if not m.startswith(t + ".")}
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(m: str) -> None:
        state[m] = 1
        stack.append(m)
        for t in sorted(edges[m]):
            if state.get(t) == 1:
                cycle = stack[stack.index(t):] + [t]
                pytest.fail("import cycle: " + " → ".join(cycle))
            if t not in state:
                visit(t)
        stack.pop()
        state[m] = 2

    for m in sorted(edges):
        if m not in state:
            visit(m)


def test_the_checker_sees_function_level_and_relative_imports(tmp_path):
    src = tmp_path / "dentical" / "control"
    src.mkdir(parents=True)
    f = src / "x.py"
    f.write_text("def f():\n    from dentical.calibration import gravity\n")
    global PACKAGE
    saved, PACKAGE = PACKAGE, tmp_path / "dentical"
    try:
        assert imports(f) == [(2, "dentical.calibration")]
    finally:
        PACKAGE = saved

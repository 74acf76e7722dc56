"""The package's layers: each imports only the ones below it, and no module cycle exists.

core (geometry, dynamics, simulation, tasks, the orthogonalization math) → baselines
(controllers) → envs → evaluation → rl → benchmark → cli and the experiments (validation,
demo, the ILC curves). Every import counts, also one inside a function: a lazy import is still a
dependency.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
#: Source folders of the installed package names (setuptools package-dir).
SOURCES = {
    "ortho_gym": ROOT / "ortho_gym",
    "ortho_gym.envs": ROOT / "envs",
    "ortho_gym.baselines": ROOT / "baselines",
}
#: Layer of each subpackage / top-level module, lowest first.
LAYERS: dict[str, float] = {
    "type_aliases": 0,
    "files": 0,
    "untrusted": 0,
    "processes": 0,
    "compile_notice": 0,
    "constraint": 0,
    "kernels": 0,
    "surfaces": 0,
    "robot": 0,
    "reference": 0,
    "sim": 0,
    "baselines": 1,
    "envs": 2,
    "evaluation": 3,
    "rl": 4,
    "benchmark": 4.5,
    "cli": 5,
    "validation": 5,
    "demo": 5,
    "ilc_curves": 5,
    "experience": 5,
    "site": 5,
    "paper_laws": 5,
    "validation_signals": 5,
    "validation_checks": 5,
}


def modules() -> dict[str, Path]:
    """Every module of the package by its dotted name."""
    out: dict[str, Path] = {}
    for package, folder in SOURCES.items():
        for path in folder.rglob("*.py"):
            parts = path.relative_to(folder).with_suffix("").parts
            if package == "ortho_gym" and parts[0] in ("envs", "baselines"):
                continue
            if parts[-1] == "__init__":
                parts = parts[:-1]
            out[".".join((package, *parts))] = path
    return out


def imports(name: str, path: Path, known: set[str]) -> set[str]:
    """The package modules that module ``name`` imports (anywhere in its body)."""
    is_package = path.name == "__init__.py"
    package = name if is_package else name.rpartition(".")[0]
    found: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        targets: list[str] = []
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")
                anchor = anchor[: len(anchor) - (node.level - 1)]
                base = ".".join([*anchor, base] if base else anchor)
            targets = [f"{base}.{a.name}" for a in node.names] + [base]
        for target in targets:
            while target and target not in known:
                target = target.rpartition(".")[0]
            if target and target != name:
                found.add(target)
    return found


def layer(module: str) -> float | None:
    parts = module.split(".")
    return LAYERS.get(parts[1]) if len(parts) > 1 else None


GRAPH = {name: imports(name, path, set(modules())) for name, path in modules().items()}


def test_every_module_has_a_layer() -> None:
    assert [m for m in GRAPH if m != "ortho_gym" and layer(m) is None] == []


@pytest.mark.parametrize("module", sorted(GRAPH))
def test_imports_go_down_the_layers_only(module: str) -> None:
    own = layer(module)
    if own is None:  # the package root registers the envs
        return
    upward = sorted(t for t in GRAPH[module] if (layer(t) or 0) > own)
    assert upward == [], f"{module} (layer {own}) imports {upward}"


def test_no_import_cycle() -> None:
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(node: str) -> None:
        state[node] = 1
        stack.append(node)
        for target in sorted(GRAPH.get(node, ())):
            if target == "ortho_gym" or target.startswith(node + "."):
                continue  # the root package, and a package importing its own modules
            if state.get(target) == 1 and not node.startswith(target + "."):
                cycle = [*stack[stack.index(target) :], target]
                raise AssertionError("import cycle: " + " → ".join(cycle))
            if target not in state:
                visit(target)
        stack.pop()
        state[node] = 2

    for module in sorted(GRAPH):
        if module not in state:
            visit(module)


def test_baselines_hold_controllers_only() -> None:
    for module in GRAPH:
        if module.startswith("ortho_gym.baselines"):
            assert not (GRAPH[module] & {"ortho_gym.envs", "ortho_gym.evaluation", "ortho_gym.rl"})
    names = {p.stem for p in SOURCES["ortho_gym.baselines"].glob("*.py")}
    assert not names & {"evaluation", "results", "plots", "ilc_plots"}


def test_the_library_never_imports_the_cli() -> None:
    offenders = sorted(
        m
        for m, targets in GRAPH.items()
        if not m.startswith("ortho_gym.cli") and any(t.startswith("ortho_gym.cli") for t in targets)
    )
    assert offenders == []

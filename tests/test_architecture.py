"""The package's structure follows the pipeline: lower layers never import upper ones, the
analysis runs without torch or Rerun, no two modules import each other in a circle, and
ARCHITECTURE.md names every module there is."""

import ast
import re
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parent.parent / "garnet_viz"
MAP = PACKAGE.parent / "ARCHITECTURE.md"

# what each layer may not import (a module's own layer and those below it are allowed)
ABOVE_PIPELINE = ("garnet_viz.pipeline", "garnet_viz.web", "garnet_viz.bench")
FORBIDDEN = {
    "errors": ("garnet_viz",),
    "data": ("garnet_viz.model", "garnet_viz.analysis", "garnet_viz.viz", *ABOVE_PIPELINE),
    "model": ("garnet_viz.viz", *ABOVE_PIPELINE, "rerun"),
    "analysis": ("garnet_viz.model", "garnet_viz.viz", *ABOVE_PIPELINE, "torch", "rerun"),
    "viz": ("garnet_viz.model", *ABOVE_PIPELINE, "torch"),
    "pipeline": ("garnet_viz.web", "garnet_viz.bench"),
}
UPPERMOST = ("garnet_viz.commands", "garnet_viz.cli")


def module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def imports(path: Path) -> set[str]:
    """Every module a file imports, at any depth of the file (lazy imports count)."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            found |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            found.add(node.module)
            found |= {f"{node.module}.{a.name}" for a in node.names}
    return found


MODULES = {module_name(p): imports(p) for p in sorted(PACKAGE.rglob("*.py"))}


def under(name: str, prefix: str) -> bool:
    return name == prefix or name.startswith(prefix + ".")


@pytest.mark.parametrize("layer", sorted(FORBIDDEN))
def test_a_layer_imports_nothing_above_it(layer):
    wrong = [
        (module, target)
        for module, targets in MODULES.items()
        if under(module, f"garnet_viz.{layer}")
        for target in targets
        if any(under(target, f) for f in FORBIDDEN[layer])
    ]
    assert not wrong, f"{layer} imports an upper layer: {wrong}"


def test_only_the_command_line_imports_the_commands():
    wrong = [
        (module, target)
        for module, targets in MODULES.items()
        if not any(under(module, u) for u in UPPERMOST)
        for target in targets
        if any(under(target, u) for u in UPPERMOST)
    ]
    assert not wrong


def test_no_import_cycle():
    graph = {m: {t for t in ts if t in MODULES and t != m} for m, ts in MODULES.items()}
    state: dict[str, int] = {}

    def visit(module: str, path: list[str]) -> None:
        state[module] = 1
        for target in sorted(graph[module]):
            assert state.get(target) != 1, " -> ".join([*path[path.index(target) :], target])
            if target not in state:
                visit(target, [*path, target])
        state[module] = 2

    for module in sorted(graph):
        if module not in state:
            visit(module, [module])


def test_no_function_is_longer_than_a_screen():
    long = []
    for path in PACKAGE.rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                start = node.decorator_list[0].lineno if node.decorator_list else node.lineno
                if node.end_lineno - start + 1 > 60:
                    long.append(f"{module_name(path)}.{node.name}")
    assert not long


def test_the_map_of_the_house_names_every_module_and_no_other():
    named = set(re.findall(r"^- `([\w/]+\.py)`", MAP.read_text(), flags=re.MULTILINE))
    there = {p.relative_to(PACKAGE).as_posix() for p in PACKAGE.rglob("*.py")}
    assert not there - named, f"ARCHITECTURE.md does not name {sorted(there - named)}"
    assert not named - there, f"ARCHITECTURE.md names what is gone: {sorted(named - there)}"

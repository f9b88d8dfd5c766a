"""The package's import graph, read from the source (ast): layers point one way, no cycles, and
no private name crosses a module. docs/architecture.md draws the same layers."""

from __future__ import annotations

import ast
from dataclasses import dataclass
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
PACKAGE = REPO / "facecast"

#: Rooms in layer order: a module may import its own room and rooms of a lower rank only.
#: "base" is the package's own top-level modules (errors, atomic files, hardened XML, extras).
RANKS: dict[str, int] = {
    "base": 0, "schemas": 0,
    "mpeg4": 1,
    "model": 2,
    "codec": 3,
    "animation": 4,
    "geometry": 5,
    "adaptation": 6, "player": 6, "capture": 6, "synthesis": 6, "interop": 6,
    "batch": 7, "web": 7,
    "cli": 8,
    "__main__": 9,
}


@dataclass(frozen=True)
class Import:
    """One import statement's target, as found in a file."""

    source: str  # the importing module
    target: str  # the imported module
    name: str | None  # the name taken from it (from-imports), else None
    line: int
    path: Path


def module_name(path: Path, root: Path) -> str:
    """Dotted module name of a source file below root's parent."""
    parts = path.relative_to(root.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def room(module: str) -> str:
    """The layer room of a facecast module: its first sub-package, or 'base'."""
    parts = module.split(".")
    if len(parts) == 1:
        return "base"
    if parts[1] in RANKS:
        return parts[1]
    return "base" if (PACKAGE / f"{parts[1]}.py").exists() else parts[1]


def skipped_nodes(tree: ast.AST) -> set[int]:
    """Nodes under ``if TYPE_CHECKING:`` (annotations only, never run)."""
    skip: set[int] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
            skip.update(id(n) for b in node.body for n in ast.walk(b))
    return skip


def package_modules() -> dict[str, Path]:
    """Every module of the facecast package by dotted name."""
    return {module_name(p, PACKAGE): p for p in PACKAGE.rglob("*.py")}


def imports_of(path: Path, name: str, modules: dict[str, Path]) -> list[Import]:
    """Every facecast import of a file, also those inside functions."""
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    skip = skipped_nodes(tree)
    is_package = path.name == "__init__.py"
    out = []
    for node in ast.walk(tree):
        if id(node) in skip:
            continue
        if isinstance(node, ast.Import):
            out += [Import(name, a.name, None, node.lineno, path) for a in node.names
                    if a.name.split(".")[0] == "facecast"]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = name.split(".")
                base = base[: len(base) - node.level + (1 if is_package else 0)]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            if target.split(".")[0] != "facecast":
                continue
            for alias in node.names:
                full = f"{target}.{alias.name}"
                if full in modules:
                    out.append(Import(name, full, None, node.lineno, path))
                else:
                    out.append(Import(name, target, alias.name, node.lineno, path))
    return out


def private_attribute_uses(path: Path, name: str, modules: dict[str, Path]) -> list[str]:
    """``X._private`` where X was imported from another facecast module (a class or module)."""
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    imported: dict[str, str] = {}
    for imp in imports_of(path, name, modules):
        if imp.target != name:
            key = imp.name if imp.name else imp.target.rsplit(".", 1)[-1]
            imported[key] = imp.target
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                if alias.asname and alias.name.startswith("facecast"):
                    imported[alias.asname] = alias.name
        elif isinstance(node, ast.ImportFrom):
            for alias in node.names:
                if alias.asname and alias.name in imported:
                    imported[alias.asname] = imported.pop(alias.name)
    found = []
    for node in ast.walk(tree):
        if (isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name)
                and node.value.id in imported and is_private(node.attr)):
            found.append(f"{path.relative_to(REPO)}:{node.lineno}: {node.value.id}.{node.attr} "
                         f"(from {imported[node.value.id]})")
    return found


def is_private(name: str) -> bool:
    """A leading underscore that is not a dunder."""
    return name.startswith("_") and not (name.startswith("__") and name.endswith("__"))


def owning_module(target: str, modules: dict[str, Path]) -> str | None:
    """The facecast module an import target lives in (a name inside a module, or the module)."""
    while target and target not in modules:
        if "." not in target:
            return None
        target = target.rsplit(".", 1)[0]
    return target or None


@pytest.fixture(scope="module")
def graph() -> tuple[dict[str, Path], list[Import]]:
    modules = package_modules()
    edges = [imp for name, path in modules.items() for imp in imports_of(path, name, modules)]
    return modules, edges


def test_every_room_has_a_rank(graph):
    modules, _ = graph
    unknown = sorted({room(m) for m in modules} - RANKS.keys())
    assert not unknown, f"rooms without a layer (add them to RANKS and docs/architecture.md): " \
                        f"{unknown}"


def test_imports_point_down_the_layers(graph):
    modules, edges = graph
    wrong = []
    for imp in edges:
        target = owning_module(imp.target, modules)
        if target is None:
            continue
        here, there = room(imp.source), room(target)
        if here != there and RANKS[there] >= RANKS[here]:
            wrong.append(f"{imp.path.relative_to(REPO)}:{imp.line}: {here} imports {there} "
                         f"({target})")
    assert not wrong, "imports against the layers:\n" + "\n".join(wrong)


def test_no_import_cycles(graph):
    modules, edges = graph
    succ: dict[str, set[str]] = {m: set() for m in modules}
    for imp in edges:
        target = owning_module(imp.target, modules)
        if target and target != imp.source:
            succ[imp.source].add(target)
    # a package's __init__ importing its own submodules, which import the package back for
    # nothing but its modules, is how Python packages work: drop child -> own-parent edges
    for m in modules:
        succ[m] = {t for t in succ[m] if not (m.startswith(t + ".") and
                                                  modules[t].name == "__init__.py")}
    cycles = strongly_connected(succ)
    assert not cycles, "import cycles:\n" + "\n".join(" <-> ".join(c) for c in cycles)


def strongly_connected(succ: dict[str, set[str]]) -> list[list[str]]:
    """Components of more than one node (Tarjan's algorithm, iterative)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []
    counter = 0
    for start in succ:
        if start in index:
            continue
        work = [(start, iter(sorted(succ[start])))]
        index[start] = low[start] = counter
        counter += 1
        stack.append(start)
        on_stack.add(start)
        while work:
            node, children = work[-1]
            for child in children:
                if child not in index:
                    index[child] = low[child] = counter
                    counter += 1
                    stack.append(child)
                    on_stack.add(child)
                    work.append((child, iter(sorted(succ[child]))))
                    break
                if child in on_stack:
                    low[node] = min(low[node], index[child])
            else:
                work.pop()
                if work:
                    parent = work[-1][0]
                    low[parent] = min(low[parent], low[node])
                if low[node] == index[node]:
                    component = []
                    while True:
                        top = stack.pop()
                        on_stack.discard(top)
                        component.append(top)
                        if top == node:
                            break
                    if len(component) > 1:
                        found.append(sorted(component))
    return found


def source_files() -> list[tuple[Path, str]]:
    """Package, test, benchmark and tool files with the module names they import as."""
    files = [(p, module_name(p, PACKAGE)) for p in PACKAGE.rglob("*.py")]
    for folder in ("tests", "conformance_tests", "benchmarks", "tools"):
        files += [(p, module_name(p, REPO / folder)) for p in (REPO / folder).rglob("*.py")]
    return files


def test_no_private_name_crosses_a_module():
    modules = package_modules()
    wrong = []
    for path, name in source_files():
        for imp in imports_of(path, name, modules):
            target = owning_module(imp.target, modules)
            if target is None or target == name:
                continue
            if imp.name and is_private(imp.name):
                wrong.append(f"{path.relative_to(REPO)}:{imp.line}: {imp.name} from {target}")
            # a private module may be used by its own package only
            private_parts = [i for i, part in enumerate(target.split(".")) if is_private(part)]
            if private_parts:
                owner = ".".join(target.split(".")[:private_parts[0]])
                if not (name == owner or name.startswith(owner + ".")):
                    wrong.append(f"{path.relative_to(REPO)}:{imp.line}: private module {target}")
        wrong += private_attribute_uses(path, name, modules)
    assert not wrong, "private names used across modules:\n" + "\n".join(wrong)


def test_the_checker_sees_what_it_must(tmp_path):
    """The walker finds imports inside functions and relative ones, and skips TYPE_CHECKING."""
    pkg = tmp_path / "facecast"
    (pkg / "codec").mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "codec" / "__init__.py").write_text("")
    (pkg / "codec" / "a.py").write_text(
        "from typing import TYPE_CHECKING\n"
        "if TYPE_CHECKING:\n    from facecast.codec.b import Hidden\n"
        "def f():\n    from .b import _secret\n    import facecast.cli\n")
    (pkg / "codec" / "b.py").write_text("from facecast.codec import a\n")
    modules = {module_name(p, pkg): p for p in pkg.rglob("*.py")}
    found = imports_of(pkg / "codec" / "a.py", "facecast.codec.a", modules)
    assert {(i.target, i.name) for i in found} == {("facecast.codec.b", "_secret"),
                                                   ("facecast.cli", None)}
    assert strongly_connected({"a": {"b"}, "b": {"a"}, "c": {"a"}}) == [["a", "b"]]
    assert room("facecast.codec.fba.decoder") == "codec"
    assert RANKS[room("facecast.cli")] > RANKS[room("facecast.player.svg")]

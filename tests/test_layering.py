"""The packages import each other in one direction only (README, "Architecture").

    msgs_json  <-  sim_bridge
    msgs_json  <-  learner_nodes  <-  robot_nodes
    everything <-  socbots_tools (the tools; nothing imports them)

Read from the sources with ast (every import statement, at module level or inside a function), so an import
that only runs on some code path is caught too.
"""
from __future__ import annotations

import ast
from pathlib import Path

import pytest

from graph import REPO

PACKAGES = {
    "msgs_json": REPO / "msgs_json" / "msgs_json",
    "sim_bridge": REPO / "sim_bridge" / "sim_bridge",
    "learner_nodes": REPO / "learner_nodes" / "learner_nodes",
    "robot_nodes": REPO / "robot_nodes" / "robot_nodes",
    "socbots_tools": REPO / "scripts" / "socbots_tools" / "socbots_tools",
}
ALLOWED = {
    "msgs_json": set(),
    "sim_bridge": {"msgs_json"},
    "learner_nodes": {"msgs_json"},
    "robot_nodes": {"msgs_json", "learner_nodes"},
    "socbots_tools": {"msgs_json", "sim_bridge", "learner_nodes", "robot_nodes"},
}


def imported_names(source: str, path: str = "<source>") -> list[tuple[int, list[str]]]:
    """(line, dotted names) for every absolute import statement in ``source``, at any depth: ``import a.b`` names
    ``a.b``; ``from a import b`` names ``a`` and ``a.b`` (b may be a module)."""
    out = []
    for node in ast.walk(ast.parse(source, filename=path)):
        if isinstance(node, ast.Import):
            out.append((node.lineno, [a.name for a in node.names]))
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            out.append((node.lineno, [node.module] + [f"{node.module}.{a.name}" for a in node.names]))
    return out


def project_imports(source: str, path: str) -> list[tuple[int, str]]:
    """(line, top-level project package) for every import in ``source`` that names a project package."""
    out = []
    for line, names in imported_names(source, path):
        tops = dict.fromkeys(n.split(".")[0] for n in names)
        out += [(line, top) for top in tops if top in PACKAGES]
    return out


def layering_violations(sources: dict[str, dict[str, str]]) -> list[str]:
    """``sources``: package -> {file name: source}. One line per import that breaks the order."""
    bad = []
    for pkg, files in sources.items():
        for name, src in files.items():
            for line, target in project_imports(src, name):
                if target != pkg and target not in ALLOWED[pkg]:
                    bad.append(f"{name}:{line}: {pkg} imports {target} (allowed: "
                               f"{', '.join(sorted(ALLOWED[pkg])) or 'no project package'})")
    return bad


def _read_all() -> dict[str, dict[str, str]]:
    return {pkg: {str(p.relative_to(REPO)): p.read_text(encoding="utf-8") for p in sorted(root.rglob("*.py"))}
            for pkg, root in PACKAGES.items()}


def test_every_package_imports_only_what_the_layering_allows():
    bad = layering_violations(_read_all())
    assert not bad, "imports against the layering (README, Architecture):\n" + "\n".join(bad)


@pytest.mark.parametrize("pkg,target", [("msgs_json", "sim_bridge"), ("sim_bridge", "robot_nodes"),
                                        ("sim_bridge", "learner_nodes"), ("learner_nodes", "robot_nodes"),
                                        ("robot_nodes", "sim_bridge"), ("robot_nodes", "socbots_tools")])
def test_a_wrong_import_is_named_with_its_file_and_line(pkg, target):
    src = _read_all()
    name = next(iter(src[pkg]))
    src[pkg][name] += f"\n\ndef _late():\n    from {target}.x import y  # added by the test\n"
    bad = layering_violations(src)
    assert len(bad) == 1 and bad[0].startswith(f"{name}:") and f"{pkg} imports {target}" in bad[0], bad


def test_every_package_source_folder_exists():
    for pkg, root in PACKAGES.items():
        assert (root / "__init__.py").is_file(), f"{pkg}: no {root}/__init__.py"


def module_graph(sources: dict[str, dict[str, str]]) -> dict[str, set[str]]:
    """Module -> the project modules it imports (``from pkg import mod`` counts as importing ``pkg.mod``)."""
    mods = {}
    for pkg, files in sources.items():
        for name, _src in files.items():
            rel = Path(name).relative_to(PACKAGES[pkg].relative_to(REPO)).with_suffix("")
            parts = [pkg, *rel.parts]
            mods[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = name
    graph = {m: set() for m in mods}
    module_of = {f: m for m, f in mods.items()}
    for pkg, files in sources.items():
        for name, src in files.items():
            me = module_of[name]
            for _line, targets in imported_names(src, name):
                for t in targets:
                    if t in mods and t != me and not (mods[t].endswith("__init__.py")):
                        graph[me].add(t)
    return graph


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(m):
        state[m] = 1
        stack.append(m)
        for n in sorted(graph[m]):
            if state.get(n) == 1:
                return stack[stack.index(n):] + [n]
            if n not in state:
                found = visit(n)
                if found:
                    return found
        stack.pop()
        state[m] = 2
        return None

    for m in sorted(graph):
        if m not in state:
            found = visit(m)
            if found:
                return found
    return None


def test_no_module_imports_itself_through_others():
    cycle = find_cycle(module_graph(_read_all()))
    assert cycle is None, "import cycle: " + " -> ".join(cycle)


def test_the_cycle_finder_names_a_cycle():
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert find_cycle({"a": {"b"}, "b": set()}) is None

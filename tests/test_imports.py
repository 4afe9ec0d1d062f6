"""Import structure: no cycles among slung's modules, and ``import slung`` stays light.

The import graph is read from the source with ``ast``: every ``import``/``from ... import`` of a
slung module, at module level or inside a function (imports under ``if TYPE_CHECKING:`` are not
run and are left out). ``from slung.x import y`` is an edge to ``slung.x.y`` when that is a
module, else to ``slung.x``. A package's ``__init__`` importing its own submodules is an edge
``pkg -> pkg.sub``; a submodule importing names from its package is an edge ``pkg.sub -> pkg``
(to the ``__init__``), so the two together are a cycle.
"""

from __future__ import annotations

import ast
import os
import subprocess
import sys
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src"
HEAVY = ("gymnasium", "mujoco", "torch", "pettingzoo")


def module_files() -> dict[str, Path]:
    """Dotted module name -> file of every module under src/slung."""
    modules = {}
    for path in sorted((SRC / "slung").rglob("*.py")):
        parts = list(path.relative_to(SRC).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts.pop()
        modules[".".join(parts)] = path
    return modules


def _is_type_checking(test: ast.expr) -> bool:
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING")


def _run_time_imports(tree: ast.AST):
    """Import nodes that run (everything but the body of ``if TYPE_CHECKING:``)."""
    stack = [tree]
    while stack:
        node = stack.pop()
        if isinstance(node, ast.If) and _is_type_checking(node.test):
            stack.extend(node.orelse)
            continue
        if isinstance(node, (ast.Import, ast.ImportFrom)):
            yield node
        stack.extend(ast.iter_child_nodes(node))


def _absolute(module: str, is_package: bool, node: ast.ImportFrom) -> str:
    if not node.level:
        return node.module or ""
    base = module.split(".") if is_package else module.split(".")[:-1]
    base = base[: len(base) - (node.level - 1)]
    return ".".join(base + ([node.module] if node.module else []))


def import_graph() -> dict[str, set[str]]:
    """Module -> the slung modules it imports (module-level and function-level)."""
    files = module_files()
    graph: dict[str, set[str]] = {name: set() for name in files}
    for name, path in files.items():
        tree = ast.parse(path.read_text(), filename=str(path))
        for node in _run_time_imports(tree):
            if isinstance(node, ast.Import):
                targets = [alias.name for alias in node.names]
            else:
                base = _absolute(name, path.name == "__init__.py", node)
                targets = [f"{base}.{alias.name}" if f"{base}.{alias.name}" in files else base
                           for alias in node.names]
            for target in targets:
                while target and target not in files:  # `import slung.x.y` names slung.x.y
                    target = target.rpartition(".")[0]
                if target.startswith("slung") and target != name:
                    graph[name].add(target)
    return graph


def strongly_connected(graph: dict[str, set[str]]) -> list[list[str]]:
    """Tarjan's strongly connected components of size > 1, each sorted."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    on_stack: set[str] = set()
    stack: list[str] = []
    found = []

    def visit(node: str) -> None:
        index[node] = low[node] = len(index)
        stack.append(node)
        on_stack.add(node)
        for nxt in sorted(graph[node]):
            if nxt not in index:
                visit(nxt)
                low[node] = min(low[node], low[nxt])
            elif nxt in on_stack:
                low[node] = min(low[node], index[nxt])
        if low[node] == index[node]:
            component = []
            while True:
                member = stack.pop()
                on_stack.discard(member)
                component.append(member)
                if member == node:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    sys.setrecursionlimit(max(sys.getrecursionlimit(), 10_000))
    for node in sorted(graph):
        if node not in index:
            visit(node)
    return found


def _cycle_in(component: list[str], graph: dict[str, set[str]]) -> list[str]:
    """One cycle through the component's first module (breadth-first, shortest)."""
    start, members = component[0], set(component)
    parents = {start: None}
    queue = [start]
    while queue:
        node = queue.pop(0)
        for nxt in sorted(graph[node] & members):
            if nxt == start:
                path = [node]
                while parents[path[-1]] is not None:
                    path.append(parents[path[-1]])
                return [*reversed(path), start]
            if nxt not in parents:
                parents[nxt] = node
                queue.append(nxt)
    return component


def test_graph_reads_function_level_and_package_imports():
    graph = import_graph()
    assert "slung.planner" in graph and "slung.planner.solve" in graph
    assert "slung.envs.config" in graph["slung.envs"]  # a package importing its own submodule
    # function-level imports count: cli.main imports its sub-commands inside the function
    assert graph["slung.cli"], "slung.cli imports nothing?"


def package_graph(graph: dict[str, set[str]]) -> dict[str, set[str]]:
    """The same between slung's subpackages and top-level modules (``slung.sim``,
    ``slung.scenario``, ...); the ``slung`` facade itself, which every module sits under, is
    left out."""
    def part(module: str) -> str:
        return ".".join(module.split(".")[:2])

    packages: dict[str, set[str]] = {part(m): set() for m in graph if m != "slung"}
    for module, targets in graph.items():
        if module != "slung":
            packages[part(module)] |= {part(t) for t in targets if t != "slung" and part(t) != part(module)}
    return packages


def _cycles(graph: dict[str, set[str]]) -> list[str]:
    return [" -> ".join(_cycle_in(component, graph)) for component in strongly_connected(graph)]


def test_cycle_finder_finds_a_cycle():
    graph = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}
    assert strongly_connected(graph) == [["a", "b", "c"]]
    assert _cycles(graph) == ["a -> b -> c -> a"]


def test_no_import_cycles_between_modules():
    cycles = _cycles(import_graph())
    assert not cycles, "import cycles among slung's modules:\n" + "\n".join(cycles)


def test_no_import_cycles_between_packages():
    cycles = _cycles(package_graph(import_graph()))
    assert not cycles, "import cycles among slung's packages:\n" + "\n".join(cycles)


ENV = {**os.environ, "PYTHONPATH": str(SRC), "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}


def test_import_slung_loads_no_heavy_stack():
    done = subprocess.run([sys.executable, "-X", "importtime", "-c", "import slung, sys; print(' '.join(sys.modules))"],
                          capture_output=True, text=True, check=True, timeout=120, env=ENV)
    loaded = set(done.stdout.split())
    timed = {line.rpartition("|")[2].strip() for line in done.stderr.splitlines() if line.startswith("import time:")}
    assert "slung" in loaded and "slung" in timed
    for modules in (loaded, timed):
        heavy = sorted(m for m in modules if m.split(".")[0] in HEAVY)
        assert not heavy, f"import slung loaded {heavy[:10]}"


@pytest.mark.parametrize("code", [
    "import slung, gymnasium",   # slung first: registered when gymnasium arrives
    "import gymnasium, slung",   # gymnasium first: registered by import slung
])
def test_env_ids_registered_after_import_slung(code):
    done = subprocess.run(
        [sys.executable, "-c", f"{code}\nenv = gymnasium.make('slung/Track-v0')\n"
         "obs, _ = env.reset(seed=0)\nprint(type(env.unwrapped).__name__, obs.shape)"],
        capture_output=True, text=True, timeout=300, env=ENV)
    assert done.returncode == 0, done.stderr[-3000:]
    assert done.stdout.startswith("TrackEnv")


def test_env_ids_without_import_slung():
    done = subprocess.run(
        [sys.executable, "-c", "import gymnasium\nenv = gymnasium.make('slung.envs:slung/Reach-v0')\n"
         "print(type(env.unwrapped).__name__)\nprint(sorted(i for i in gymnasium.registry if i.startswith('slung/')))"],
        capture_output=True, text=True, timeout=300, env=ENV)
    assert done.returncode == 0, done.stderr[-3000:]
    assert done.stdout.splitlines() == ["ReachEnv", "['slung/Reach-v0', 'slung/Track-v0', 'slung/Transport-v0']"]


def test_mujoco_gl_defaulted_in_one_place():
    setters = [path.relative_to(SRC).as_posix() for path in (SRC / "slung").rglob("*.py")
               if 'environ["MUJOCO_GL"]' in path.read_text() or 'setdefault("MUJOCO_GL"' in path.read_text()]
    assert setters == ["slung/infra/gl_backend.py"]


def test_registration_hook_leaves_gymnasium_as_it_was():
    code = ("import sys, importlib.resources\nimport slung\n"
            "hooks = [type(f).__name__ for f in sys.meta_path if 'Gymnasium' in type(f).__name__]\n"
            "import gymnasium\n"
            "left = [type(f).__name__ for f in sys.meta_path if 'Gymnasium' in type(f).__name__]\n"
            "print(hooks, left, type(gymnasium.__loader__).__name__, type(gymnasium.__spec__.loader).__name__,\n"
            "      importlib.resources.files('gymnasium').joinpath('__init__.py').is_file(), 'slung/Track-v0' in gymnasium.registry)")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, env=ENV)
    assert done.returncode == 0, done.stderr[-3000:]
    assert done.stdout.split() == ["['_RegisterAfterGymnasium']", "[]", "SourceFileLoader", "SourceFileLoader", "True", "True"]

"""The user docs name only what exists: every ``slung.dotted.name`` in README.md and docs/**/*.md
imports (a module, or an attribute of one), every repository path they mention (``src/...``,
``benchmarks/x.py``, ``docs/x.md``, ``examples/x.py``, a relative link) is a file or folder of
the repository, and no file in src/, tests/ or the docs cites an issue number of a tracker the
users do not have."""

from __future__ import annotations

import ast
import importlib
import inspect
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = sorted([ROOT / "README.md", *(ROOT / "docs").rglob("*.md")])

# `slung.a.b` (not `slung/Track-v0`, not a file name such as `slung.toml`)
DOTTED = re.compile(r"(?<![\w/.-])slung(?:\.[A-Za-z_]\w*)+")
NOT_NAMES = {"slung.toml", "slung.md"}
# a path with at least one folder and a file extension, or a top-level folder of the repo
PATH = re.compile(r"(?<![\w/.:~$<{-])((?:\.\./|\./)?(?:[\w.-]+/)+[\w.-]+\.[A-Za-z0-9]{1,5})(?![\w/])")
TOP = ("src/", "tests/", "benchmarks/", "docs/", "examples/", "envs/", "policies/", "../")
# outputs the commands write, placeholders, and paths inside an installed package or elsewhere
SKIP = re.compile(r"^(out|tmp|runs|data|results|/)|\*|<|\{|~|^\.cache|site-packages|"
                  r"(?<![A-Za-z])(?!README|CHANGELOG|LICENSE|DESIGN)[A-Z]{2,}(?![a-z])|"
                  r"_scenarios/|_policies/|^[a-z]+\.[a-z]+/")


def _text(doc: Path) -> str:
    # links to other sites are not the repository's paths
    return re.sub(r"https?://\S+", "", doc.read_text(encoding="utf-8"))


def _dotted(doc: Path) -> list[str]:
    names = {m.group(0).rstrip(".") for m in DOTTED.finditer(_text(doc))}
    return sorted(n for n in names if n not in NOT_NAMES)


def _resolves(name: str) -> bool:
    """``name`` imports, and a function or class it names is defined where it says (a module
    that only imports it does not count; a package re-exporting it does)."""
    parts = name.split(".")
    for i in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:i]))
        except ModuleNotFoundError:
            continue
        for attr in parts[i:]:
            owner = obj
            if inspect.isclass(obj) and not hasattr(obj, attr):
                # an instance attribute: annotated, or set as self.attr in the class
                source = inspect.getsource(obj)
                return bool(re.search(rf"self\.{attr}\b\s*(:[^=]*)?=|^\s+{attr}\s*:", source, re.M))
            if not hasattr(obj, attr):
                try:  # a submodule not imported by its package
                    obj = importlib.import_module(f"{obj.__name__}.{attr}")
                    continue
                except (ModuleNotFoundError, AttributeError):
                    return False
            obj = getattr(obj, attr)
            if (inspect.ismodule(owner) and not hasattr(owner, "__path__")
                    and attr not in getattr(owner, "__all__", ())
                    and (inspect.isfunction(obj) or inspect.isclass(obj))
                    and obj.__module__ != owner.__name__):
                return False
        return True
    return False


# `solve.face_multipliers`, `inputs.bounds`: a name after its module's short name (any module
# of the package with that file name); `plan.` and `model.` are objects in the docs' prose
# of the package with that file name), or after its class (`Planner.solve`, `Scenario.at_time`)
MODULES: dict[str, list[str]] = {}
for _f in sorted((ROOT / "src" / "slung").rglob("*.py")):
    _mod = ".".join(_f.relative_to(ROOT / "src").with_suffix("").parts).removesuffix(".__init__")
    if _f.stem != "__init__":
        MODULES.setdefault(_f.stem, []).append(_mod)
    for _node in ast.parse(_f.read_text(encoding="utf-8")).body:
        if isinstance(_node, ast.ClassDef):
            MODULES.setdefault(_node.name, []).append(f"{_mod}.{_node.name}")
OBJECTS = {"plan", "model", "policy", "options"}
SHORT = re.compile(r"`([A-Za-z_]\w*(?:\.[A-Za-z_]\w*)+)(?:\([^`]*\))?`")


def _short(doc: Path) -> list[str]:
    names = set()
    for m in SHORT.finditer(_text(doc)):
        first = m.group(1).split(".")[0]
        if first in MODULES and first not in OBJECTS and not re.search(r"\.(py|md)$", m.group(1)):
            names.add(m.group(1))
    return sorted(names)


def _paths(doc: Path) -> list[str]:
    text = _text(doc)
    found: set[str] = set()
    for m in PATH.finditer(text):
        p = m.group(1).rstrip(".")
        p = re.sub(r"^[ab]/(?=src/|tests/|docs/|benchmarks/)", "", p)  # a diff's --- a/ and +++ b/ paths
        if SKIP.search(p):
            continue
        # a relative link ([x](design-notes/y.md)) or a repository path (`benchmarks/x.py`)
        found.add(p)
    for m in re.finditer(r"\]\(([^)#\s]+)", text):  # markdown links without an extension too
        p = m.group(1)
        if not SKIP.search(p) and not p.startswith("mailto:"):
            found.add(p)
    return sorted(found)


def _exists(doc: Path, p: str) -> bool:
    bases = [doc.parent, ROOT, ROOT / "src", ROOT / "src" / "slung"]
    return any((base / p).exists() for base in bases)


@pytest.mark.parametrize("doc", DOCS, ids=lambda d: str(d.relative_to(ROOT)))
def test_dotted_names_import(doc):
    missing = [n for n in _dotted(doc) if not _resolves(n)]
    assert not missing, f"{doc.relative_to(ROOT)} names what does not exist: {missing}"


@pytest.mark.parametrize("doc", DOCS, ids=lambda d: str(d.relative_to(ROOT)))
def test_module_qualified_names_exist(doc):
    def found(name: str) -> bool:
        first, rest = name.split(".", 1)
        return any(_resolves(f"{mod}.{rest}") for mod in MODULES[first])

    missing = [n for n in _short(doc) if not found(n)]
    assert not missing, f"{doc.relative_to(ROOT)} names what its module does not hold: {missing}"


@pytest.mark.parametrize("doc", DOCS, ids=lambda d: str(d.relative_to(ROOT)))
def test_paths_exist(doc):
    missing = [p for p in _paths(doc) if not _exists(doc, p)]
    assert not missing, f"{doc.relative_to(ROOT)} mentions files that do not exist: {missing}"


def test_docstrings_load_shipped_policies():
    # a docstring or doc that loads policies/NAME.pt names a policy the repository ships
    named = set()
    for f in [*(ROOT / "src").rglob("*.py"), *(ROOT / "examples").glob("*.py"), *DOCS]:
        named |= set(re.findall(r"policies/([\w.-]+\.pt)\b", f.read_text(encoding="utf-8")))
    missing = sorted(p for p in named if not (ROOT / "policies" / p).exists())
    assert not missing, f"policy files named but not shipped: {missing}"


ISSUE = re.compile(r"\b[Ii]ssues? #?\d+|\(#\d+\)|\bissue's\b|(?<![\w&/#])#\d{1,4}\b(?![\w-])")


def test_no_issue_numbers():
    files = [*(ROOT / "src").rglob("*.py"), *(ROOT / "tests").rglob("*.py"), *DOCS,
             ROOT / "CHANGELOG.md", *(ROOT / "policies").glob("*.md")]
    cited = []
    for f in files:
        if f == Path(__file__).resolve():
            continue
        for i, line in enumerate(f.read_text(encoding="utf-8").splitlines(), 1):
            if ISSUE.search(line):
                cited.append(f"{f.relative_to(ROOT)}:{i}: {line.strip()[:80]}")
    assert not cited, "issue numbers cited:\n" + "\n".join(cited)


def test_planner_options_table_matches_defaults():
    # docs/planner.md's options table: every key of DEFAULT_OPTIONS, each with its default
    from slung.planner.options import DEFAULT_OPTIONS

    rows = re.findall(r"^\| `(\w+)` \| ([^|]+) \|", (ROOT / "docs" / "planner.md").read_text(), re.M)
    table = {k: v.strip() for k, v in rows if k in DEFAULT_OPTIONS or not v.strip()[0].isalpha()}
    assert set(DEFAULT_OPTIONS) <= set(table), sorted(set(DEFAULT_OPTIONS) - set(table))
    for key, default in DEFAULT_OPTIONS.items():
        shown = table[key].strip("`").split()[0]
        if isinstance(default, bool):
            assert shown == str(default), (key, shown, default)
        elif isinstance(default, str):
            assert shown == f'"{default}"', (key, shown, default)
        elif isinstance(default, (int, float)):
            assert float(shown) == default, (key, shown, default)
        else:
            assert shown == repr(default), (key, shown, default)

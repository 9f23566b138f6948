"""The layers of ``retime``, and the test that every import keeps to them.

retime is built in floors, bottom to top. A module may import a module on its own floor or on
a floor below, never one above. Parts on one floor, written ``a | b``, are siblings: neither
imports the other. Within one part (a package, or the helpers of floor 1) imports are free,
but no import, anywhere, goes round in a circle. A name is a module or a package of
``retime`` (``hermite`` is everything under ``retime/hermite/``); ``__init__`` is the package
``retime`` itself, the public face.

    floor 1:  _version _lazy errors _gc _cores _memory _atomic
    floor 2:  hermite
    floor 3:  track | options
    floor 4:  measures | plan | linear_prune
    floor 5:  formats | operations
    floor 6:  results | linear_output
    floor 7:  batch
    floor 8:  cluster
    floor 9:  api | report
    floor 10: cli | blender
    floor 11: __init__ __main__

Floor 1 is what everything may use: the version, lazy imports, the error type, and the
process helpers. The Hermite module is pure numpy and knows no track. The track model and the
options both stand on it alone. The measures (numpy only) read tracks and options; a plan
reads tracks. Formats read and write tracks; operations plan them, measuring with the
measures; neither knows the other. Results hold what operations report; batches run a job
through a format and an operation; the cluster is one more executor of batches. The API
calls batches and the cluster; the report reads a file with its format, plans with ``smooth``
and shows the measures; neither knows the other. The command line calls both. The Blender
add-on runs inside Blender, not in retime: it knows only the version, and nothing imports it.

What counts as an arrow from a module to another (:func:`arrows`):

- every ``import`` and ``from ... import``, at the top, in a function or under
  ``TYPE_CHECKING`` (a type is knowledge too), relative ones resolved;
- the first argument of ``module("...")``, ``require("...")`` (:mod:`retime._lazy`) and
  ``importlib.import_module("...")`` when it is a string literal;
- every other string constant that is exactly a dotted name of a module of ``retime``
  (``"retime.formats.usd"``, or ``"retime.formats.usd.options:UsdOutput"``): the registries
  (``OPERATIONS``, ``FORMATS``, the package's lazy attributes) name their members so. A
  registry naming its members is an arrow like any other; from a package to its own members
  it stays inside the part.
"""

from __future__ import annotations

import ast
import re
import shutil
import sys
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = "retime"

#: Upward arrows that stand today and are allowed while they are being removed, each as
#: ``(importer, imported)`` with the reason. Empty: every arrow keeps to the floors.
KNOWN: dict[tuple[str, str], str] = {}

#: What the numpy-only layers may import from outside ``retime``: the standard library and
#: numpy, nothing of the report extra (scipy, plotly, matplotlib) or of a file format.
NUMPY_ONLY = ("hermite", "measures")

#: Calls whose first argument, a string literal, names a module that they import.
IMPORTING_CALLS = frozenset({"module", "require", "import_module"})


@dataclass(frozen=True)
class Arrow:
    """``source`` imports ``target`` (a module's dotted name) at ``line``, ``how``: ``import``,
    ``call`` (a lazy or importlib import by name) or ``string`` (a registry entry)."""

    source: str
    target: str
    line: int
    how: str

    def __str__(self) -> str:
        return f"{self.source} -> {self.target} (line {self.line}, {self.how})"


def modules(root: Path) -> dict[str, tuple[Path, bool]]:
    """Every module of the package under ``root``: dotted name -> (file, is a package)."""
    found = {}
    for path in sorted((root / PACKAGE).rglob("*.py")):
        parts = list(path.relative_to(root).with_suffix("").parts)
        package = parts[-1] == "__init__"
        found[".".join(parts[:-1] if package else parts)] = (path, package)
    return found


def _resolve(name: str, package: bool, node: ast.ImportFrom) -> str:
    """The absolute module of ``from [.]*X import ...`` in module ``name``."""
    if not node.level:
        return node.module or ""
    base = (name if package else name.rpartition(".")[0]).split(".")
    if node.level - 1 >= len(base):
        raise ValueError(f"{name}: relative import beyond the top package (line {node.lineno})")
    base = base[: len(base) - node.level + 1]
    return ".".join(base + ([node.module] if node.module else []))


def _called(func: ast.expr) -> str:
    if isinstance(func, ast.Name):
        return func.id
    if isinstance(func, ast.Attribute):
        return func.attr
    return ""


def arrows(name: str, source: str, package: bool, known: Iterable[str]) -> list[Arrow]:
    """Every arrow out of module ``name`` (its ``source``; ``package``: an ``__init__``),
    to any module, of ``retime`` or not. ``known`` are the modules of ``retime``: a
    ``from X import y`` where ``X.y`` is one of them is an arrow to ``X.y``, else to ``X``."""
    known = set(known)
    out: list[Arrow] = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            out += [Arrow(name, a.name, node.lineno, "import") for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = _resolve(name, package, node)
            for a in node.names:
                sub = f"{base}.{a.name}"
                out.append(Arrow(name, sub if sub in known else base, node.lineno, "import"))
        elif (
            isinstance(node, ast.Call)
            and _called(node.func) in IMPORTING_CALLS
            and node.args
            and isinstance(node.args[0], ast.Constant)
            and isinstance(node.args[0].value, str)
        ):
            out.append(Arrow(name, node.args[0].value, node.lineno, "call"))
        elif isinstance(node, ast.Constant) and isinstance(node.value, str):
            named = node.value.partition(":")[0]
            if named in known and "." in named and named != name:  # naming itself is no arrow
                out.append(Arrow(name, named, node.lineno, "string"))
    # a call's literal is also a string constant: one arrow for it
    calls = {(a.target, a.line) for a in out if a.how == "call"}
    return [a for a in out if a.how != "string" or (a.target, a.line) not in calls]


def all_arrows(root: Path) -> list[Arrow]:
    """The arrows out of every module of the package under ``root``."""
    found = modules(root)
    return [
        a
        for name, (path, package) in found.items()
        for a in arrows(name, path.read_text(encoding="utf-8"), package, found)
    ]


Floors = list[list[frozenset[str]]]


def declared_floors(doc: str) -> Floors:
    """The floors of ``doc`` (this module's docstring), bottom first: per floor its parts,
    per part its names (relative to the package)."""
    floors: Floors = []
    for number, parts in re.findall(r"^\s*floor (\d+):\s+(.+)$", doc, re.MULTILINE):
        if int(number) != len(floors) + 1:
            raise ValueError(f"floor {number} is out of order")
        floors.append([frozenset(part.split()) for part in parts.split("|")])
    return floors


def place(module: str, floors: Floors) -> tuple[int, int] | None:
    """(floor, part) of ``module``: the part that names it or the longest package holding it;
    ``None`` for a module on no floor."""
    best: tuple[int, tuple[int, int]] | None = None
    for f, parts in enumerate(floors):
        for p, names in enumerate(parts):
            for short in names:
                full = PACKAGE if short == "__init__" else f"{PACKAGE}.{short}"
                holds = module == full or (short != "__init__" and module.startswith(full + "."))
                if holds and (best is None or len(full) > best[0]):
                    best = (len(full), (f, p))
    return best[1] if best else None


def wrong_way(found: Iterable[Arrow], floors: Floors) -> list[Arrow]:
    """The arrows of ``found`` between modules of ``retime`` that run up a floor or across
    to a sibling."""
    bad = []
    for a in found:
        if not a.target.startswith(PACKAGE + ".") and a.target != PACKAGE:
            continue
        src, dst = place(a.source, floors), place(a.target, floors)
        if src is None or dst is None:
            continue  # test_every_module_has_a_floor names it
        if dst[0] > src[0] or (dst[0] == src[0] and dst[1] != src[1]):
            bad.append(a)
    return bad


def circles(found: Iterable[Arrow]) -> list[list[str]]:
    """The import circles among the modules of ``found``: every strongly connected set of
    two or more modules, and every module that imports itself (Tarjan's algorithm)."""
    graph: dict[str, set[str]] = {}
    for a in found:
        if a.target.startswith(PACKAGE):
            graph.setdefault(a.source, set()).add(a.target)
            graph.setdefault(a.target, set())
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    out: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            ring = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                ring.append(w)
                if w == v:
                    break
            if len(ring) > 1 or v in graph[v]:
                out.append(sorted(ring))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def third_party(found: Iterable[Arrow], parts: Iterable[str]) -> list[Arrow]:
    """Arrows out of the modules under ``parts`` to anything but ``retime``, the standard
    library and numpy."""
    prefixes = tuple(f"{PACKAGE}.{p}" for p in parts)
    return [
        a
        for a in found
        if a.source.startswith(prefixes)
        and a.target.split(".")[0] not in {PACKAGE, "numpy", "__future__"}
        and a.target.split(".")[0] not in sys.stdlib_module_names
    ]


FLOORS = declared_floors(__doc__ or "")


@pytest.fixture(scope="module")
def found() -> list[Arrow]:
    return all_arrows(ROOT)


def _lines(items: Iterable[object]) -> str:
    return "\n".join(f"  {x}" for x in items)


# -- the tree as it is ----------------------------------------------------------------------


def test_the_floors_are_declared() -> None:
    assert len(FLOORS) == 11
    names = [n for parts in FLOORS for part in parts for n in part]
    assert len(names) == len(set(names)), "a name on two floors"


def test_every_module_has_a_floor() -> None:
    homeless = [m for m in modules(ROOT) if place(m, FLOORS) is None]
    assert not homeless, "modules on no floor of this module's docstring:\n" + _lines(homeless)


def test_every_name_on_a_floor_is_a_module() -> None:
    found = modules(ROOT)
    for parts in FLOORS:
        for part in parts:
            for short in part:
                full = PACKAGE if short == "__init__" else f"{PACKAGE}.{short}"
                assert full in found, f"floor names {short!r}, which is no module of {PACKAGE}"


def test_no_arrow_runs_up_a_floor_or_across(found: list[Arrow]) -> None:
    bad = [a for a in wrong_way(found, FLOORS) if (a.source, a.target) not in KNOWN]
    assert not bad, "imports against the floors (this module's docstring):\n" + _lines(bad)


def test_known_allowances_still_stand(found: list[Arrow]) -> None:
    """An allowance whose arrow is gone must go too, so the list only shrinks."""
    standing = {(a.source, a.target) for a in wrong_way(found, FLOORS)}
    stale = [pair for pair in KNOWN if pair not in standing]
    assert not stale, "KNOWN allows arrows that no longer exist:\n" + _lines(stale)


def test_no_import_circle(found: list[Arrow]) -> None:
    rings = circles(found)
    assert not rings, "import circles:\n" + _lines(" <-> ".join(r) for r in rings)


def test_numpy_only_layers_import_nothing_heavier(found: list[Arrow]) -> None:
    bad = third_party(found, NUMPY_ONLY)
    assert not bad, "imports beyond the standard library and numpy:\n" + _lines(bad)


def test_the_arrows_include_lazy_and_registry_names(found: list[Arrow]) -> None:
    """The checker sees what ``ast`` alone would miss: a lazy ``module("...")``, a function's
    own import, and a registry's strings (here the tree's own, so the checker cannot
    silently stop reading them)."""
    pairs = {(a.source, a.target, a.how) for a in found}
    assert ("retime.operations.even", "retime.measures.metrics", "call") in pairs
    assert ("retime.operations", "retime.operations.even", "string") in pairs
    assert ("retime.formats", "retime.formats.usd.options", "string") in pairs
    assert ("retime.operations.reduce", "retime.hermite.fit", "call") in pairs
    assert ("retime.cli.render", "tqdm", "import") in pairs  # inside a function


# -- the checker can fail -------------------------------------------------------------------

KNOWN_MODULES = frozenset(
    {
        "retime",
        "retime.track",
        "retime.hermite",
        "retime.hermite.curve",
        "retime.hermite.rules",
        "retime.operations",
        "retime.operations.even",
        "retime.formats",
        "retime.report",
        "retime.report.model",
        "retime.measures",
        "retime.measures.metrics",
        "retime.cli",
    }
)


def _planted(name: str, source: str, package: bool = False) -> list[Arrow]:
    return wrong_way(arrows(name, source, package, KNOWN_MODULES), FLOORS)


@pytest.mark.parametrize(
    ("name", "source", "target"),
    [
        ("retime.hermite.curve", "from ..report.model import measure\n", "retime.report.model"),
        ("retime.hermite.curve", "def f():\n    from .. import cli\n", "retime.cli"),
        ("retime.track", 'from ._lazy import module\nm = module("retime.operations.even")\n',
         "retime.operations.even"),
        ("retime.track", 'import importlib\nimportlib.import_module("retime.report")\n',
         "retime.report"),
        ("retime.measures.metrics", "import retime.formats\n", "retime.formats"),
        ("retime.measures.metrics", 'TABLE = {"x": "retime.report.model:measure"}\n',
         "retime.report.model"),
        ("retime.operations.even", "from ..formats import read\n", "retime.formats"),
    ],
    ids=["from-import", "in-function", "lazy-module", "import_module", "import", "registry",
         "sibling"],
)  # fmt: skip
def test_a_planted_import_is_reported(name: str, source: str, target: str) -> None:
    bad = _planted(name, source)
    assert [a.target for a in bad] == [target]
    assert bad[0].source == name


def test_a_planted_import_in_a_copy_of_the_tree_is_reported(tmp_path: Path) -> None:
    """The same check as on the real tree, on a copy with one upward import added."""
    shutil.copytree(ROOT / PACKAGE, tmp_path / PACKAGE, ignore=shutil.ignore_patterns("*.pyc"))
    assert not [a for a in wrong_way(all_arrows(tmp_path), FLOORS) if (a.source, a.target)
                not in KNOWN]  # fmt: skip
    target = tmp_path / PACKAGE / "measures" / "curve.py"
    target.write_text(
        target.read_text(encoding="utf-8") + "\nfrom ..report.html import write_html\n",
        encoding="utf-8",
    )
    bad = wrong_way(all_arrows(tmp_path), FLOORS)
    assert [(a.source, a.target) for a in bad if (a.source, a.target) not in KNOWN] == [
        ("retime.measures.curve", "retime.report.html")
    ]
    # the measures import the report, which imports the measures: a circle too
    assert ["retime.measures.curve", "retime.report.html"] in [
        [m for m in ring if m in {"retime.measures.curve", "retime.report.html"}]
        for ring in circles(all_arrows(tmp_path))
    ]


def test_downward_and_same_part_imports_pass() -> None:
    assert not _planted("retime.report.model", "from ..measures.metrics import METRICS\n")
    assert not _planted("retime.hermite.curve", "from .rules import RULES\n")
    assert not _planted("retime.operations", 'OPS = {"even": "retime.operations.even"}\n', True)
    assert not _planted("retime.cli", "import numpy\nfrom . import report\n")


def test_a_planted_circle_is_reported() -> None:
    found = arrows("retime.hermite.curve", "from .rules import RULES\n", False, KNOWN_MODULES)
    found += arrows("retime.hermite.rules", "from . import curve\n", False, KNOWN_MODULES)
    assert circles(found) == [["retime.hermite.curve", "retime.hermite.rules"]]
    assert not wrong_way(found, FLOORS)  # a circle inside one part: only the circle check sees it


def test_a_module_that_imports_itself_is_a_circle() -> None:
    found = arrows("retime.track", "import retime.track\n", False, KNOWN_MODULES)
    assert circles(found) == [["retime.track"]]


def test_a_heavy_import_in_the_measures_is_reported() -> None:
    source = (
        "import numpy as np\nimport math\nfrom ..track import Track\n"
        'from .._lazy import module\ninterpolate = module("scipy.interpolate", extra="report")\n'
    )
    found = arrows("retime.measures.metrics", source, False, KNOWN_MODULES)
    assert [a.target for a in third_party(found, NUMPY_ONLY)] == ["scipy.interpolate"]


def test_floors_must_be_in_order() -> None:
    with pytest.raises(ValueError, match="floor 3 is out of order"):
        declared_floors("    floor 1: a\n    floor 3: b\n")

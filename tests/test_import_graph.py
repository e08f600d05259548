"""The package's import graph has no cycle, function-local imports counted, and the old paths still import."""

from __future__ import annotations

import ast
import importlib
import pathlib
import subprocess
import sys

import pytest

import mininav as mn

ROOT = pathlib.Path(mn.__file__).parent


def _modules() -> dict[str, pathlib.Path]:
    mods = {}
    for f in ROOT.rglob("*.py"):
        rel = f.relative_to(ROOT.parent).with_suffix("").parts
        mods[".".join(rel[:-1]) if rel[-1] == "__init__" else ".".join(rel)] = f
    return mods


def _edges(mods: dict[str, pathlib.Path]) -> dict[str, set[str]]:
    """``module -> modules it imports`` (anywhere in its body), within mininav.

    A package importing its own submodules in ``__init__`` is its job, not a cycle, and
    ``from .. import x`` of the root package is not an edge to the root.
    """
    edges: dict[str, set[str]] = {m: set() for m in mods}
    for m, f in mods.items():
        is_pkg = f.name == "__init__.py"
        for node in ast.walk(ast.parse(f.read_text(), str(f))):
            targets: list[str] = []
            if isinstance(node, ast.ImportFrom):
                if node.level:
                    base = m.split(".") if is_pkg else m.split(".")[:-1]
                    base = base[: len(base) - (node.level - 1)]
                    target = ".".join(base + ([node.module] if node.module else []))
                else:
                    target = node.module or ""
                targets = [target] if target in mods else []
                targets += [f"{target}.{a.name}" for a in node.names if f"{target}.{a.name}" in mods]
            elif isinstance(node, ast.Import):
                targets = [a.name for a in node.names if a.name in mods]
            for t in targets:
                if t in (m, "mininav") or (is_pkg and t.startswith(m + ".")):
                    continue
                edges[m].add(t)
    return edges


def _cycles(edges: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in edges[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in edges:
        if v not in index:
            visit(v)
    return out


def test_no_import_cycle_among_the_modules():
    mods = _modules()
    assert "mininav.filter.qp" in mods and "mininav.model.systems" in mods
    assert _cycles(_edges(mods)) == []


def test_the_cycle_finder_finds_a_cycle():
    """The check above can fail: two modules importing each other are reported."""
    edges = {"a": {"b"}, "b": {"a"}, "c": {"a"}}
    assert _cycles(edges) == [["a", "b"]]


def test_systems_never_import_certificates():
    edges = _edges(_modules())
    assert not any(t.startswith("mininav.model.certificates") for t in edges["mininav.model.systems"])
    assert "mininav.model.systems" in edges["mininav.model.certificates.quadratic"]


#: The pipeline's stages: what runs the model and the geometry, never what they import.
_STAGES = ("mininav.core",)
#: The private modules every layer may use: the package's shared argument checks and progress bars.
_SHARED_HELPERS = ("mininav._validation", "mininav._progress")


def _within(module: str, *roots: str) -> bool:
    return any(module == r or module.startswith(r + ".") for r in roots)


def _private(module: str) -> bool:
    return any(part.startswith("_") for part in module.split("."))


def _layering_violations(edges: dict[str, set[str]]) -> list[tuple[str, str]]:
    """``(importer, imported)`` pairs that break the layers of :func:`test_the_layers_hold`."""
    below = ("mininav.filter", "mininav.sim", "mininav.integrations", *_STAGES)
    out = []
    for m, targets in edges.items():
        for t in sorted(targets):
            if _within(m, "mininav.geometry", "mininav.model") and _within(t, *below):
                out.append((m, t))
            if _within(m, "mininav.integrations") and _private(t) and t not in _SHARED_HELPERS:
                out.append((m, t))
    return sorted(out)


def test_the_layers_hold():
    """The geometry and the model are the ground floor; the integrations use the public modules.

    * ``mininav.geometry`` and ``mininav.model`` (paths, obstacles, systems, certificates and their
      discretization) import neither the filter (``mininav.filter``), the simulators
      (``mininav.sim``), the integrations (``mininav.integrations``) nor a pipeline stage
      (:data:`_STAGES`: ``mininav.core``, the controller, the governor, the nominal, the safe levels,
      the sampled design and the path nominal): those are built on them, not the other way round.
    * ``mininav.integrations`` imports no private module of mininav: none whose dotted name has a
      segment starting with ``_`` (``mininav._aliases``, or a ``_x`` module inside a subpackage),
      except the package's shared helpers (:data:`_SHARED_HELPERS`): ``mininav._validation`` (the
      argument checks and their messages, used by every layer) and ``mininav._progress`` (the
      progress bars).  An integration is what a user could write against the public modules.

    Imports anywhere in a module's body count (function-local ones too); names imported from the
    package root are :func:`test_no_module_imports_names_from_the_package_root`'s business.
    """
    edges = _edges(_modules())
    assert "mininav.model.systems" in edges["mininav.model.certificates.quadratic"]  # the edges are read
    assert _layering_violations(edges) == []


def test_the_layering_check_finds_a_violation():
    """The check above can fail: each rule, broken once, is reported."""
    edges = {
        "mininav.model.discrete": {"mininav.core.governor", "mininav._validation"},
        "mininav.geometry.path": {"mininav.sim.loop", "mininav.errors"},
        "mininav.integrations.gym": {"mininav._aliases", "mininav._validation", "mininav.filter._x"},
        "mininav.integrations.control": {"mininav.core.controller"},
    }
    assert _layering_violations(edges) == [
        ("mininav.geometry.path", "mininav.sim.loop"),
        ("mininav.integrations.gym", "mininav._aliases"),
        ("mininav.integrations.gym", "mininav.filter._x"),
        ("mininav.model.discrete", "mininav.core.governor"),
    ]


def _root_name_imports(mods: dict[str, pathlib.Path]) -> list[tuple[str, str]]:
    """``(module, name)``: a name (not a submodule) a module imports from the package root.

    ``from mininav import X`` / ``from .. import X`` and ``import mininav`` (then ``mininav.X``)
    reach the name through ``mininav/__init__.py``, which imports the whole package: the cycle
    checks above do not see such a dependency.  ``__version__`` is defined in the root itself.
    """
    out = []
    for m, f in mods.items():
        if m == "mininav":
            continue
        is_pkg = f.name == "__init__.py"
        for node in ast.walk(ast.parse(f.read_text(), str(f))):
            if isinstance(node, ast.ImportFrom):
                if node.level:
                    base = m.split(".") if is_pkg else m.split(".")[:-1]
                    target = ".".join(
                        base[: len(base) - (node.level - 1)] + ([node.module] if node.module else [])
                    )
                else:
                    target = node.module or ""
                if target == "mininav":
                    out += [
                        (m, a.name)
                        for a in node.names
                        if f"mininav.{a.name}" not in mods and a.name != "__version__"
                    ]
            elif isinstance(node, ast.Import):
                out += [(m, "mininav") for a in node.names if a.name == "mininav"]
    return sorted(out)


def test_no_module_imports_names_from_the_package_root():
    """Each module (the tools included) imports what it uses from the module that defines it.

    A tool that does ``import mininav as mn; mn.X`` or ``from ... import X`` runs back up the graph
    through the root package; the cycle check (``test_no_import_cycle_among_the_modules``, the
    same as ``../shared/tools/import_cycles.py``) does not count the root, so this test does.
    """
    mods = _modules()
    assert _root_name_imports(mods) == []


def test_the_root_import_check_finds_one(tmp_path):
    (tmp_path / "a.py").write_text("from . import PathFollowingController, scenarios, __version__\n")
    (tmp_path / "b.py").write_text("def f():\n    import mininav\n    return mininav.tune\n")
    (tmp_path / "c.py").write_text("from ..model.systems import DoubleIntegrator\n")
    (tmp_path / "scenarios.py").write_text("")
    mods = {"mininav": tmp_path / "__init__.py", "mininav.scenarios": tmp_path / "scenarios.py"}
    mods |= {f"mininav.{n}": tmp_path / f"{n}.py" for n in "abc"}
    mods["mininav.tools.c"] = mods.pop("mininav.c")
    assert _root_name_imports(mods) == [("mininav.a", "PathFollowingController"), ("mininav.b", "mininav")]


@pytest.mark.parametrize(
    "old, new",
    [
        ("mininav.systems", "mininav.model.systems"),
        ("mininav.certificates", "mininav.model.certificates"),
        ("mininav.simulate", "mininav.sim.continuous"),
        ("mininav.sampled", "mininav.sim.sampled"),
        ("mininav.batch", "mininav.filter.batch"),
        ("mininav.sweep", "mininav.tools.sweep"),
        ("mininav.bench", "mininav.tools.bench"),
        ("mininav.cli", "mininav.tools.cli"),
        ("mininav.controller", "mininav.core.controller"),
        ("mininav.governor", "mininav.core.governor"),
        ("mininav.safety", "mininav.core.safety"),
        ("mininav.sampled_design", "mininav.core.sampled"),
        ("mininav.nominals", "mininav.core.path_nominal"),
        ("mininav.filter.core", "mininav.filter.qp"),
        ("mininav.control_batch", "mininav.core.controller"),
        ("mininav.sampled_batch", "mininav.core.sampled"),
    ],
)
def test_the_old_import_paths_resolve_to_the_new_homes(old, new):
    assert importlib.import_module(old) is importlib.import_module(new)
    assert importlib.import_module(new).__name__ == new


def test_public_namespaces_right_after_import():
    """In a fresh interpreter: ``mn.batch`` and ``mn.sweep`` work without further imports."""
    probe = (
        "import mininav as mn\n"
        "import mininav.simulate, mininav.sweep, mininav.bench\n"
        "assert callable(mn.batch.filter_batch)\n"
        "assert mn.sweep.__module__ == 'mininav.tools.sweep' and callable(mn.sweep)\n"
        "assert mn.simulate.__module__ == 'mininav.sim.continuous' and callable(mn.simulate)\n"
        "assert mn.certificates.UnicycleCertificate is mn.UnicycleCertificate\n"
        "import sys; assert 'mininav.tools.bench' in sys.modules\n"
        "print('ok')\n"
    )
    res = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=60)
    assert res.returncode == 0, res.stderr
    assert res.stdout.strip() == "ok"


def test_import_mininav_does_not_load_the_tooling():
    probe = (
        "import sys, mininav\n"
        "print('mininav.tools.bench' in sys.modules, 'mininav.tools.cli' in sys.modules)\n"
    )
    res = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=60)
    assert res.returncode == 0, res.stderr
    assert res.stdout.split() == ["False", "False"]


def test_import_mininav_changes_no_global_state_and_loads_no_tool():
    """``import mininav`` leaves sys.stdout alone and loads none of mininav.tools (DESIGN.md); the
    tools' names at the root load on first use, and the stdout guard arrives with the first solve."""
    probe = (
        "import sys\n"
        "before, meta = sys.stdout, list(sys.meta_path)\n"
        "import mininav as mn\n"
        "assert sys.stdout is before, sys.stdout\n"
        "tools = sorted(m for m in sys.modules if m.startswith('mininav.tools'))\n"
        "assert not tools, tools\n"
        "assert mn.tune.__module__ == 'mininav.tools.tune' and mn.TuneResult.__name__ == 'TuneResult'\n"
        "import mininav.sweep\n"
        "assert callable(mn.sweep) and mn.sweep.__module__ == 'mininav.tools.sweep'\n"
        "import numpy as np\n"
        "f = mn.MinimallyInvasiveFilter(mn.DoubleIntegrator(), solver='osqp')\n"
        "f.solve(np.array([1.0, 0.0, 0.0, 0.0]), np.zeros(2), np.array([5.0, 0.0]))\n"
        "from mininav.solvers.quiet import StdoutGuard\n"
        "assert isinstance(sys.stdout, StdoutGuard) and sys.stdout.stream is before\n"
        "print('ok')\n"
    )
    res = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=60)
    assert res.returncode == 0, res.stderr
    assert res.stdout.strip() == "ok"


@pytest.mark.parametrize(
    "module",
    sorted(
        ".".join(p.relative_to(ROOT.parent).with_suffix("").parts).removesuffix(".__init__")
        for p in (ROOT / "tools").rglob("*.py")
    ),
)
def test_every_tool_module_imports_on_its_own(module):
    """Each module under mininav/tools imports in a fresh interpreter (none relies on another load)."""
    res = subprocess.run(
        [sys.executable, "-c", f"import {module}"], capture_output=True, text=True, timeout=60
    )
    assert res.returncode == 0, res.stderr


#: Private names of the standard library and of named tuples that a module may use.
_ALLOWED_PRIVATE = {"sys._getframe", "_replace", "_asdict", "_fields", "_make"}


def _private_reads(source: str) -> list[str]:
    """``obj._name`` reads in ``source`` whose ``obj`` is not ``self`` or ``cls``: others' privates."""
    out = []
    tree = ast.parse(source)
    # An alternative constructor builds its own instance (``out = cls.__new__(cls)``) and may set it up.
    built = {
        t.id
        for node in ast.walk(tree)
        if isinstance(node, ast.Assign)
        and isinstance(node.value, ast.Call)
        and isinstance(node.value.func, ast.Attribute)
        and node.value.func.attr == "__new__"
        for t in node.targets
        if isinstance(t, ast.Name)
    }
    for node in ast.walk(tree):
        if not (
            isinstance(node, ast.Attribute) and node.attr.startswith("_") and not node.attr.startswith("__")
        ):
            continue
        if isinstance(node.value, ast.Name) and node.value.id in ("self", "cls", *built):
            continue
        text = ast.unparse(node)
        if node.attr in _ALLOWED_PRIVATE or text in _ALLOWED_PRIVATE:
            continue
        out.append(text)
    return out


def test_no_module_reads_another_objects_private_members():
    """Each stage owns its state: no module of the package reads ``other._x`` (DESIGN.md, the layout)."""
    found = {m: _private_reads(f.read_text()) for m, f in _modules().items()}
    assert {m: r for m, r in found.items() if r} == {}


def test_the_private_read_check_finds_one():
    src = "def f(ctrl, self):\n    a = ctrl._design\n    b = self._own\n    c = out._replace(u=1)\n"
    assert _private_reads(src) == ["ctrl._design"]
    built = "def g(cls):\n    out = cls.__new__(cls)\n    out._x = 1\n    other._y = 2\n"
    assert _private_reads(built) == ["other._y"]  # an alternative constructor sets up its own instance

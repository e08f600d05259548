"""Meta-tests that keep the public interface honest (after python-control's).

* every name of DESIGN.md's public interface (listed here) exists and is exported in ``mininav.__all__``;
* every public callable and class, and every public method, has a docstring;
* unknown keyword arguments to the public constructors raise ``TypeError``.
"""

from __future__ import annotations

import inspect
import re
from pathlib import Path

import numpy as np
import pytest

import mininav as mn

#: The contract of DESIGN.md ("Public interface"), kept here so that the test runs inside the repository:
#: top-level names, and attributes they must have.  Names of the contract still being added (the maps,
#: planning, tuning and batch issues) join this list when they land.
DESIGN_NAMES = [
    "DoubleIntegrator",
    "Unicycle",
    "ExtendedUnicycle",
    "ControlAffineSystem",
    "LinearSystem",
    "Certificate",
    "Path",
    "Circles",
    "PathFollowingController",
    "simulate",
    "Trajectory",
    "scenarios",
    "MinimallyInvasiveFilter",
    "available_solvers",
    "MininavError",
    "StepInfo",
    "tune",
]
DESIGN_ATTRIBUTES = {
    "DoubleIntegrator": ["f", "g", "h"],
    "Certificate": ["system", "certified", "evaluate", "radial_level"],
    "Path": ["polyline", "paper", "length", "endpoint"],
    "Circles": ["distance", "centers", "radii", "dim", "inflate", "__or__"],
    "PathFollowingController": ["step"],
    "MinimallyInvasiveFilter": ["solve"],
    "Trajectory": ["t", "x", "z", "tau", "u", "clearance", "final_error"],
    "StepInfo": ["status", "active", "slack", "solve_time", "fallback", "V", "d"],
    "scenarios": ["paper", "random_scene", "Scenario"],
}


def test_design_names_are_exported():
    for name in DESIGN_NAMES:
        assert name in mn.__all__, f"{name} is in DESIGN.md's interface but not in mininav.__all__"
        assert hasattr(mn, name)


def test_design_attributes_exist():
    path = mn.Path.paper()
    traj = mn.simulate(
        mn.scenarios.paper("double_integrator").controller(solver=None),
        mn.scenarios.paper("double_integrator").x0,
        0.05,
    )
    _, _, info = mn.scenarios.paper("double_integrator").controller().step(0.0, np.zeros(4), 0.0)
    objects = {
        "DoubleIntegrator": mn.DoubleIntegrator(),
        "Certificate": mn.Certificate,
        "MinimallyInvasiveFilter": mn.MinimallyInvasiveFilter,
        "Path": path,
        "Circles": mn.scenarios.paper_obstacles(),
        "Trajectory": traj,
        "StepInfo": info,
        "PathFollowingController": mn.PathFollowingController,
        "scenarios": mn.scenarios,
    }
    for name, attrs in DESIGN_ATTRIBUTES.items():
        for attr in attrs:
            assert hasattr(objects[name], attr), f"{name}.{attr} (DESIGN.md) is missing"
    scene = mn.scenarios.paper("double_integrator")
    for field in ("system", "path", "obstacles", "x0", "t_final", "certificate"):
        assert hasattr(scene, field)


def _public_members():
    for name in mn.__all__:
        if name.startswith("__"):
            continue
        obj = getattr(mn, name)
        yield name, obj
        if inspect.isclass(obj):
            for attr, member in vars(obj).items():
                if attr.startswith("_"):
                    continue
                if callable(member) or isinstance(member, (property, classmethod, staticmethod)):
                    yield f"{name}.{attr}", getattr(obj, attr)
    for name in mn.scenarios.__all__:
        yield f"scenarios.{name}", getattr(mn.scenarios, name)


def test_every_public_name_has_a_docstring():
    missing = []
    for qualname, obj in _public_members():
        if isinstance(obj, (str, tuple, dict, int, float)):
            continue  # constants
        doc = inspect.getdoc(obj)
        if not doc or not doc.strip():
            missing.append(qualname)
    assert not missing, f"public names without a docstring: {missing}"


DI = mn.DoubleIntegrator()
_PATH, _OBS = mn.Path.paper(), mn.scenarios.paper_obstacles()
CONSTRUCTORS = [
    ("DoubleIntegrator", lambda **kw: mn.DoubleIntegrator(**kw)),
    ("Unicycle", lambda **kw: mn.Unicycle(**kw)),
    ("ExtendedUnicycle", lambda **kw: mn.ExtendedUnicycle(**kw)),
    (
        "ControlAffineSystem",
        lambda **kw: mn.ControlAffineSystem(
            f=lambda x: np.zeros(2), g=lambda x: np.ones((2, 1)), h=lambda x: x, n=2, m=1, p=2, **kw
        ),
    ),
    ("LinearSystem", lambda **kw: mn.LinearSystem(np.zeros((2, 2)), np.eye(2), np.eye(2), **kw)),
    ("Path.polyline", lambda **kw: mn.Path.polyline([[0, 0], [1, 1]], **kw)),
    ("Circles", lambda **kw: mn.Circles([[1, 1]], [0.2], **kw)),
    ("PathFollowingController", lambda **kw: mn.PathFollowingController(DI, _PATH, _OBS, **kw)),
    ("MinimallyInvasiveFilter", lambda **kw: mn.MinimallyInvasiveFilter(DI, **kw)),
    ("QuadraticCertificate.lqr", lambda **kw: mn.QuadraticCertificate.lqr(DI, **kw)),
    ("UnicycleCertificate", lambda **kw: mn.UnicycleCertificate(**kw)),
    ("ExtendedUnicycleCertificate", lambda **kw: mn.ExtendedUnicycleCertificate(**kw)),
    ("Governor", lambda **kw: mn.Governor(10.0, 1.0, **kw)),
    (
        "simulate",
        lambda **kw: mn.simulate(
            mn.PathFollowingController(DI, _PATH, _OBS, solver=None), np.zeros(4), 0.05, **kw
        ),
    ),
    ("scenarios.paper", lambda **kw: mn.scenarios.paper("double_integrator", **kw)),
    ("scenarios.random_scene", lambda **kw: mn.scenarios.random_scene(0, **kw)),
]


@pytest.mark.parametrize("make", [c[1] for c in CONSTRUCTORS], ids=[c[0] for c in CONSTRUCTORS])
def test_constructors_work_and_reject_unknown_keywords(make):
    make()  # the valid call works
    with pytest.raises(TypeError, match="unexpected keyword argument 'no_such_option'"):
        make(no_such_option=1)


def test_misspelled_keyword_is_not_swallowed():
    """A typo of a real option (solver -> solvr) must not be silently ignored."""
    with pytest.raises(TypeError, match="solvr"):
        mn.PathFollowingController(DI, _PATH, _OBS, solvr="osqp")
    with pytest.raises(TypeError, match="t_finale"):
        mn.simulate(mn.PathFollowingController(DI, _PATH, _OBS, solver=None), np.zeros(4), t_finale=1.0)


def test_errors_derive_from_the_matching_builtin():
    assert issubclass(mn.InvalidArgumentError, mn.MininavError) and issubclass(
        mn.InvalidArgumentError, ValueError
    )
    assert issubclass(mn.InfeasibleError, ValueError)
    assert issubclass(mn.SolverNotInstalledError, ValueError)
    assert issubclass(mn.SolverError, mn.MininavError) and issubclass(mn.SolverError, RuntimeError)
    assert issubclass(mn.OutsideTubeWarning, mn.MininavWarning) and issubclass(mn.MininavWarning, UserWarning)


ROOT = Path(__file__).resolve().parents[1]


def _extras_table() -> dict[str, str]:
    """Getting started's table of extras: name -> what the row says it installs."""
    page = (ROOT / "docs" / "pages" / "getting-started.md").read_text()
    section = page.split("## Extras", 1)[1].split("\n## ", 1)[0]
    return {m[1]: m[2] for m in re.finditer(r"^\| `([\w-]+)` \| (.*?) \|", section, re.M)}


def test_the_docs_table_of_extras_is_pyproject_s():
    """Every extra of pyproject.toml (read now, so a new one shows) has its row, naming what it installs."""
    try:
        import tomllib
    except ImportError:  # Python 3.10
        tomllib = pytest.importorskip("tomli")
    extras = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["optional-dependencies"]
    table = _extras_table()
    assert sorted(table) == sorted(extras), "getting-started.md's extras table and pyproject.toml differ"
    for name, requirements in extras.items():
        if "..." in table[name]:
            continue  # the row abbreviates a long list
        for req in requirements:
            package = re.match(r"[A-Za-z0-9_.-]+", req)[0]
            inner = re.search(r"\[(.*?)\]", req) if package == "mininav" else None
            for word in inner[1].split(",") if inner else [package]:
                assert word.lower() in table[name].lower(), f"the row of {name!r} does not name {word!r}"

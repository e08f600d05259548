"""The documentation's code runs, and each example's quick mode runs and writes its PNG.

Every ```python block of a docs page runs, in order, in one namespace per page
(as a reader would paste them); the blocks assert what they claim (no
collision, convergence, agreement between solvers).  The examples are run in
their quick mode, in a subprocess, as ``python examples/NAME.py --quick``.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("matplotlib")

ROOT = Path(__file__).resolve().parents[1]
PAGES = ROOT / "docs" / "pages"
EXAMPLES = ROOT / "examples"
_BLOCK = re.compile(r"^```python\n(.*?)^```", re.S | re.M)


def _pages():
    return sorted(p for p in PAGES.rglob("*.md") if _BLOCK.search(p.read_text()))


def test_there_is_documentation_code_to_run():
    assert len(_pages()) >= 6


@pytest.mark.parametrize("page", _pages(), ids=lambda p: str(p.relative_to(PAGES)))
def test_docs_code_runs(page, tmp_path, monkeypatch):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    monkeypatch.chdir(tmp_path)  # figures the snippets write land here
    namespace: dict = {"__name__": "__docs__"}
    for k, block in enumerate(_BLOCK.findall(page.read_text())):
        code = compile(block, f"{page.name}[block {k}]", "exec")
        exec(code, namespace)  # noqa: S102 - running our own documentation
    plt.close("all")
    for png in tmp_path.glob("*.png"):
        assert png.stat().st_size > 10_000, f"{png.name} looks empty"


EXAMPLE_FILES = [
    "double_integrator",
    "extended_unicycle",
    "wrap_nominal",
    "custom_system",
    "compare_solvers",
    "sampled_dt",
    "office_map",
    "warehouse",
    "laser_scan",
    "gym_shield",
    "control_lqr",
    "mpc_shield",
]


def test_every_example_is_listed():
    assert sorted(p.stem for p in EXAMPLES.glob("*.py")) == sorted(EXAMPLE_FILES)


@pytest.mark.slow
@pytest.mark.parametrize("name", EXAMPLE_FILES)
def test_example_quick_mode_writes_png(name, tmp_path):
    """Opt-in (``-m slow``): .ci/extra runs every example's quick mode anyway."""
    out = tmp_path / f"{name}.png"
    env = dict(os.environ, MPLBACKEND="Agg")
    run = subprocess.run(
        [sys.executable, str(EXAMPLES / f"{name}.py"), "--quick", "--out", str(out)],
        capture_output=True,
        text=True,
        env=env,
        timeout=300,
    )
    assert run.returncode == 0, run.stdout + run.stderr
    assert out.stat().st_size > 10_000

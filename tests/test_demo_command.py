"""The README's headline command, ``mininav demo``, run as users run it: the installed script."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys


def _mininav() -> list[str]:
    """The ``mininav`` console script installed beside this interpreter (else ``python -m mininav``)."""
    script = shutil.which("mininav", path=os.path.dirname(sys.executable))
    return [script] if script else [sys.executable, "-m", "mininav"]


def _run(*args: str) -> subprocess.CompletedProcess:
    env = dict(os.environ, MPLBACKEND="Agg")
    return subprocess.run([*_mininav(), *args], capture_output=True, text=True, timeout=60, env=env)


def test_mininav_demo_converges_without_collision():
    out = _run("demo")
    assert out.returncode == 0, out.stdout + out.stderr
    text = out.stdout
    assert text.startswith("mininav demo: double_integrator on the paper's scene"), text
    converged = re.search(
        r"converged \(\|z - s\*\| < ([\d.e-]+)\): (yes|no)\s+\(final error ([\d.e+-]+)\)", text
    )
    assert converged, text
    tol, verdict, error = float(converged[1]), converged[2], float(converged[3])
    assert tol == 0.01 and verdict == "yes" and error < tol, text
    clearance = re.search(r"min clearance:\s+(-?[\d.]+)\s+\(no collision\)", text)
    assert clearance and float(clearance[1]) > 0, text
    reached = re.search(r"time to reach the goal:\s+([\d.]+) s", text)
    assert reached and 0 < float(reached[1]) < 60, text
    assert re.search(r"safe tube V <= d:\s+held", text), text
    assert re.search(r"fallbacks:\s+0\n", text), text
    assert out.stderr == "", out.stderr


def test_mininav_help_lists_the_commands():
    out = _run("--help")
    assert out.returncode == 0, out.stderr
    for command in ("demo", "bench"):
        assert command in out.stdout

"""The ``mininav`` command's help, version and messages, as a terminal shows them."""

from __future__ import annotations

import re

import pytest

import mininav as mn
from mininav.tools.bench import _FULL, _QUICK
from mininav.tools.cli import main

#: reST that a terminal shows raw: double backquotes and roles such as :func:`x`.
_REST = re.compile(r"``|:[a-z]+(?::[a-z]+)?:`")


def _help(capsys, *argv: str) -> str:
    with pytest.raises(SystemExit) as done:
        main([*argv, "--help"])
    assert done.value.code == 0
    return capsys.readouterr().out


@pytest.mark.parametrize("command", [(), ("demo",), ("bench",), ("navigate",)], ids=lambda c: " ".join(c))
def test_help_has_no_rest_markup(capsys, command):
    text = _help(capsys, *command)
    assert text.startswith("usage: mininav")
    assert not _REST.search(text), _REST.search(text) and text


def test_version_prints_the_package_version(capsys):
    with pytest.raises(SystemExit) as done:
        main(["--version"])
    assert done.value.code == 0
    assert capsys.readouterr().out == f"mininav {mn.__version__}\n"


def test_bench_quick_help_says_what_it_measures_not_a_time(capsys):
    text = " ".join(_help(capsys, "bench").split())
    quick = text.split("--quick", 2)[2].split("--json")[0]  # the option's own help (after the usage line)
    assert f"{_QUICK['qps']} QPs" in quick and f"{_FULL['qps']} QPs" in quick, quick
    assert f"{_QUICK['random_scenes']} random" in quick, quick
    assert not re.search(r"under \d|\d+ ?s\b", quick), quick


@pytest.mark.parametrize(
    ("doc", "plain"),
    [
        ("``mininav demo``", "mininav demo"),
        ("see :func:`mininav.simulate`.", "see mininav.simulate."),
        ("(:attr:`~mininav.Trajectory.broken` empty)", "(broken empty)"),
        (":data:`the default <DEFAULT_DT>`", "the default"),
        (":py:meth:`Path.project`", "Path.project"),
        ("plain text, *stars* and a `single` quote", "plain text, *stars* and a `single` quote"),
    ],
)
def test_plain_text_drops_rest_roles_and_literals(doc, plain):
    from mininav.tools.cli import _plain_text

    assert _plain_text(doc) == plain


def test_navigate_names_a_missing_map_once(capsys, tmp_path):
    missing = str(tmp_path / "no-such-map.yaml")
    assert main(["navigate", missing, "--start", "1", "1", "--goal", "2", "2"]) == 2
    out = capsys.readouterr().out
    assert out.count(missing) == 1 and "not found" in out, out
    assert main(["navigate", missing]) == 2  # without --start and --goal the missing file comes first
    out = capsys.readouterr().out
    assert out.count(missing) == 1 and "not found" in out, out


@pytest.mark.parametrize(
    ("system", "pair"),
    [
        ("double_integrator", "the paper's pair, scene.certificate"),
        ("extended_unicycle", "the system's default"),
    ],
)
def test_demo_says_which_certificate_it_runs(capsys, system, pair):
    main(["demo", "--system", system, "--t-final", "0.2"])
    line = next(ln for ln in capsys.readouterr().out.splitlines() if "certificate:" in ln)
    assert pair in line, line

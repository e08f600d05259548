"""The documentation's code runs and prints what the page says it prints; each example's quick mode runs.

Every ```python block of a docs page (and of the README) runs, in order, in one namespace per page
(as a reader would paste them); the blocks assert what they claim (no collision, convergence,
agreement between solvers).  A block's documented output is checked against what it prints:

* a ```text block right after a ```python block (nothing but blank lines between them) is the
  block's whole standard output;
* otherwise, ``# -> ...`` comments in the block are its printed lines, one comment a line, in order;
* a ```text block right after a ```bash block holding one ``mininav ...`` command is that command's
  output (run in-process, ``mininav.tools.cli.main``).

The comparison (:func:`output_problems`) is the text with whitespace runs alike and ``...`` matching
anything, and each documented number equal to the printed one to the digits documented: ``0.361``
matches a printed 0.360 to 0.362 (one unit of its last digit either way), an integer exactly.  A
``print(...)`` whose trailing comment holds a number (or True, False, None) but no ``->`` is refused:
a value shown next to a print is the output it claims, so it is checked.

The examples are run in their quick mode, in a subprocess, as ``python examples/NAME.py --quick``.
"""

from __future__ import annotations

import os
import re
import shlex
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

pytest.importorskip("matplotlib")

ROOT = Path(__file__).resolve().parents[1]
PAGES = ROOT / "docs" / "pages"
EXAMPLES = ROOT / "examples"
README = ROOT / "README.md"
_FENCE = re.compile(r"^```([\w-]*)[ \t]*\n(.*?)^```[ \t]*$", re.S | re.M)
_ARROW = re.compile(r"#\s*->[ \t]?(.*)$", re.M)
_NUMBER = r"[-+]?(?:\d+\.\d*|\.\d+|\d+)(?:[eE][-+]?\d+)?"
_TOKEN = re.compile(rf"(?P<dots>\.\.\.)|(?P<num>{_NUMBER})|(?P<space>\s+)|(?P<text>.)", re.S)


@dataclass(frozen=True)
class DocBlock:
    """One runnable fence of a page: its language, code, documented output (None: not documented)."""

    lang: str
    code: str
    expected: str | None
    line: int


def doc_blocks(text: str) -> list[DocBlock]:
    """The ```python blocks of ``text``, and the ```bash blocks of one ``mininav`` command followed
    by their output, each with its documented output."""
    fences = list(_FENCE.finditer(text))
    blocks = []
    for i, m in enumerate(fences):
        lang, body = m[1], m[2]
        nxt = fences[i + 1] if i + 1 < len(fences) else None
        after = (
            nxt[2]
            if nxt is not None and nxt[1] == "text" and not text[m.end() : nxt.start()].strip()
            else None
        )
        line = text.count("\n", 0, m.start()) + 1
        if lang == "python":
            arrows = _ARROW.findall(body)
            if arrows and after is not None:
                raise AssertionError(
                    f"line {line}: a block documents its output twice (# -> and a text block)"
                )
            blocks.append(DocBlock("python", body, "\n".join(arrows) if arrows else after, line))
        elif lang == "bash" and after is not None:
            commands = [ln for ln in body.splitlines() if ln.strip() and not ln.lstrip().startswith("#")]
            if len(commands) == 1 and commands[0].split()[0] == "mininav":
                blocks.append(DocBlock("mininav", commands[0], after, line))
    return blocks


def _squeeze(s: str) -> str:
    s = re.sub(r"([\[(])\s+", r"\1", s.strip())
    return re.sub(r"\s+([\])])", r"\1", s)


def _unit(literal: str) -> float:
    """One unit of the last digit of a number as written (0 for an integer or ``21.``: they match exactly)."""
    mantissa, _, exponent = literal.lower().partition("e")
    if ("." not in mantissa and not exponent) or mantissa.endswith("."):
        return 0.0  # numpy prints "21." for 21.0 exactly
    decimals = len(mantissa.partition(".")[2])
    return 10.0 ** (int(exponent or 0) - decimals)


def output_problems(expected: str, printed: str) -> list[str]:
    """What differs between a documented output and the printed one (empty: they agree).

    The text must match with any run of whitespace alike and ``...`` standing for anything; each
    documented number must equal the printed one within one unit of its last documented digit.
    """
    pattern, numbers = [], []
    for tok in _TOKEN.finditer(_squeeze(expected)):
        if tok["dots"]:
            pattern.append(".*?")
        elif tok["num"]:
            pattern.append(f"({_NUMBER})")
            numbers.append(tok["num"])
        elif tok["space"]:
            pattern.append(r"\s+")
        else:
            pattern.append(re.escape(tok["text"]))
    match = re.fullmatch("".join(pattern), _squeeze(printed), re.S)
    if match is None:
        return [
            "the printed text differs from the documented one\n"
            f"--- documented:\n{expected}\n--- printed:\n{printed}"
        ]
    problems = []
    for k, doc in enumerate(numbers):
        got = match[k + 1]
        if abs(float(got) - float(doc)) > _unit(doc) * (1 + 1e-9) + 1e-300:
            problems.append(f"documented {doc}, printed {got}")
    if problems:
        problems.append(f"--- printed:\n{printed}")
    return problems


def _documents():
    pages = sorted(
        p for p in PAGES.rglob("*.md") if any(b.lang == "python" for b in doc_blocks(p.read_text()))
    )
    return [*pages, README]


def _name(p: Path) -> str:
    return str(p.relative_to(PAGES)) if p.is_relative_to(PAGES) else p.name


def test_there_is_documentation_code_to_run():
    assert len(_documents()) >= 7


@pytest.mark.parametrize("page", _documents(), ids=_name)
def test_docs_code_runs(page, tmp_path, monkeypatch, capsys):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from mininav.tools.cli import main

    monkeypatch.chdir(tmp_path)  # figures the snippets write land here
    namespace: dict = {"__name__": "__docs__"}
    wrong = []
    for block in doc_blocks(page.read_text()):
        capsys.readouterr()
        if block.lang == "python":
            exec(compile(block.code, f"{page.name}[line {block.line}]", "exec"), namespace)  # noqa: S102
        else:
            try:
                status = main(shlex.split(block.code)[1:])
            except SystemExit as done:  # --help, --version
                status = done.code or 0
            assert status == 0, f"{page.name}, line {block.line}: `{block.code}` exited with {status}"
        printed = capsys.readouterr().out
        if block.expected is not None:
            wrong += [
                f"{page.name}, block at line {block.line}: {p}"
                for p in output_problems(block.expected, printed)
            ]
    plt.close("all")
    for png in tmp_path.glob("*.png"):
        assert png.stat().st_size > 10_000, f"{png.name} looks empty"
    assert not wrong, "\n".join(wrong)


_COMMENTED_PRINT = re.compile(r"^\s*print\(.*#(?!\s*->)(.*(?:\d|\bTrue\b|\bFalse\b|\bNone\b).*)$", re.M)


@pytest.mark.parametrize("page", _documents(), ids=_name)
def test_numbers_beside_prints_are_checked_outputs(page):
    """A number (or True, False, None) in a print's comment is a claimed output: it must be a checked
    ``# ->`` comment."""
    loose = [
        f"line {b.line}: {m[0].strip()}"
        for b in doc_blocks(page.read_text())
        if b.lang == "python"
        for m in _COMMENTED_PRINT.finditer(b.code)
    ]
    assert not loose, "write these outputs as '# -> ...' (checked) or drop the number:\n" + "\n".join(loose)


@pytest.mark.parametrize(
    ("documented", "printed"),
    [
        ("True True", "True True\n"),
        ("0.361 20.6", "0.361 20.6\n"),
        ("0.361 20.6", "0.3612 20.64\n"),  # to the digits documented
        ("min clearance 0.189 m", "min clearance   0.1895 m\n"),
        ("[0.5 -1.2]", "[ 0.5 -1.2 ]\n"),
        ("(50, 7, 4)", "(50, 7, 4)\n"),
        ("wall time ... s", "wall time 1.73 s\n"),
        ("a\n...\nz", "a\nb 1\nc 2\nz\n"),
        ("3.6e-15", "3.58e-15"),
    ],
)
def test_output_check_accepts_what_agrees(documented, printed):
    assert output_problems(documented, printed) == []


@pytest.mark.parametrize(
    ("documented", "printed", "match"),
    [
        ("~11.4 s", "6.06 s\n", "differs"),  # not a printed form
        ("11.4", "6.0611\n", "documented 11.4, printed 6.0611"),
        ("0.361", "0.363\n", "documented 0.361, printed 0.363"),
        ("fallbacks: 0", "fallbacks: 1\n", "documented 0, printed 1"),  # integers exactly
        ("True True", "True False\n", "differs"),
        ("0.5", "", "differs"),
        ("[21. 3.]", "[21.5 3.]\n", "documented 21., printed 21.5"),
    ],
)
def test_output_check_refuses_what_does_not(documented, printed, match):
    problems = output_problems(documented, printed)
    assert problems and re.search(match, problems[0])


def test_doc_blocks_pair_each_block_with_its_output():
    page = (
        "```python\nprint(1)\n```\n\n```text\n1\n```\n"
        "```python\nprint(2)  # -> 2\nprint('x')  # -> x\n```\n"
        "```python\nprint(3)\n```\nprose\n```text\nnot its output\n```\n"
        "```bash\nmininav --version\n```\n```text\nmininav 0.2.0\n```\n"
        "```bash\npip install . && mininav demo\n```\n```text\nnot run\n```\n"
    )
    blocks = doc_blocks(page)
    assert [(b.lang, b.expected) for b in blocks] == [
        ("python", "1\n"),
        ("python", "2\nx"),
        ("python", None),
        ("mininav", "mininav 0.2.0\n"),
    ]
    with pytest.raises(AssertionError, match="twice"):
        doc_blocks("```python\nprint(1)  # -> 1\n```\n```text\n1\n```\n")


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
    "ppo_shield",
]

#: Examples needing the rl extra (Stable-Baselines3, PyTorch; not in test): without it they skip, saying why.
NEEDS_RL = {"ppo_shield"}


def test_every_example_is_listed():
    assert sorted(p.stem for p in EXAMPLES.glob("*.py")) == sorted(EXAMPLE_FILES)


@pytest.mark.slow
@pytest.mark.parametrize("name", EXAMPLE_FILES)
def test_example_quick_mode_writes_png(name, tmp_path):
    """Opt-in (``-m slow``): .ci/extra runs every example's quick mode anyway (but those of NEEDS_RL)."""
    if name in NEEDS_RL:
        pytest.importorskip(
            "stable_baselines3", reason=f"examples/{name}.py needs the rl extra: pip install 'mininav[rl]'"
        )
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

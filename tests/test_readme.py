"""The README's Quickstart, run as a newcomer would copy it.

Truth: the README itself. Every fenced block under the "## Quickstart" heading runs, in the
order it is written, in one fresh temporary folder that is the working directory of every
block: a ```python block as a script of its own in a new interpreter (so each Python block
must stand alone), any other fenced block as shell commands (`bash -e`, so the first command
that fails fails the test). A block right after an HTML comment `<!-- not run: REASON -->`
is skipped wherever it stands (the set-up's pip installs, which .ci/run does itself, and the
development section's test line, which is this very suite). The commands run against this
checkout: its root goes first on PYTHONPATH, and `contour-gym` is the console script beside
this interpreter (the one `pip install -e .` wrote), or `python -m contour_gym` without one.

The budgets are the README's own (a `--quick` reproduce on one preset, 128 training steps,
one evaluation seed without plots): a README command slow enough to hurt a newcomer hurts
this test too. Also checked, fast: the README's shape issue 20 asked for (at most 200 lines,
the first Python example by line 40), that its relative links point at files (GitHub shows
the README outside mkdocs' link check) and that its development section holds .ci/run's test
line exactly.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
CI_TEST_LINE = 'pip install -e ".[all]" && python -m pytest'
NOT_RUN = re.compile(r"^<!--\s*not run\b.*-->\s*$")


def fenced_blocks(text: str) -> list[dict]:
    """Every ``` fenced block: its language, code, opening fence line (1-based), h2 section and skip flag."""
    blocks: list[dict] = []
    section = ""
    skip_next = False
    lines = text.splitlines()
    i = 0
    while i < len(lines):
        line = lines[i]
        if line.startswith("## "):
            section = line[3:].strip()
        stripped = line.strip()
        if NOT_RUN.match(stripped):
            skip_next = True
        elif stripped.startswith("```"):
            lang = stripped[3:].strip().lower()
            start = i + 1
            body = []
            i += 1
            while i < len(lines) and not lines[i].strip().startswith("```"):
                body.append(lines[i])
                i += 1
            blocks.append({"lang": lang, "code": "\n".join(body) + "\n", "line": start,
                           "section": section, "skip": skip_next})
            skip_next = False
        elif stripped:
            skip_next = False  # the comment must stand right before its block (blank lines allowed)
        i += 1
    return blocks


def quickstart_blocks(text: str) -> list[dict]:
    return [b for b in fenced_blocks(text) if b["section"] == "Quickstart" and not b["skip"]]


def _environment(tmp: Path) -> dict:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT)] + ([env["PYTHONPATH"]] if env.get("PYTHONPATH") else []))
    env["MPLBACKEND"] = "Agg"
    env.setdefault("OMP_NUM_THREADS", "1")
    script = Path(sys.executable).parent / "contour-gym"
    bin_dir = tmp / ".bin"
    bin_dir.mkdir()
    shim = bin_dir / "contour-gym"
    if script.exists():
        shim.write_text(f'#!/bin/sh\nexec "{script}" "$@"\n')
    else:
        shim.write_text(f'#!/bin/sh\nexec "{sys.executable}" -m contour_gym "$@"\n')
    shim.chmod(0o755)
    env["PATH"] = os.pathsep.join([str(bin_dir), env.get("PATH", "")])
    return env


def run_block(block: dict, cwd: Path, env: dict) -> None:
    if block["lang"] in ("python", "py"):
        cmd = [sys.executable, "-c", block["code"]]
    else:
        cmd = ["bash", "-e", "-c", block["code"]]
    proc = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True, timeout=600)
    if proc.returncode != 0:
        pytest.fail(f"README block at line {block['line']} failed (exit {proc.returncode}):\n"
                    f"{block['code']}\n--- stdout ---\n{proc.stdout[-4000:]}\n--- stderr ---\n{proc.stderr[-4000:]}")


def test_block_parser_follows_the_documented_rules():
    text = "\n".join([
        "# t", "## Set up", "<!-- not run: installs -->", "```", "pip install x", "```",
        "## Quickstart", "```python", "print(1)", "```", "", "<!-- not run: slow -->", "",
        "```", "sleep 100", "```", "text", "```", "echo hi", "```", "## Development", "```", "pytest", "```",
    ])
    blocks = fenced_blocks(text)
    assert [(b["section"], b["skip"]) for b in blocks] == [
        ("Set up", True), ("Quickstart", False), ("Quickstart", True), ("Quickstart", False), ("Development", False)]
    run = quickstart_blocks(text)
    assert [(b["lang"], b["code"]) for b in run] == [("python", "print(1)\n"), ("", "echo hi\n")]
    assert run[0]["line"] == 8  # the opening fence


def test_readme_is_a_front_page():
    lines = README.read_text().splitlines()
    assert len(lines) <= 200
    first_python = next(n for n, line in enumerate(lines, 1) if line.strip().startswith("```python"))
    assert first_python <= 40
    blocks = quickstart_blocks(README.read_text())
    text = "".join(b["code"] for b in blocks)
    for needed in ("gym.make(", "gym.make_vec(", "contour-gym reproduce", "contour-gym train", "contour-gym evaluate"):
        assert needed in text, needed


def test_development_section_holds_the_ci_test_line():
    dev = [b for b in fenced_blocks(README.read_text()) if b["section"] == "Development"]
    assert any(CI_TEST_LINE in b["code"].splitlines() for b in dev)
    ci = ROOT / ".ci" / "run"
    if ci.exists():
        assert CI_TEST_LINE in ci.read_text().splitlines()


def test_readme_links_point_at_files():
    """The README is read on GitHub and PyPI, outside mkdocs' link check: its relative links must exist."""
    for target in re.findall(r"\]\(([^)#\s]+)(?:#[^)]*)?\)", README.read_text()):
        if "://" not in target:
            assert (ROOT / target).exists(), target


@pytest.mark.slow
def test_quickstart_runs_in_a_fresh_folder(tmp_path):
    blocks = quickstart_blocks(README.read_text())
    assert blocks, "no runnable block under ## Quickstart"
    work = tmp_path / "newcomer"
    work.mkdir()
    env = _environment(tmp_path)
    for block in blocks:
        run_block(block, work, env)
    # what the commands promise to leave behind
    assert (work / "reproduce_out").is_dir()
    assert (work / "runs" / "first" / "config.json").is_file()
    assert (work / "eval" / "evaluate.json").is_file()

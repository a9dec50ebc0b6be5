"""The README is true: every ```console example runs and prints what the README shows.

Each ```console block is a little shell session: a `$ COMMAND` line, then what it prints (stdout and
stderr interleaved, as on a terminal); `$ echo $?` is followed by the exit code of the command before
it. Each command runs through bash, with this interpreter's bin folder first on PATH (so `rmm` and
`python` are the ones under test), in a temporary folder holding copies of the shipped inputs
(fixtures/, tests/data/, config/): an example that writes files (`-o`, `--out`) writes there, and an
example that names a file the repository does not ship fails. A line `...` in the README stands for
any number of lines. Numbers are compared to 1e-9 relative (the last bits of a float may differ
with the BLAS or CPU); everything else, character for character. Nothing else is masked: the
examples are deterministic (no timings, no absolute paths, no Monte Carlo).

The ```sh blocks are checked too: the files they name exist, the options they use are in the
command's --help, and the first command's `rmm` part exits 1 with the report the README describes.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
SHIPPED = ("fixtures", "tests/data", "config")
NUMBER = re.compile(r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?")
RTOL = 1e-9


@dataclass
class Block:
    lang: str
    line: int  # 1-based line of the opening fence
    lines: list[str]


def blocks(text: str) -> list[Block]:
    out, cur = [], None
    for i, line in enumerate(text.splitlines(), 1):
        if cur is None:
            m = re.match(r"^```(\w*)\s*$", line)
            if m:
                cur = Block(m.group(1), i, [])
        elif line.startswith("```"):
            out.append(cur)
            cur = None
        else:
            cur.lines.append(line)
    assert cur is None, f"README.md:{cur.line}: code block never closed"
    return out


def steps(block: Block) -> list[tuple[str, list[str]]]:
    """[(command, expected output lines)] of a console block."""
    out: list[tuple[str, list[str]]] = []
    for line in block.lines:
        if line.startswith("$ "):
            out.append((line[2:], []))
        else:
            assert out, f"README.md:{block.line}: console block must start with a '$ ' line"
            out[-1][1].append(line)
    for _, expected in out:
        while expected and not expected[-1].strip():
            expected.pop()
    return out


README_BLOCKS = blocks(README.read_text())
CONSOLE = [b for b in README_BLOCKS if b.lang == "console"]
SH = [b for b in README_BLOCKS if b.lang == "sh"]


def _same_line(expected: str, actual: str) -> bool:
    if NUMBER.sub("#", expected) != NUMBER.sub("#", actual):
        return False
    for e, a in zip(NUMBER.findall(expected), NUMBER.findall(actual), strict=True):
        if e == a:
            continue
        fe, fa = float(e), float(a)
        if abs(fe - fa) > RTOL * max(abs(fe), abs(fa)):
            return False
    return True


def _matches(expected: list[str], actual: list[str]) -> bool:
    """Line by line; a README line `...` matches any run of lines (including none)."""
    if not expected:
        return not actual
    if expected[0].strip() == "...":
        return any(_matches(expected[1:], actual[k:]) for k in range(len(actual) + 1))
    return bool(actual) and _same_line(expected[0], actual[0]) and _matches(expected[1:], actual[1:])


def _shipped_copy(tmp_path: Path) -> Path:
    for part in SHIPPED:
        shutil.copytree(ROOT / part, tmp_path / part)
    return tmp_path


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env["PATH"] = str(Path(sys.executable).parent) + os.pathsep + env.get("PATH", "")
    env["PYTHONUNBUFFERED"] = "1"  # stdout and stderr interleave as on a terminal
    env["NO_COLOR"] = "1"
    env.pop("RMM_CONFIG", None)
    return env


def _run(command: str, cwd: Path) -> tuple[int, str]:
    r = subprocess.run(["bash", "-c", command], cwd=cwd, env=_env(), stdout=subprocess.PIPE,
                       stderr=subprocess.STDOUT, text=True, timeout=300)
    return r.returncode, r.stdout.replace(f"{cwd}/", "")


def test_readme_has_console_examples():
    assert len(CONSOLE) >= 10
    for b in README_BLOCKS:
        if b.lang != "console":
            assert not any(x.startswith("$ ") for x in b.lines), f"README.md:{b.line}: make it ```console"
    for b in CONSOLE:
        for command, _ in steps(b):
            assert command.startswith(("rmm ", "ls ", "echo $?")), f"README.md:{b.line}: {command}"


@pytest.mark.parametrize("block", CONSOLE, ids=[f"line{b.line}" for b in CONSOLE])
def test_console_example_prints_what_readme_shows(block, tmp_path):
    cwd = _shipped_copy(tmp_path)
    rc = None
    for command, expected in steps(block):
        if command == "echo $?":
            assert rc is not None, f"README.md:{block.line}: `echo $?` before any command"
            assert expected == [str(rc)], f"README.md:{block.line}: README says exit {expected}, got {rc}"
            continue
        rc, output = _run(command, cwd)
        actual = output.rstrip("\n").splitlines()
        while actual and not actual[-1].strip():
            actual.pop()
        assert _matches(expected, actual), (
            f"README.md:{block.line}: `{command}` (exit {rc}) printed:\n" + "\n".join(actual)
            + "\n--- README shows:\n" + "\n".join(expected)
            + "\n(if the tool's change is intended, put its output in README.md)")


def _sh_rmm_lines() -> list[tuple[int, str]]:
    """(fence line, text) of each `rmm ...` command in the ```sh blocks, continuation lines joined."""
    out = []
    for b in SH:
        for line in b.lines:
            text = line.split(" #")[0].strip()
            for part in re.split(r"&&|\|", text):
                part = part.strip()
                if part.startswith("rmm "):
                    out.append((b.line, part))
                elif part.startswith("[") and out and out[-1][0] == b.line:
                    out[-1] = (b.line, out[-1][1] + " " + part)
    return out


def _brace(word: str) -> list[str]:
    m = re.search(r"\{([^{}]*)\}", word)
    if not m:
        return [word]
    return [x for alt in m.group(1).split(",") for x in _brace(word[:m.start()] + alt + word[m.end():])]


def test_sh_examples_name_shipped_files_and_real_options():
    from typer.testing import CliRunner

    from rmm.cli import app

    lines = _sh_rmm_lines()
    assert len(lines) >= 5
    helps: dict[str, str] = {}
    for fence, text in lines:
        words = text.split()
        sub = words[1]
        if sub not in helps:
            r = CliRunner().invoke(app, [sub, "--help"], terminal_width=200)
            assert r.exit_code == 0, f"README.md:{fence}: rmm {sub} --help: {r.output}"
            helps[sub] = r.output
        for word in words[2:]:
            for opt in re.findall(r"--[a-z][a-z0-9-]*", word):
                assert opt in helps[sub], f"README.md:{fence}: rmm {sub} has no option {opt}"
            for path in _brace(word):
                if path.startswith(("fixtures/", "tests/")) or path.endswith((".kvn", ".xml", ".cdm")):
                    assert (ROOT / path).exists(), f"README.md:{fence}: {path} is not shipped"


def test_first_command_exits_1_and_writes_the_report_described(tmp_path):
    """README: the first command assesses leo_high_pc (Pc 3e-3), prints its table, writes report/
    (plots, summary text/HTML/.eml, result.json) and exits 1 (an alert)."""
    first = SH[0].lines[0]
    assert first.startswith("python3 -m venv .venv && ")
    command = first.split("&&")[-1].strip()
    assert command == "rmm assess fixtures/cdm/leo_high_pc.kvn --out report"
    cwd = _shipped_copy(tmp_path)
    rc, output = _run(command, cwd)
    assert rc == 1, output
    assert re.search(r"Pc foster +2\.9\d*e-03", output), output
    (folder,) = (cwd / "report").iterdir()
    names = {p.name for p in folder.iterdir()}
    assert {"summary.txt", "summary.html", "summary.eml", "result.json", "bplane.png"} <= names, names
    second = SH[1].lines
    assert second == ["python -m pip install -e '.[test]' && python -m pytest -n 2"]


def test_ci_runs_the_readmes_second_command_verbatim_with_the_lock():
    ci = (ROOT / ".ci" / "run").read_text().splitlines()
    second = SH[1].lines[0]
    assert second in ci
    export = ci.index('export PIP_CONSTRAINT="$PWD/requirements/constraints.txt"')
    assert export < ci.index(second)


def test_lock_pins_every_distribution_the_test_install_needs():
    """requirements/constraints.txt pins rmm's dependencies and theirs (those of '.[test]' on this
    Python), so a dependency added to pyproject.toml without `bash scripts/lock.sh` fails here."""
    from importlib.metadata import PackageNotFoundError, distribution

    from packaging.requirements import Requirement

    def norm(name: str) -> str:
        return re.sub(r"[-_.]+", "-", name).lower()

    pins = {}
    for line in (ROOT / "requirements" / "constraints.txt").read_text().splitlines():
        if line.strip() and not line.startswith("#"):
            name, version = line.split("==")
            pins[norm(name)] = version.strip()
    need, todo = set(), [(Requirement(r), {"test"}) for r in distribution("rmm").requires or []]
    while todo:
        req, extras = todo.pop()
        env = {"extra": ""}
        if req.marker and not any(req.marker.evaluate({**env, "extra": e}) for e in extras | {""}):
            continue
        name = norm(req.name)
        if name in need:
            continue
        need.add(name)
        assert name in pins, f"{req.name} is not pinned in requirements/constraints.txt"
        assert req.specifier.contains(pins[name], prereleases=True), f"{req} excludes pin {pins[name]}"
        try:
            sub = distribution(req.name).requires or []
        except PackageNotFoundError:
            continue
        todo += [(Requirement(r), set(req.extras)) for r in sub]
    assert len(need) >= 20

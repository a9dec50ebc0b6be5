"""Every command with paths it cannot use: one line `rmm: WHAT: why` on stderr, exit code 2, no
traceback (exit code 1 is an alert and nothing else). Run through typer's CliRunner (the same
entry point as the installed command) and, where permission bits must apply, as `python -m rmm`.

"No permission" cases need permission bits that bite. As root they do not, so those runs drop
root's permission override (capabilities CAP_DAC_OVERRIDE and CAP_DAC_READ_SEARCH) from the
process with util-linux `setpriv`; root without setpriv skips them, saying so. Paths under /sys
are refused even to root by the kernel (sysfs lets nobody create files), so they serve as a
read-only output folder as they are.
"""

from __future__ import annotations

import json
import os
import shutil
import sqlite3
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest
from typer.testing import CliRunner

from rmm.cli import app

runner = CliRunner()
ROOT = Path(__file__).resolve().parents[1]
FIX = ROOT / "fixtures" / "cdm"
QUIET = FIX / "leo_zero_pc.kvn"  # assessed fast, no alert
ALERT = FIX / "leo_high_pc.kvn"
SYS_RO = Path("/sys/kernel")  # exists on Linux; nobody, root included, may create files in it

AS_ROOT = hasattr(os, "geteuid") and os.geteuid() == 0
SETPRIV = shutil.which("setpriv")
NO_OVERRIDE = [SETPRIV, "--bounding-set", "-dac_override,-dac_read_search"] if SETPRIV else []
needs_bits = pytest.mark.skipif(
    AS_ROOT and not SETPRIV,
    reason="running as root without util-linux setpriv: permission bits do not apply to root")
needs_sys = pytest.mark.skipif(not SYS_RO.is_dir(), reason="no /sys (not Linux)")


@dataclass
class Run:
    returncode: int
    stdout: str
    stderr: str


def rmm(*args, bits: bool = False, timeout: float = 120) -> Run:
    """`rmm ARGS` through typer's CliRunner, which calls the same entry (`_RmmGroup.main`) as
    the installed command (test_entry_point_is_the_same checks that); `bits`: as `python -m rmm`
    in a process where permission bits apply (as root: via setpriv)."""
    if not bits:
        r = runner.invoke(app, [str(a) for a in args])
        return Run(r.exit_code, r.stdout, r.stderr)
    cmd = [sys.executable, "-m", "rmm", *map(str, args)]
    if AS_ROOT:
        cmd = NO_OVERRIDE + cmd
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout,
                          stdin=subprocess.DEVNULL)
    return Run(proc.returncode, proc.stdout, proc.stderr)


def python_m_rmm(*args) -> Run:
    proc = subprocess.run([sys.executable, "-m", "rmm", *map(str, args)], capture_output=True,
                          text=True, timeout=120, stdin=subprocess.DEVNULL)
    return Run(proc.returncode, proc.stdout, proc.stderr)


def one_line(proc: Run, start: str, code: int = 2) -> str:
    """The run failed with `code` and said so in exactly one stderr line beginning `start`."""
    assert "Traceback" not in proc.stderr, proc.stderr
    lines = proc.stderr.splitlines()
    assert len(lines) == 1, proc.stderr
    assert lines[0].startswith(start), f"{lines[0]!r} does not start with {start!r}"
    assert proc.returncode == code, (proc.returncode, proc.stderr)
    return lines[0]


@pytest.fixture
def paths(tmp_path: Path) -> dict[str, Path]:
    """A file where a folder belongs, a folder where a file belongs, a missing parent, an
    unreadable file, a folder nobody may write in (with the bits applying), a corrupt state."""
    p = {"dir": tmp_path / "a_folder", "file": tmp_path / "a_file.kvn",
         "missing": tmp_path / "no" / "such" / "x.kvn", "noread": tmp_path / "noread.kvn",
         "rodir": tmp_path / "readonly", "inbox": tmp_path / "inbox",
         "corrupt": tmp_path / "corrupt.sqlite", "foreign": tmp_path / "foreign.sqlite"}
    p["dir"].mkdir()
    p["file"].write_text("not a folder\n")
    p["noread"].write_bytes(QUIET.read_bytes())
    p["noread"].chmod(0)
    p["rodir"].mkdir()
    p["rodir"].chmod(0o555)
    p["inbox"].mkdir()
    (p["inbox"] / "quiet.kvn").write_bytes(QUIET.read_bytes())
    p["corrupt"].write_bytes(b"this is not an SQLite database\n" * 40)
    db = sqlite3.connect(p["foreign"])
    db.execute("CREATE TABLE customers (name TEXT)")
    db.commit()
    db.close()
    yield p
    p["rodir"].chmod(0o755)


# ------------------------------------------------------------------------ validate, show, convert


@pytest.mark.parametrize("cmd", [["validate"], ["show"], ["convert", "--to", "xml"]])
def test_cdm_commands_folder_missing_and_unreadable(cmd, paths):
    d, missing = paths["dir"], paths["missing"]
    one_line(rmm(cmd[0], d, *cmd[1:]), f"rmm: {d}: FILE: is a directory, not a CDM file")
    one_line(rmm(cmd[0], missing, *cmd[1:]), f"rmm: {missing}: FILE: no such file")


@needs_bits
@pytest.mark.parametrize("cmd", [["validate"], ["show"], ["convert", "--to", "xml"]])
def test_cdm_commands_no_permission(cmd, paths):
    proc = rmm(cmd[0], paths["noread"], *cmd[1:], bits=True)
    one_line(proc, f"rmm: {cmd[0]}: Invalid value for ")
    assert f"'{paths['noread']}' is not readable" in proc.stderr


def test_convert_output_paths(paths):
    d, missing = paths["dir"], paths["missing"]
    one_line(rmm("convert", QUIET, "--to", "xml", "-o", d), f"rmm: {d}: cannot write: ")
    one_line(rmm("convert", QUIET, "--to", "xml", "-o", missing),
             f"rmm: {missing}: cannot write: No such file or directory")


@needs_sys
def test_convert_read_only_output():
    out = SYS_RO / "rmm-test.xml"
    one_line(rmm("convert", QUIET, "--to", "xml", "-o", out), f"rmm: {out}: cannot write: ")


@needs_bits
def test_convert_into_a_folder_without_write_permission(paths):
    out = paths["rodir"] / "x.xml"
    one_line(rmm("convert", QUIET, "--to", "xml", "-o", out, bits=True),
             f"rmm: {out}: cannot write: Permission denied")
    assert not out.exists()


# ------------------------------------------------------------------------------- assess, maneuver


@pytest.mark.parametrize("cmd", [["assess"], ["maneuver", "--epochs", "0:1h:30min"]])
def test_assess_and_maneuver_bad_inputs(cmd, paths):
    d, file, missing = paths["dir"], paths["file"], paths["missing"]
    one_line(rmm(cmd[0], d, *cmd[1:]), f"rmm: {d}: FILE: is a directory, not a CDM file")
    one_line(rmm(cmd[0], missing, *cmd[1:]), f"rmm: {missing}: FILE: no such file")
    one_line(rmm(cmd[0], QUIET, *cmd[1:], "--config", d),
             f"rmm: {d}: config file: is a directory, not a TOML file")
    one_line(rmm(cmd[0], QUIET, *cmd[1:], "--config", missing),
             f"rmm: {missing}: config file not found")
    one_line(rmm(cmd[0], QUIET, *cmd[1:], "--config", file), f"rmm: {file}: not valid TOML: ")


@pytest.mark.parametrize("cmd", [["assess", ALERT], ["maneuver", QUIET, "--epochs", "0:1h:30min"]])
def test_assess_and_maneuver_output_folder(cmd, paths):
    role = "report folder" if cmd[0] == "assess" else "output folder"
    file = paths["file"]
    proc = one_line(rmm(*cmd, "--out", file), f"rmm: {file}: {role}: is a file, not a folder")
    assert file.read_text() == "not a folder\n"
    one_line(rmm(*cmd, "--out", "/proc/rmm-nope/out"),
             f"rmm: /proc/rmm-nope/out: {role}: cannot create it: ")
    assert proc  # (the report is refused before any assessment: nothing on stdout either)


@needs_sys
@pytest.mark.parametrize("cmd", [["assess", ALERT], ["maneuver", QUIET, "--epochs", "0:1h:30min"]])
def test_assess_and_maneuver_read_only_output_folder(cmd):
    role = "report folder" if cmd[0] == "assess" else "output folder"
    proc = one_line(rmm(*cmd, "--out", SYS_RO), f"rmm: {SYS_RO}: {role}: cannot write in it: ")
    assert proc


@needs_bits
def test_assess_output_folder_without_write_permission(paths):
    ro = paths["rodir"]
    proc = rmm("assess", ALERT, "--out", ro / "reports", bits=True)
    one_line(proc, f"rmm: {ro / 'reports'}: report folder: cannot create it: Permission denied")
    assert proc.stdout == ""  # refused before assessing
    one_line(rmm("assess", ALERT, "--out", ro, bits=True),
             f"rmm: {ro}: report folder: cannot write in it: Permission denied")


@needs_bits
def test_assess_unreadable_file_and_config(paths):
    noread = paths["noread"]
    one_line(rmm("assess", noread, bits=True), "rmm: assess: Invalid value for ")
    one_line(rmm("assess", QUIET, "--config", noread, bits=True), "rmm: assess: Invalid value for ")


def test_maneuver_partner_paths(paths):
    d, missing = paths["dir"], paths["missing"]
    one_line(rmm("maneuver", QUIET, "--partner", d),
             f"rmm: {d}: FILE: is a directory, not a CDM file")
    one_line(rmm("maneuver", QUIET, "--partner", missing), f"rmm: {missing}: FILE: no such file")


def test_hbr_minus_one_gives_the_same_line_in_assess_and_maneuver():
    lines = {cmd: one_line(rmm(cmd, QUIET, "--hbr", "-1"), "rmm: --hbr: ")
             for cmd in ("assess", "maneuver")}
    assert lines["assess"] == lines["maneuver"] == "rmm: --hbr: a radius cannot be negative, got -1"
    for value in ("nan", "inf"):
        one_line(rmm("assess", QUIET, "--hbr", value), "rmm: --hbr: must be a finite radius")
    one_line(rmm("maneuver", QUIET, "--hbr", "0"), "rmm: --hbr: must be > 0 m for maneuver planning")


# ---------------------------------------------------------------------------------------- batch


def test_batch_inbox(paths):
    file, missing = paths["file"], paths["missing"]
    out = paths["dir"] / "out"
    one_line(rmm("batch", missing, "--out", out), f"rmm: {missing}: inbox: no such folder")
    one_line(rmm("batch", file, "--out", out), f"rmm: {file}: inbox: is a regular file, not a folder")
    inbox = paths["inbox"]
    one_line(rmm("batch", inbox, "--out", inbox),
             f"rmm: {inbox}: output folder: is the inbox itself")
    assert sorted(p.name for p in inbox.iterdir()) == ["quiet.kvn"]  # nothing written into it


@needs_bits
def test_batch_unreadable_inbox(paths):
    box = paths["dir"] / "box"
    box.mkdir()
    box.chmod(0)
    try:
        one_line(rmm("batch", box, "--out", paths["dir"] / "out", bits=True),
                 "rmm: batch: Invalid value for 'inbox': ")
    finally:
        box.chmod(0o755)


def test_batch_output_folder(paths):
    inbox, file = paths["inbox"], paths["file"]
    one_line(rmm("batch", inbox, "--out", file),  # the issue's `--out x.kvn`
             f"rmm: {file}: output folder: is a file, not a folder")
    one_line(rmm("batch", inbox, "--out", "/proc/rmm-nope"),
             "rmm: /proc/rmm-nope: output folder: cannot create it: No such file or directory")
    out = paths["dir"] / "out"
    out.mkdir()
    (out / "results").write_text("a file where results/ goes")
    one_line(rmm("batch", inbox, "--out", out),
             f"rmm: {out / 'results'}: results folder: is a file, not a folder")


@needs_sys
def test_batch_read_only_output_and_state_folders(paths):
    inbox = paths["inbox"]
    one_line(rmm("batch", inbox, "--out", SYS_RO),
             f"rmm: {SYS_RO}: output folder: cannot write in it: ")
    one_line(rmm("batch", inbox, "--out", paths["dir"] / "out", "--state", SYS_RO / "s.sqlite"),
             f"rmm: {SYS_RO}: state folder: cannot write in it: ")


@needs_bits
def test_batch_output_folder_without_write_permission(paths):
    ro = paths["rodir"]
    one_line(rmm("batch", paths["inbox"], "--out", ro, bits=True),
             f"rmm: {ro}: output folder: cannot write in it: Permission denied")


def test_batch_state_paths(paths):
    inbox, out = paths["inbox"], paths["dir"] / "out"
    one_line(rmm("batch", inbox, "--out", out, "--state", inbox),  # the issue's `--state INBOX`
             f"rmm: {inbox}: state file: is a folder, not a file")
    one_line(rmm("batch", inbox, "--out", out, "--state", "/proc/rmm-nope/s.sqlite"),
             "rmm: /proc/rmm-nope: state folder: cannot create it: ")


def test_batch_corrupt_or_foreign_state_names_what_to_move_aside(paths):
    inbox, out = paths["inbox"], paths["dir"] / "out"
    for key, why in (("corrupt", "not an rmm state file (file is not a database)"),
                     ("foreign", "an SQLite database, but not an rmm state file (tables: customers)")):
        state = paths[key]
        before = state.read_bytes()
        line = one_line(rmm("batch", inbox, "--out", out, "--state", state),
                        f"rmm: {state}: state file: {why}; move it aside")
        assert "every CDM in the inbox again" in line
        assert state.read_bytes() == before  # not "repaired", no tables added
    assert not list((out / "results").iterdir())  # refused before any assessment


@needs_bits
def test_batch_read_only_state_fails_before_any_report(paths, tmp_path):
    inbox, out = paths["inbox"], tmp_path / "out"
    assert rmm("batch", inbox, "--out", out).returncode == 0
    (inbox / "alert.kvn").write_bytes(ALERT.read_bytes())
    state = out / "rmm-state.sqlite"
    for p in out.glob("rmm-state.sqlite*"):
        if not p.name.endswith(".lock"):
            p.chmod(0o444)
    try:
        line = one_line(rmm("batch", inbox, "--out", out, bits=True),
                        f"rmm: {state}: state file: cannot write it (attempt to write a readonly "
                        "database)")
        assert "permissions" in line
        assert not (out / "reports").exists()  # failed before the alert's report, not after
    finally:
        for p in out.glob("rmm-state.sqlite*"):
            p.chmod(0o644)


def test_batch_config_folder(paths):
    d = paths["dir"]
    one_line(rmm("batch", paths["inbox"], "--out", d / "out", "--config", d),
             f"rmm: {d}: config file: is a directory, not a TOML file")


# -------------------------------------------------------------------------------------- regress


@pytest.fixture
def fixtures(tmp_path: Path) -> Path:
    folder = tmp_path / "fx"
    folder.mkdir()
    (folder / "quiet.kvn").write_bytes(QUIET.read_bytes())
    return folder


def test_regress_paths(fixtures, paths):
    file, d, missing = paths["file"], paths["dir"], paths["missing"]
    one_line(rmm("regress", missing, "--baseline", d / "b.json"),
             f"rmm: {missing}: fixtures folder: no such folder")
    one_line(rmm("regress", file, "--baseline", d / "b.json"),
             f"rmm: {file}: fixtures folder: is a regular file, not a folder")
    one_line(rmm("regress", fixtures, "--baseline", d),
             f"rmm: {d}: baseline: is a folder, not a file")
    one_line(rmm("regress", fixtures, "--baseline", d, "--update"),
             f"rmm: {d}: baseline: is a folder, not a file")
    one_line(rmm("regress", fixtures, "--baseline", d / "none.json"),
             f"rmm: {d / 'none.json'}: baseline: not found (create it with --update)")
    one_line(rmm("regress", fixtures, "--baseline", file), f"rmm: {file}: baseline: not JSON (")
    # the issue's `--baseline /proc/nope/bl.json --update`
    one_line(rmm("regress", fixtures, "--baseline", "/proc/rmm-nope/bl.json", "--update"),
             "rmm: /proc/rmm-nope: baseline folder: cannot create it: No such file or directory")


@needs_sys
def test_regress_read_only_baseline_folder(fixtures):
    one_line(rmm("regress", fixtures, "--baseline", SYS_RO / "bl.json", "--update"),
             f"rmm: {SYS_RO}: baseline folder: cannot write in it: ")


@needs_bits
def test_regress_baseline_folder_without_write_permission(fixtures, paths):
    ro = paths["rodir"]
    one_line(rmm("regress", fixtures, "--baseline", ro / "bl.json", "--update", bits=True),
             f"rmm: {ro}: baseline folder: cannot write in it: Permission denied")
    proc = rmm("regress", fixtures, "--baseline", paths["noread"], bits=True)
    one_line(proc, "rmm: regress: Invalid value for '--baseline': ")


# ------------------------------------------------------------------- Typer's own usage errors


COMMANDS = ["validate", "show", "convert", "assess", "maneuver", "batch", "regress"]


@pytest.mark.parametrize("cmd", COMMANDS)
def test_dash_h_is_help_and_usage_errors_are_one_line(cmd):
    short, long = rmm(cmd, "-h"), rmm(cmd, "--help")
    assert short.returncode == 0 and short.stdout == long.stdout
    assert short.stdout.startswith(f"Usage: rmm {cmd} ") or short.stdout.startswith(
        f"Usage: python -m rmm {cmd} ")
    one_line(rmm(cmd), f"rmm: {cmd}: Missing ")
    one_line(rmm(cmd, "x.kvn", "--no-such-option"), f"rmm: {cmd}: No such option: --no-such-option")


def test_root_usage_errors():
    assert rmm("-h").returncode == 0 and "Commands" in rmm("-h").stdout
    one_line(rmm("nosuchcommand"), "rmm: No such command 'nosuchcommand'")
    one_line(rmm("batch", "inbox", "--out", "o", "--workers", "0"),
             "rmm: batch: Invalid value for '--workers': ")


def test_entry_point_is_the_same(paths):
    """`python -m rmm` prints what CliRunner shows: the same one line, the same code."""
    d = paths["dir"]
    for args in (["batch", paths["inbox"], "--out", paths["file"]], ["assess", d], ["assess"],
                 ["assess", QUIET, "--hbr", "-1"], ["regress", d, "--baseline", d]):
        a, b = rmm(*args), python_m_rmm(*args)
        assert (a.returncode, a.stderr) == (b.returncode, b.stderr), args
        one_line(b, "rmm: ")


# ----------------------------------------------------------------------- maneuver --partner


def _with_tca(path: Path, tca: str, out: Path) -> Path:
    """A copy of the CDM at `path` with the TCA line replaced (the states are kept)."""
    lines = [f"TCA = {tca}" if ln.split("=")[0].strip() == "TCA" else ln
             for ln in path.read_text().splitlines()]
    out.write_text("\n".join(lines) + "\n")
    return out


SMALL = ["--epochs", "0:1h:30min", "--dv", "-0.01:0.01:0.01"]


def test_partner_must_share_the_secondary_and_the_encounter(tmp_path):
    """Aida §4.2: the partner's CDM is with the same secondary at (nearly) the same time. The
    issue's case, a partner CDM 70 days away with another secondary, is refused, as is each
    mismatch alone; a partner 30 s away (within formation.tca_tolerance_s, 60 s) is planned."""
    other = FIX / "leo_head_on.kvn"  # secondary 34427, not 11820
    one_line(rmm("maneuver", ALERT, *SMALL, "--partner", other),
             f"rmm: {other}: --partner: its secondary 34427 is not the secondary 11820 of {ALERT}; "
             "a formation partner's CDM must be with the same object")
    far = _with_tca(ALERT, "2027-04-01T07:30:45.000", tmp_path / "far.kvn")  # 70 days later
    line = one_line(rmm("maneuver", ALERT, *SMALL, "--partner", far),
                    f"rmm: {far}: --partner: its TCA 2027-04-01T07:30:4")
    assert "is 70.0 days from" in line and "formation.tca_tolerance_s = 60 s" in line
    near = _with_tca(ALERT, "2027-01-21T07:31:15.000", tmp_path / "near.kvn")  # +30 s
    ok = rmm("maneuver", ALERT, *SMALL, "--partner", near, "--json")
    assert ok.returncode == 0, ok.stderr
    assert "formation" in json.loads(ok.stdout)
    assert not any("secondary" in f for f in json.loads(ok.stdout)["flags"])
    cfg = tmp_path / "c.toml"
    cfg.write_text(f'[formation]\npartner_cdm = "{near}"\ntca_tolerance_s = 10.0\n')
    one_line(rmm("maneuver", ALERT, *SMALL, "--config", cfg),
             f"rmm: {near}: formation.partner_cdm: its TCA 2027-01-21T07:31:1")

"""Delivery of summary.eml against a real SMTP server (aiosmtpd) started on loopback by the test.

The received message is parsed with the standard library's email parser: subject, body and the
attached figures must have arrived. Server down: one clear line, exit code 3, the .eml stays.
Logins and TLS (a login is only allowed over TLS) are in test_smtp_tls.py.
"""

from __future__ import annotations

import socket
import sys
from email import message_from_bytes, policy
from pathlib import Path

import pytest

import support.report_samples as samples  # noqa: E402
from rmm.config import Settings, SmtpSettings  # noqa: E402
from rmm.errors import ConfigError, DeliveryError  # noqa: E402
from rmm.report import write_report_input  # noqa: E402
from rmm.report.smtp import send_eml  # noqa: E402

aiosmtpd = pytest.importorskip("aiosmtpd", reason="aiosmtpd (test extra) not installed")
from aiosmtpd.controller import Controller  # noqa: E402
from aiosmtpd.smtp import AuthResult  # noqa: E402


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Inbox:
    def __init__(self):
        self.messages = []

    async def handle_DATA(self, server, session, envelope):
        self.messages.append((envelope.mail_from, list(envelope.rcpt_tos), envelope.content))
        return "250 OK"


@pytest.fixture
def smtp_server():
    inbox = Inbox()
    port = free_port()
    logins = []

    def auth(server, session, envelope, mechanism, data):
        logins.append((data.login, data.password))
        ok = data.login == b"rmm" and data.password == b"s3cret"
        return AuthResult(success=ok)

    ctl = Controller(inbox, hostname="127.0.0.1", port=port, authenticator=auth,
                     auth_require_tls=False)
    ctl.start()
    try:
        yield port, inbox, logins
    finally:
        ctl.stop()


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    out = tmp_path_factory.mktemp("smtp")
    return write_report_input(samples.report_input(), out, Settings())


def test_sent_message_has_subject_body_and_attachments(smtp_server, report):
    port, inbox, _ = smtp_server
    cfg = SmtpSettings(host="127.0.0.1", port=port, to=["fd@example.org", "ops@example.org"],
                       **{"from": "rmm <rmm@example.org>"})
    assert send_eml(report / "summary.eml", cfg) == ["fd@example.org", "ops@example.org"]
    assert len(inbox.messages) == 1
    mail_from, rcpt, content = inbox.messages[0]
    assert mail_from == "rmm <rmm@example.org>" or mail_from == "rmm@example.org"
    assert rcpt == ["fd@example.org", "ops@example.org"]
    msg = message_from_bytes(content, policy=policy.default)
    assert msg["Subject"].startswith("[rmm RED] SAT-A (12345) vs FENGYUN 1C DEB (31415)")
    assert "Pc 3.070e-04" in msg["Subject"]  # rmm.fmt: 4 significant digits
    assert msg["To"] == "fd@example.org, ops@example.org"
    body = msg.get_body(preferencelist=("plain",)).get_content()
    assert "Collision probability" in body and "hard-body radius" in body
    names = sorted(p.get_filename() for p in msg.walk() if p.get_content_type() == "image/png")
    assert names == sorted(["bplane.png", "history.png", "maneuver_bplane.png",
                            "maneuver_epoch.png", "tradespace.png"])
    for p in msg.walk():
        if p.get_content_type() == "image/png":
            assert p.get_content() == (report / p.get_filename()).read_bytes()


def test_password_key_in_the_config_file_is_refused(tmp_path):
    from rmm.config import load_config

    cfg = tmp_path / "c.toml"
    cfg.write_text('[smtp]\nhost = "x"\npassword = "hunter2"\n')
    with pytest.raises(ConfigError, match="smtp.password"):
        load_config(cfg)


def test_server_down_is_one_line_exit_3_and_the_eml_stays(report):
    cfg = SmtpSettings(host="127.0.0.1", port=free_port(), to=["fd@example.org"], timeout_s=5)
    before = (report / "summary.eml").read_bytes()
    with pytest.raises(DeliveryError) as err:
        send_eml(report / "summary.eml", cfg)
    line = err.value.one_line()
    assert "\n" not in line and f"127.0.0.1:{cfg.port}" in line and "stays on disk" in line
    assert err.value.exit_code == 3
    assert (report / "summary.eml").read_bytes() == before


def test_report_run_returns_3_when_delivery_fails(tmp_path, capsys):
    from rmm.pipeline.reports import ReportRun

    settings = Settings.model_validate(
        {"smtp": {"host": "127.0.0.1", "port": free_port(), "to": ["fd@example.org"],
                  "timeout_s": 5}})
    run = ReportRun(tmp_path, settings, send=True)
    a, _ = samples.synthetic_assessment()
    run.add(a)
    assert run.finish(1) == 3
    err = capsys.readouterr().err
    assert "could not send" in err and len(run.written) == 1
    assert (run.written[0] / "summary.eml").is_file()


def test_send_without_a_server_configured_is_a_config_error(tmp_path):
    from rmm.pipeline.reports import ReportRun

    with pytest.raises(ConfigError, match="smtp"):
        ReportRun(tmp_path, Settings(), send=True)


FIX = Path(__file__).parents[1] / "fixtures" / "cdm" / "leo_high_pc.kvn"


def _rmm(tmp_path: Path, port: int, *extra: str):
    import subprocess

    cfg = tmp_path / "smtp.toml"
    cfg.write_text(f'[smtp]\nhost = "127.0.0.1"\nport = {port}\nto = ["fd@example.org"]\n'
                   'timeout_s = 5\n')
    return subprocess.run([sys.executable, "-m", "rmm", "assess", str(FIX), "--out",
                           str(tmp_path / "out"), "--config", str(cfg), *extra],
                          capture_output=True, text=True, timeout=300)


@pytest.mark.skipif(not FIX.exists(), reason="fixtures/cdm not present")
def test_cli_send_delivers_the_report(smtp_server, tmp_path):
    port, inbox, _ = smtp_server
    proc = _rmm(tmp_path, port, "--send")
    assert proc.returncode == 1, proc.stderr  # alert; delivered
    assert "sent " in proc.stderr
    msg = message_from_bytes(inbox.messages[0][2], policy=policy.default)
    assert msg["Subject"].startswith("[rmm RED] RMM-EO-3 (58215) vs SL-8 R/B (11820)")
    assert "bplane.png" in [p.get_filename() for p in msg.walk()]


@pytest.mark.skipif(not FIX.exists(), reason="fixtures/cdm not present")
def test_cli_server_down_exit_3_one_line(tmp_path):
    proc = _rmm(tmp_path, free_port(), "--send")
    assert proc.returncode == 3, proc.stderr
    errs = [ln for ln in proc.stderr.splitlines() if "could not send" in ln]
    assert len(errs) == 1 and "Traceback" not in proc.stderr
    (folder,) = (tmp_path / "out").iterdir()
    assert (folder / "summary.eml").stat().st_size > 10_000

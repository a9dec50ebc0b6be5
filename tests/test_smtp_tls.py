"""SMTP delivery over TLS against a real aiosmtpd server on loopback, with a test CA (trustme).

Both modes (`smtp.tls = "starttls"`, `"implicit"`) must deliver with the server's certificate
verified against `smtp.ca_file`; a certificate from another CA, or for another host name, must be
refused (one line, exit code 3, nothing delivered); a login must only ever cross a TLS connection
(the server records whether the connection was encrypted when it saw the password).
"""

from __future__ import annotations

import socket
import ssl
import subprocess
import sys
from email import message_from_bytes, policy
from pathlib import Path

import pytest

import support.report_samples as samples  # noqa: E402
from rmm.config import Settings, SmtpSettings, load_config  # noqa: E402
from rmm.errors import ConfigError, DeliveryError  # noqa: E402
from rmm.report import write_report_input  # noqa: E402
from rmm.report.smtp import send_eml  # noqa: E402

pytest.importorskip("aiosmtpd", reason="aiosmtpd (test extra) not installed")
trustme = pytest.importorskip("trustme", reason="trustme (test extra) not installed")
from aiosmtpd.controller import Controller  # noqa: E402
from aiosmtpd.smtp import AuthResult  # noqa: E402

ROOT = Path(__file__).parents[1]
FIX = ROOT / "fixtures" / "cdm" / "leo_high_pc.kvn"
PASSWORD_ENV = "RMM_TEST_SMTP_TLS_PW"


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def encrypted(server) -> bool:
    return server.transport.get_extra_info("ssl_object") is not None


class Recorder:
    """What the server saw: messages (with whether they came over TLS) and logins."""

    def __init__(self):
        self.messages: list[tuple[bool, bytes]] = []
        self.logins: list[tuple[bytes, bytes, bool]] = []

    async def handle_DATA(self, server, session, envelope):
        self.messages.append((encrypted(server), envelope.content))
        return "250 OK"

    def authenticate(self, server, session, envelope, mechanism, data):
        self.logins.append((data.login, data.password, encrypted(server)))
        return AuthResult(success=data.login == b"rmm" and data.password == b"s3cret")


@pytest.fixture(scope="module")
def ca():
    return trustme.CA()


@pytest.fixture(scope="module")
def ca_file(ca, tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("ca") / "test-ca.pem"
    ca.cert_pem.write_to_path(str(path))
    return path


def server_context(ca, *names: str) -> ssl.SSLContext:
    ctx = ssl.create_default_context(ssl.Purpose.CLIENT_AUTH)
    ca.issue_cert(*(names or ("127.0.0.1", "localhost"))).configure_cert(ctx)
    return ctx


@pytest.fixture
def serve():
    """serve(mode, context) -> (port, recorder): an aiosmtpd server speaking STARTTLS (and
    refusing AUTH before it) or implicit TLS, stopped after the test."""
    controllers = []

    def start(mode: str, context: ssl.SSLContext):
        rec, port = Recorder(), free_port()
        if mode == "starttls":
            ctl = Controller(rec, hostname="127.0.0.1", port=port, tls_context=context,
                             require_starttls=True, authenticator=rec.authenticate)
        else:  # aiosmtpd counts only STARTTLS as TLS for AUTH: the whole session is TLS here
            ctl = Controller(rec, hostname="127.0.0.1", port=port, ssl_context=context,
                             authenticator=rec.authenticate, auth_require_tls=False)
        ctl.start()
        controllers.append(ctl)
        return port, rec

    yield start
    for ctl in controllers:
        ctl.stop()


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    return write_report_input(samples.report_input(), tmp_path_factory.mktemp("tls"), Settings())


def smtp(port: int, mode: str, **kw) -> SmtpSettings:
    return SmtpSettings(host="127.0.0.1", port=port, tls=mode, to=["fd@example.org"],
                        timeout_s=5, **kw)


@pytest.mark.parametrize("mode", ["starttls", "implicit"])
def test_tls_with_a_private_ca_logs_in_over_tls_and_delivers(mode, ca, ca_file, serve, report,
                                                              monkeypatch):
    port, rec = serve(mode, server_context(ca))
    monkeypatch.setenv(PASSWORD_ENV, "s3cret")
    cfg = smtp(port, mode, ca_file=str(ca_file), username="rmm", password_env=PASSWORD_ENV)
    assert send_eml(report / "summary.eml", cfg) == ["fd@example.org"]
    assert rec.logins == [(b"rmm", b"s3cret", True)]  # the password crossed TLS only
    [(over_tls, content)] = rec.messages
    assert over_tls
    msg = message_from_bytes(content, policy=policy.default)
    assert msg["Subject"].startswith("[rmm RED] SAT-A (12345)")
    assert "bplane.png" in [p.get_filename() for p in msg.walk()]


def test_password_comes_from_the_environment(ca, ca_file, serve, report, monkeypatch):
    port, rec = serve("starttls", server_context(ca))
    cfg = smtp(port, "starttls", ca_file=str(ca_file), username="rmm", password_env=PASSWORD_ENV)
    monkeypatch.delenv(PASSWORD_ENV, raising=False)
    with pytest.raises(ConfigError, match=f"{PASSWORD_ENV} is not set"):
        send_eml(report / "summary.eml", cfg)
    assert rec.logins == []  # refused before connecting
    monkeypatch.setenv(PASSWORD_ENV, "wrong")
    # (aiosmtpd answers 535 and then stalls smtplib's next mechanism: short timeout)
    with pytest.raises(DeliveryError):
        send_eml(report / "summary.eml", cfg.model_copy(update={"timeout_s": 1.5}))
    monkeypatch.setenv(PASSWORD_ENV, "s3cret")
    send_eml(report / "summary.eml", cfg)
    assert rec.logins[0] == (b"rmm", b"wrong", True) and rec.logins[-1] == (b"rmm", b"s3cret", True)
    assert len(rec.messages) == 1


@pytest.mark.parametrize("mode", ["starttls", "implicit"])
def test_certificate_of_an_unknown_ca_is_refused(mode, ca_file, serve, report):
    port, rec = serve(mode, server_context(trustme.CA()))  # signed by another CA
    for cfg in (smtp(port, mode, ca_file=str(ca_file)),  # trusts only the test CA
                smtp(port, mode)):  # the system's CAs
        with pytest.raises(DeliveryError) as err:
            send_eml(report / "summary.eml", cfg)
        line = err.value.one_line()
        assert "server certificate not trusted" in line and "smtp.ca_file" in line, line
        assert "\n" not in line and err.value.exit_code == 3
    assert rec.messages == [] and rec.logins == []


@pytest.mark.parametrize("mode", ["starttls", "implicit"])
def test_certificate_for_another_host_name_is_refused(mode, ca, ca_file, serve, report):
    port, rec = serve(mode, server_context(ca, "mail.example.org"))
    with pytest.raises(DeliveryError, match="server certificate not trusted.*(mismatch|match)"):
        send_eml(report / "summary.eml", smtp(port, mode, ca_file=str(ca_file)))
    assert rec.messages == []


def test_starttls_asked_of_a_server_without_it_sends_nothing(report):
    rec, port = Recorder(), free_port()
    ctl = Controller(rec, hostname="127.0.0.1", port=port)  # no TLS offered at all
    ctl.start()
    try:
        with pytest.raises(DeliveryError, match="STARTTLS"):
            send_eml(report / "summary.eml", smtp(port, "starttls"))
    finally:
        ctl.stop()
    assert rec.messages == []  # no fallback to a plain connection


def test_login_without_tls_is_refused_by_the_config(tmp_path):
    cfg = tmp_path / "c.toml"
    cfg.write_text('[smtp]\nhost = "127.0.0.1"\nusername = "rmm"\npassword_env = "X"\n')
    with pytest.raises(ConfigError, match='username is set but tls = "none"'):
        load_config(cfg)
    with pytest.raises(ValueError, match="in clear"):
        SmtpSettings(host="x", username="rmm", password_env="X")
    proc = subprocess.run([sys.executable, "-m", "rmm", "assess", str(FIX), "--config", str(cfg)],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2 and proc.stdout == ""
    assert proc.stderr.splitlines() == [
        f'rmm: {cfg}: smtp: username is set but tls = "none": the password would cross the network '
        'in clear; set tls = "starttls" (port 587) or "implicit" (port 465)']


def test_ports_follow_the_tls_mode_and_the_old_starttls_flag_still_reads(tmp_path):
    assert [SmtpSettings(tls=m).server_port for m in ("none", "starttls", "implicit")] == [25, 587, 465]
    assert SmtpSettings(tls="implicit", port=2465).server_port == 2465
    old = Settings.model_validate({"smtp": {"starttls": True, "username": "u"}}).smtp
    assert (old.tls, old.server_port) == ("starttls", 25)  # what starttls = true meant before
    assert Settings.model_validate({"smtp": {"starttls": False}}).smtp.tls == "none"
    cfg = tmp_path / "c.toml"
    cfg.write_text('[smtp]\nstarttls = true\ntls = "implicit"\n')
    with pytest.raises(ConfigError, match="contradicts"):
        load_config(cfg)


def test_unreadable_ca_file_is_a_config_error(tmp_path, report):
    bad = tmp_path / "not-a-ca.pem"
    bad.write_text("not a certificate\n")
    for path, why in ((tmp_path / "missing.pem", "no such file"), (bad, "not a PEM file")):
        with pytest.raises(ConfigError, match=f"smtp.ca_file: {why}"):
            send_eml(report / "summary.eml", smtp(free_port(), "starttls", ca_file=str(path)))


@pytest.mark.skipif(not FIX.exists(), reason="fixtures/cdm not present")
def test_cli_unknown_ca_is_one_line_exit_3_and_the_report_stays(ca_file, serve, tmp_path):
    port, rec = serve("implicit", server_context(trustme.CA()))
    cfg = tmp_path / "smtp.toml"
    cfg.write_text(f'[smtp]\nhost = "127.0.0.1"\nport = {port}\ntls = "implicit"\n'
                   f'ca_file = "{ca_file}"\nto = ["fd@example.org"]\ntimeout_s = 5\n')
    proc = subprocess.run([sys.executable, "-m", "rmm", "assess", str(FIX), "--out",
                           str(tmp_path / "out"), "--config", str(cfg), "--send"],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 3, proc.stderr
    assert "Traceback" not in proc.stderr
    [line] = [x for x in proc.stderr.splitlines() if "could not send" in x]
    assert line.startswith("rmm: could not send ") and "server certificate not trusted" in line
    assert rec.messages == []
    (folder,) = (tmp_path / "out").iterdir()
    assert (folder / "summary.eml").stat().st_size > 10_000

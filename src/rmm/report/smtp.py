"""Send a written summary.eml over SMTP (standard library smtplib).

Settings come from the `[smtp]` config section; the password, when a login is configured, is read from
the environment variable named by `smtp.password_env`, never from the file, and only ever crosses a
TLS connection (the config refuses `username` with `tls = "none"`).

TLS: `smtp.tls = "starttls"` upgrades a plain connection (RFC 3207, usually port 587),
`"implicit"` speaks TLS from the first byte (SMTPS, RFC 8314, port 465). Either way the server's
certificate is verified (chain and host name, `ssl.create_default_context`) against the system's CA
certificates, or against `smtp.ca_file` only (a private CA). Any failure (server down, refused,
certificate, TLS or login error) is one `DeliveryError` line (exit code 3); the .eml stays on disk.
"""

from __future__ import annotations

import os
import smtplib
import ssl
from email import policy
from email.parser import BytesParser
from pathlib import Path

from rmm.config import SmtpSettings
from rmm.errors import ConfigError, DeliveryError


def _password(cfg: SmtpSettings) -> str | None:
    if not cfg.username:
        return None
    if not cfg.password_env:
        raise ConfigError("smtp.username is set but smtp.password_env (the name of the environment "
                          "variable holding the password) is not")
    pw = os.environ.get(cfg.password_env)
    if pw is None:
        raise ConfigError(f"smtp.password_env: environment variable {cfg.password_env} is not set")
    return pw


def tls_context(cfg: SmtpSettings) -> ssl.SSLContext | None:
    """The client context that verifies the server (None for tls = "none"). A `ca_file` that
    cannot be read or holds no certificate is a ConfigError naming it."""
    if cfg.tls == "none":
        return None
    if not cfg.ca_file:
        return ssl.create_default_context()
    try:
        return ssl.create_default_context(cafile=cfg.ca_file)
    except FileNotFoundError:
        raise ConfigError(f"{cfg.ca_file}: smtp.ca_file: no such file") from None
    except ssl.SSLError as exc:
        raise ConfigError(f"{cfg.ca_file}: smtp.ca_file: not a PEM file of CA certificates "
                          f"({exc.reason or exc})") from None
    except OSError as exc:
        raise ConfigError(f"{cfg.ca_file}: smtp.ca_file: cannot read: {exc.strerror or exc}") from None


def check_delivery(cfg: SmtpSettings) -> None:
    """Everything about `cfg` that can be known wrong before a report exists (server and
    recipients set, password present, CA file readable): raises ConfigError, sends nothing."""
    if not cfg.host:
        raise ConfigError("smtp.host: no SMTP server configured (set [smtp] host in the config)")
    if not cfg.to:
        raise ConfigError("smtp.to: no recipients configured")
    _password(cfg)
    tls_context(cfg)


def _connect(cfg: SmtpSettings, context: ssl.SSLContext | None) -> smtplib.SMTP:
    if cfg.tls == "implicit":
        return smtplib.SMTP_SSL(cfg.host, cfg.server_port, timeout=cfg.timeout_s, context=context)
    smtp = smtplib.SMTP(cfg.host, cfg.server_port, timeout=cfg.timeout_s)
    if cfg.tls == "starttls":
        try:
            smtp.starttls(context=context)  # refuses a server that does not offer STARTTLS
        except BaseException:
            smtp.close()
            raise
    return smtp


def send_eml(eml_path: Path | str, cfg: SmtpSettings) -> list[str]:
    """Send the message in `eml_path` to `cfg.to`; returns the recipients it was sent to."""
    check_delivery(cfg)
    password = _password(cfg)
    context = tls_context(cfg)
    eml_path = Path(eml_path)
    with eml_path.open("rb") as fh:
        msg = BytesParser(policy=policy.SMTP).parse(fh)
    del msg["From"]
    del msg["To"]
    msg["From"] = cfg.sender
    msg["To"] = ", ".join(cfg.to)
    where = f"{cfg.host}:{cfg.server_port}" + ("" if cfg.tls == "none" else f" ({cfg.tls} TLS)")
    try:
        with _connect(cfg, context) as smtp:
            if cfg.username:
                smtp.login(cfg.username, password)
            refused = smtp.send_message(msg, from_addr=cfg.sender, to_addrs=list(cfg.to))
    except (OSError, smtplib.SMTPException) as exc:  # ssl.SSLError is an OSError
        raise DeliveryError(f"could not send {eml_path} via SMTP {where}: {_reason(exc)} "
                            "(the report stays on disk)") from None
    return [r for r in cfg.to if r not in refused]


def _reason(exc: BaseException) -> str:
    """One line: an unverifiable certificate says so (and where a private CA goes)."""
    if isinstance(exc, ssl.SSLCertVerificationError):
        why = exc.verify_message or exc.reason or "verification failed"
        return (f"server certificate not trusted: {why} (a private CA: set smtp.ca_file)")
    return " ".join(str(exc).split()) or type(exc).__name__

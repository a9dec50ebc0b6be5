"""Send a written summary.eml over SMTP (standard library smtplib).

Settings come from the `[smtp]` config section; the password, when a login is configured, is read from
the environment variable named by `smtp.password_env`, never from the file. Any failure (server down,
refused, TLS or login error) is one `DeliveryError` line (exit code 3); the .eml stays on disk.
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


def send_eml(eml_path: Path | str, cfg: SmtpSettings) -> list[str]:
    """Send the message in `eml_path` to `cfg.to`; returns the recipients it was sent to."""
    if not cfg.host:
        raise ConfigError("smtp.host: no SMTP server configured (set [smtp] host in the config)")
    if not cfg.to:
        raise ConfigError("smtp.to: no recipients configured")
    password = _password(cfg)
    eml_path = Path(eml_path)
    msg = BytesParser(policy=policy.SMTP).parse(eml_path.open("rb"))
    del msg["From"]
    del msg["To"]
    msg["From"] = cfg.sender
    msg["To"] = ", ".join(cfg.to)
    where = f"{cfg.host}:{cfg.port}"
    try:
        with smtplib.SMTP(cfg.host, cfg.port, timeout=cfg.timeout_s) as smtp:
            if cfg.starttls:
                smtp.starttls(context=ssl.create_default_context())
            if cfg.username:
                smtp.login(cfg.username, password)
            refused = smtp.send_message(msg, from_addr=cfg.sender, to_addrs=list(cfg.to))
    except (OSError, smtplib.SMTPException) as exc:
        reason = str(exc).replace("\n", " ") or type(exc).__name__
        raise DeliveryError(f"could not send {eml_path} via SMTP {where}: {reason} "
                            "(the report stays on disk)") from None
    return [r for r in cfg.to if r not in refused]

"""The `rmm` command's application: `app`, `fail`, `main` and the option checks every command
shares. Parses options, calls the layers, prints, sets exit codes; no business logic.

Exit codes: 0 success; 1 an alert (Pc at or above the alert threshold) where a command says so;
2 bad input (a CDM, a config, a path or an option that cannot be used); 3 delivery failure
(SMTP); 4 another run holds the lock. Every failure a user can cause is one line on stderr,
`rmm: WHAT: why`, Typer's own usage errors included (`_RmmGroup`); a traceback is a bug.
Heavy imports (matplotlib, scipy.integrate, lxml) stay inside the commands that need them.
"""

from __future__ import annotations

import math
import sys

import typer
from typer.core import TyperGroup

from rmm import __version__
from rmm.errors import RmmError

# Click's exception classes, reached through typer's public BadParameter: typer vendors Click in
# recent versions and used the click package before, so neither import path works for both.
_CLICK = {c.__name__: c for c in typer.BadParameter.__mro__}
_UsageError = _CLICK["UsageError"]
_ClickException = _CLICK["ClickException"]


def _usage_line(exc) -> str:
    """A usage error as one line: `rmm: COMMAND: what is wrong (rmm COMMAND -h for help)`."""
    ctx = exc.ctx
    text = " ".join(exc.format_message().split()).rstrip(".")
    if ctx is None or ctx.parent is None:
        return f"rmm: {text} (rmm -h for help)"
    return f"rmm: {ctx.info_name}: {text} (rmm {ctx.info_name} -h for help)"


class _RmmGroup(TyperGroup):
    """The `rmm` group: a user's error ends as one line `rmm: WHAT: why` and its exit code, in
    the installed command and under typer's CliRunner alike (both call `main`)."""

    def main(self, args=None, prog_name=None, complete_var=None, standalone_mode=True, **extra):
        try:
            rv = super().main(args, prog_name, complete_var, standalone_mode=False, **extra)
            code = rv if isinstance(rv, int) else 0
        except _UsageError as exc:
            if type(exc).__name__ == "NoArgsIsHelpError":  # plain `rmm`: the help text
                exc.show()
            else:
                typer.echo(_usage_line(exc), err=True)
            code = exc.exit_code
        except _ClickException as exc:  # Click says 1; in rmm 1 is an alert and nothing else
            typer.echo(f"rmm: {' '.join(exc.format_message().split())}", err=True)
            code = 2
        except RmmError as exc:
            typer.echo(f"rmm: {exc.one_line()}", err=True)
            code = exc.exit_code
        except OSError as exc:  # the environment (disk full, a path gone): a line, not a traceback
            typer.echo(f"rmm: {os_error_line(exc)}", err=True)
            code = 2
        if standalone_mode:
            sys.exit(code)
        return code


def os_error_line(exc: OSError, path=None) -> str:
    """`PATH: why` for an OSError (its own file name when `path` is not given)."""
    where = path if path is not None else (exc.filename if exc.filename is not None else "")
    why = exc.strerror or str(exc) or type(exc).__name__
    return f"{where}: {why}" if where != "" else why


app = typer.Typer(
    name="rmm",
    cls=_RmmGroup,
    help="Conjunction risk assessment and avoidance maneuver planning from CCSDS CDMs.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,  # help texts say "[m]" and "[montecarlo]": not markup
    context_settings={"help_option_names": ["-h", "--help"]},  # inherited by every command
)


def _print_version(value: bool) -> None:
    """`rmm --version`: the version."""
    if not value:
        return
    typer.echo(f"rmm {__version__}")
    raise typer.Exit(0)


@app.callback()
def _root(
    version: bool = typer.Option(False, "--version", is_eager=True, callback=_print_version,
                                 help="Print the version, then exit."),
) -> None:
    """Conjunction risk assessment and avoidance maneuver planning from CCSDS CDMs."""


def fail(message: str, code: int = 2) -> None:
    """Print one line on stderr and exit with `code`."""
    typer.echo(f"rmm: {message}", err=True)
    raise typer.Exit(code)


STRICT_HELP = ("Refuse CDMs that bend the standard (a unit contradicting its keyword, unknown "
               "keywords, values outside an enumeration, CDM 2.0 keywords in a 1.0 message); "
               "without it they are read and each deviation is reported as a warning.")
LENIENT_ALIAS_HELP = "Kept for compatibility: reading is lenient by default (see --strict)."


def lenient_reading(strict: bool, lenient: bool) -> bool:
    """Whether `rmm assess`, `maneuver` and `batch` read leniently: yes unless --strict.
    `--lenient` is the former spelling of the default and is accepted as a no-op."""
    if strict and lenient:
        fail("--strict and --lenient contradict each other: give one")
    return not strict


def check_hbr(hbr: float | None, *, zero_ok: bool) -> None:
    """`--hbr` of `rmm assess` (0 allowed) and `rmm maneuver` (a radius > 0): one line, exit 2,
    and the same line for a negative, NaN or infinite value in both."""
    if hbr is None:
        return
    if not math.isfinite(hbr):
        fail(f"--hbr: must be a finite radius in metres, got {hbr:g}")
    if hbr < 0:
        fail(f"--hbr: a radius cannot be negative, got {hbr:g}")
    if hbr == 0 and not zero_ok:
        fail("--hbr: must be > 0 m for maneuver planning (every Pc is 0 for a zero radius), got 0")



def main() -> None:
    try:
        app()
    except KeyboardInterrupt:
        typer.echo("rmm: interrupted", err=True)
        sys.exit(130)

"""The `rmm` command. Parses options, calls the layers, prints, sets exit codes; no business logic.

Exit codes: 0 success; 1 an alert (Pc at or above the alert threshold) where a command says so;
2 bad input (a CDM or config that cannot be used); 3 delivery failure (SMTP); 4 another run holds
the lock. Heavy imports (matplotlib, scipy.integrate, lxml) stay inside the commands that need them.
"""

from __future__ import annotations

import sys

import typer

from rmm.errors import RmmError

app = typer.Typer(
    name="rmm",
    help="Conjunction risk assessment and avoidance maneuver planning from CCSDS CDMs.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,  # help texts say "[m]" and "[montecarlo]": not markup
)


def _print_version(value: bool) -> None:
    """`rmm --version`: the version."""
    if not value:
        return
    from rmm import __version__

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


# Each command group lives in its own module and registers itself on `app`.
from rmm import cli_commands  # noqa: E402,F401


def main() -> None:
    try:
        app()
    except RmmError as exc:
        typer.echo(f"rmm: {exc.one_line()}", err=True)
        sys.exit(exc.exit_code)
    except KeyboardInterrupt:
        typer.echo("rmm: interrupted", err=True)
        sys.exit(130)

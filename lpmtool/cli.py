"""The `lpmtool` command.

Each area registers its commands from `lpmtool/commands/<area>.py` (a `register(app)` function), so this file
stays small and areas do not edit each other's code. Command modules import their heavy dependencies inside the
command functions: `lpmtool --help` stays fast and `lpmtool eval` never loads Textual.

Errors: `lpmtool.errors.BadInput` -> exit 2, `WorkFailed` -> exit 1, each as one line on stderr; Ctrl-C (SIGINT)
-> "lpmtool: interrupted", exit 130. Files are written atomically (`lpmtool.atomic`), so an interrupted command
leaves the previous files whole.
"""

from __future__ import annotations

import importlib
import sys

import click
import typer
from typer._click import exceptions as typer_click  # typer >= 0.29 vendors its own click

from lpmtool.errors import LpmError

# Usage errors, exits and aborts come from whichever click the command was declared with.
_USAGE = (click.exceptions.UsageError, typer_click.UsageError)
_EXIT = (click.exceptions.Exit, typer.Exit)
_ABORT = (click.exceptions.Abort, typer.Abort)


COMMAND_MODULES = ("grammar", "scenes", "perception", "corpus", "models", "annotate", "experiments", "execute",
                   "shell")

app = typer.Typer(
    name="lpmtool",
    help="Language-guided adaptive perception: parse an instruction, let the language-perception model (LPM) "
    "choose which perception elements run, perceive an RGB-D table scene, and ground the instruction.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    context_settings={"help_option_names": ["-h", "--help"]},
)


def _register_all() -> None:
    for name in COMMAND_MODULES:
        try:
            module = importlib.import_module(f"lpmtool.commands.{name}")
        except ModuleNotFoundError as exc:
            if exc.name == f"lpmtool.commands.{name}":
                continue
            raise
        module.register(app)


_register_all()


def main(argv: list[str] | None = None) -> int:
    """Entry point of the console script; returns (and exits with) the exit code."""
    try:
        # without standalone mode, Typer *returns* the code of `typer.Exit(code)` -- and 130 for a Ctrl-C it
        # caught as KeyboardInterrupt -- instead of raising it
        result = app(args=argv, standalone_mode=False)
        code = result if isinstance(result, int) and not isinstance(result, bool) else 0
        if code == 130:
            print("lpmtool: interrupted", file=sys.stderr)
    except LpmError as exc:
        print(f"lpmtool: error: {exc}", file=sys.stderr)
        code = exc.exit_code
    except _USAGE as exc:
        exc.show()
        code = 2
    except _EXIT as exc:
        code = exc.exit_code
    except _ABORT:
        print("lpmtool: interrupted", file=sys.stderr)
        code = 130
    except KeyboardInterrupt:
        print("lpmtool: interrupted", file=sys.stderr)
        code = 130
    except OSError as exc:  # a full disk or a read-only folder under a command: one line, not a traceback
        where = f"{exc.filename}: " if getattr(exc, "filename", None) else ""
        print(f"lpmtool: error: {where}{exc.strerror or exc}", file=sys.stderr)
        code = 1
    if argv is None:
        sys.exit(code)
    return code


if __name__ == "__main__":
    main()

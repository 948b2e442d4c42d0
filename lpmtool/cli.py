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

from lpmtool.errors import Interrupted, LpmError

# Usage errors, exits and aborts come from whichever click the command was declared with.
_USAGE = (click.exceptions.UsageError, typer_click.UsageError)
_EXIT = (click.exceptions.Exit, typer.Exit)
_ABORT = (click.exceptions.Abort, typer.Abort)


COMMAND_MODULES = ("grammar", "scenes", "perception", "corpus", "models", "annotate", "experiments", "execute",
                   "shell", "h2sl")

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


def unwrap_paragraphs(text: str | None) -> str | None:
    """A docstring's paragraphs each on one line, so that help re-wraps them to the terminal's width.

    Typer's Rich help keeps the single newlines of a docstring's later paragraphs, which then break mid-sentence
    at the source's line length. Lines that start with a list marker or an indent stay on their own line.
    """
    if not text:
        return text
    import inspect

    paragraphs = []
    for paragraph in inspect.cleandoc(text).split("\n\n"):
        lines = paragraph.splitlines()
        joined = lines[:1]
        for line in lines[1:]:
            if line.startswith((" ", "-", "*", "\b")) or joined[-1].startswith("\b"):
                joined.append(line)
            else:
                joined[-1] += " " + line.strip()
        paragraphs.append("\n".join(joined))
    return "\n\n".join(paragraphs)


def _tidy_help(typer_app: typer.Typer) -> None:
    """Unwrapped help texts for every command and group (see `unwrap_paragraphs`)."""
    for info in typer_app.registered_commands:
        if info.help:
            info.help = unwrap_paragraphs(info.help)
        elif info.callback is not None and info.callback.__doc__:
            info.callback.__doc__ = unwrap_paragraphs(info.callback.__doc__)
    for group in typer_app.registered_groups:
        if group.help:
            group.help = unwrap_paragraphs(group.help)
        if group.typer_instance is not None:
            info = group.typer_instance.info
            if isinstance(info.help, str):
                info.help = unwrap_paragraphs(info.help)
            _tidy_help(group.typer_instance)


def _flags_without_metavar() -> None:
    """``--quick`` in help, not ``--quick <bool>``: a flag takes no value, so it shows no type (Typer >= 0.29
    prints the type of every option; a flag's reads as if it wanted an argument)."""
    from typer.core import TyperOption

    display = TyperOption.display_type_rich
    if getattr(display, "_lpmtool", False):
        return

    def display_type_rich(self, ctx):  # noqa: ANN001, ANN202 - Typer's own signature
        if self.is_flag and self.metavar is None:
            return None
        return display(self, ctx)

    display_type_rich._lpmtool = True
    TyperOption.display_type_rich = display_type_rich


_register_all()
_tidy_help(app)
_flags_without_metavar()


#: Commands that can run for minutes: off a terminal they say what they do at least every 10 s.
LONG_COMMANDS = ("eval", "train", "perception", "execute", "corpus", "scenes", "agree")


def _heartbeat(args: list[str]):  # noqa: ANN202 - a context manager
    """`lpmtool.heartbeat.Heartbeat` around a long command when stderr is not a terminal."""
    import contextlib

    command = next((a for a in args if not a.startswith("-")), None)
    if command not in LONG_COMMANDS or "--help" in args or "-h" in args or sys.stderr.isatty():
        return contextlib.nullcontext()
    from lpmtool.heartbeat import Heartbeat

    return Heartbeat(command)


def _error_as_json(args: list[str], message: str, code: int) -> None:
    """With ``--json``, an error is also one JSON object on stdout (``{"error", "exit_code"}``), as the shell's
    lines are: a script reading stdout gets JSON either way (the line on stderr stays)."""
    options = args[: args.index("--")] if "--" in args else args
    if "--json" in options:
        import json

        print(json.dumps({"error": message, "exit_code": code}), flush=True)


def main(argv: list[str] | None = None) -> int:
    """Entry point of the console script; returns (and exits with) the exit code."""
    args = sys.argv[1:] if argv is None else list(argv)
    try:
        # without standalone mode, Typer *returns* the code of `typer.Exit(code)` -- and 130 for a Ctrl-C it
        # caught as KeyboardInterrupt -- instead of raising it
        with _heartbeat(sys.argv[1:] if argv is None else argv):
            result = app(args=argv, standalone_mode=False)
        code = result if isinstance(result, int) and not isinstance(result, bool) else 0
        if code == 130:
            print("lpmtool: interrupted", file=sys.stderr)
    except Interrupted as exc:
        print(f"lpmtool: {exc}", file=sys.stderr)
        code = exc.exit_code
    except LpmError as exc:
        print(f"lpmtool: error: {exc}", file=sys.stderr)
        code = exc.exit_code
        _error_as_json(args, str(exc), code)
    except _USAGE as exc:
        exc.show()
        code = 2
    except _EXIT as exc:
        code = exc.exit_code
    except _ABORT as exc:
        if isinstance(exc.__context__, EOFError):  # click turns an EOFError into Abort: not a Ctrl-C
            print(f"lpmtool: error: a file ended early (EOFError: {exc.__context__ or 'no data'})", file=sys.stderr)
            code = 1
        else:
            print("lpmtool: interrupted", file=sys.stderr)
            code = 130
    except KeyboardInterrupt:
        print("lpmtool: interrupted", file=sys.stderr)
        code = 130
    except OSError as exc:  # a full disk or a read-only folder under a command: one line, not a traceback
        where = f"{exc.filename}: " if getattr(exc, "filename", None) else ""
        print(f"lpmtool: error: {where}{exc.strerror or exc}", file=sys.stderr)
        code = 1
        _error_as_json(args, f"{where}{exc.strerror or exc}", code)
    if argv is None:
        sys.exit(code)
    return code


if __name__ == "__main__":
    main()

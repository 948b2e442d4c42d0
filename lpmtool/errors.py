"""Errors that the CLI turns into exit codes.

`BadInput` (exit 2) is the user's input being wrong: an unknown word, ungrammatical text, an unknown scene, an
invalid file. Its message is one line that names what is wrong and, where it helps, a suggestion.
`WorkFailed` (exit 1) is the work itself failing on valid input (e.g. no table found in an observation).
"""

from __future__ import annotations

import difflib
from collections.abc import Iterable


class LpmError(Exception):
    """Base class of lpmtool's user-facing errors; `exit_code` is what the CLI returns."""

    exit_code = 1


class BadInput(LpmError):
    """The input is wrong (exit code 2)."""

    exit_code = 2


class Interrupted(LpmError):
    """The command was stopped by a signal and cleaned up (exit 128 + the signal: 130 SIGINT, 143 SIGTERM)."""

    def __init__(self, message: str, exit_code: int = 130) -> None:
        super().__init__(message)
        self.exit_code = exit_code


class WorkFailed(LpmError):
    """Valid input, but the work could not be done (exit code 1)."""

    exit_code = 1


def closest(word: str, choices: Iterable[str], n: int = 3) -> list[str]:
    """The up to `n` choices closest to `word` (difflib ratio), best first."""
    return difflib.get_close_matches(word, list(choices), n=n, cutoff=0.4)


def did_you_mean(word: str, choices: Iterable[str], n: int = 3) -> str:
    """A '; did you mean a, b?' suffix, or '' when nothing is close."""
    near = closest(word, choices, n)
    return f"; did you mean {', '.join(repr(c) for c in near)}?" if near else ""

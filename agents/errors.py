"""The commands' error type and their one-line error reporting."""

from __future__ import annotations

import sys
from collections.abc import Callable, Sequence

from fvvha_gym.agents import RunFolderError


class AgentError(Exception):
    """A problem with a command's input (argument, file, configuration)."""


#: Errors that are the input's fault: reported on one line, exit status 2.
#: Anything else is a bug and keeps its traceback.
INPUT_ERRORS = (AgentError, RunFolderError, FileNotFoundError)


def run_command(main: Callable[[Sequence[str] | None], int], argv: Sequence[str] | None = None) -> int:
    """Runs a command's `main`, turning a bad input into one line on stderr."""
    try:
        return main(argv)
    except INPUT_ERRORS as error:
        print(f"error: {error}", file=sys.stderr)
        return 2

"""How every ``safetrack`` command reports a failure: one line on stderr, a documented code.

0: done; 1: the run failed (the command printed why, last); 2: bad arguments, files or
parameters (``error: <message>``, never a traceback); 130: interrupted.
"""

from __future__ import annotations

import argparse
import sys
from typing import Callable

__all__ = ["one_line", "run_command"]


def one_line(exc: BaseException) -> str:
    """The exception's message on one line."""
    return " ".join(str(exc).split())


def run_command(fn: Callable[[argparse.Namespace], int], args: argparse.Namespace) -> int:
    """Run one command and turn the expected failures into an exit code and one line."""
    try:
        return int(fn(args))
    except ValueError as exc:  # bad arguments, files or parameters (ScenarioError included)
        print(f"error: {one_line(exc)}", file=sys.stderr)
        return 2
    except OSError as exc:  # a path that cannot be read or written
        where = f" {exc.filename}" if exc.filename else ""
        print(f"error:{where}: {exc.strerror or exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("error: interrupted", file=sys.stderr)
        return 130

"""What every command module shares: the error type, the parser class, argument types and
JSON output."""
from __future__ import annotations

import argparse
import json
import sys

from wavetensor._atomic import json_default

__all__ = ["EXIT_OK", "EXIT_USAGE", "CommandError", "Parser", "UsageError", "add_json_flag",
           "power_of_two", "positive_int", "print_json", "path_arg", "refuse_unless"]

EXIT_OK = 0
EXIT_USAGE = 2      # any error: bad arguments, a user error, or an internal failure


class CommandError(Exception):
    """A user-facing error: printed as ``wavetensor <command>: error: <message>``, exit 2."""


class Parser(argparse.ArgumentParser):
    """ArgumentParser whose errors become exceptions, so that :func:`main` returns an int."""

    def error(self, message):
        raise UsageError(self, message)


class UsageError(Exception):
    def __init__(self, parser, message):
        super().__init__(message)
        self.parser = parser


def power_of_two(max_n):
    """An argparse type accepting a power of two between 2 and ``max_n``."""
    def parse(text):
        try:
            n = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
        if n < 2 or n & (n - 1) or n > max_n:
            raise argparse.ArgumentTypeError(f"{n} is not a power of two between 2 and {max_n}")
        return n
    parse.__name__ = "power_of_two"
    return parse


def add_json_flag(parser):
    """Add the common ``--json`` flag (machine-readable output on stdout)."""
    parser.add_argument("--json", action="store_true",
                        help="print the result as one JSON document on stdout")


def print_json(obj, file=None):
    """Print ``obj`` as indented JSON (numpy scalars and arrays are converted)."""
    print(json.dumps(obj, indent=2, default=json_default), file=file or sys.stdout)


def positive_int(text):
    """An argparse type accepting an integer >= 1."""
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
    if v < 1:
        raise argparse.ArgumentTypeError(f"{v} must be at least 1")
    return v


def path_arg(text):
    """An argparse type for a file or folder name: refuses an empty one ("" is not "here")."""
    if not str(text).strip():
        raise argparse.ArgumentTypeError("an empty path; give a file or folder name (use '.' "
                                         "for the working directory)")
    return text


def refuse_unless(condition, options, needs):
    """CommandError if any of ``options`` (``{"--workers": value_given}``) is given while
    ``condition`` is false: an option that does not apply is refused, never ignored."""
    if condition:
        return
    given = [opt for opt, value in options.items() if value]
    if given:
        raise CommandError(f"{', '.join(given)} appl{'y' if len(given) > 1 else 'ies'} only "
                           f"{needs}")

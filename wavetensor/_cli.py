"""The ``wavetensor`` command line (SPEC §4).

Each command lives in its own module ``wavetensor._cmd_<name>`` that exposes

    register(subparsers) -> argparse.ArgumentParser

which adds the command's parser with ``subparsers.add_parser(name, help=..., ...)`` and sets
``parser.set_defaults(func=run)``, where ``run(args) -> int | None`` does the work.  To add a
command, write that module and append its name to :data:`COMMANDS`.

Conventions for commands:

* print results on stdout; with ``--json`` (see :func:`add_json_flag`) print one JSON document
  (:func:`print_json`) and nothing else on stdout;
* report a user error by raising :class:`CommandError` (or ``ValueError``/``TypeError``/
  ``OSError`` from the library): :func:`main` prints ``wavetensor <command>: error: <message>``
  on stderr and returns exit code 2, without a traceback.  Set ``WAVETENSOR_DEBUG=1`` to get
  the traceback instead.
"""
from __future__ import annotations

import argparse
import importlib
import json
import os
import sys

from wavetensor._version import __version__

__all__ = ["COMMANDS", "CommandError", "add_json_flag", "build_parser", "main", "print_json"]

#: Command names, in the order ``wavetensor --help`` lists them; module ``_cmd_<name>`` each.
COMMANDS = [
    "families",
    "build",
    "cache",
    "slice",
    "relight",
    "bench",
    "demo",
]

EXIT_OK = 0
EXIT_USAGE = 2      # any error: bad arguments, a user error, or an internal failure


class CommandError(Exception):
    """A user-facing error: printed as ``wavetensor <command>: error: <message>``, exit 2."""


class _Parser(argparse.ArgumentParser):
    """ArgumentParser whose errors become exceptions, so that :func:`main` returns an int."""

    def error(self, message):
        raise _UsageError(self, message)


class _UsageError(Exception):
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
    print(json.dumps(obj, indent=2, default=_json_default), file=file or sys.stdout)


def _json_default(obj):
    import numpy as np

    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    raise TypeError(f"object of type {type(obj).__name__} is not JSON serializable")


def build_parser() -> argparse.ArgumentParser:
    """The top-level parser with one sub-parser per entry of :data:`COMMANDS`."""
    parser = _Parser(
        prog="wavetensor",
        description="Product-integral binding coefficients for any mix of orthogonal "
                    "wavelet bases.",
        epilog="Run 'wavetensor COMMAND --help' for the options of a command.")
    parser.add_argument("--version", action="version", version=f"wavetensor {__version__}")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND", title="commands",
                                       parser_class=_Parser)
    for name in COMMANDS:
        module = importlib.import_module(f"wavetensor._cmd_{name}")
        register = getattr(module, "register", None)
        if register is None:
            raise ImportError(f"wavetensor._cmd_{name} has no register(subparsers) function")
        register(subparsers)
        if name not in subparsers.choices:
            raise RuntimeError(f"wavetensor._cmd_{name}.register() did not add a '{name}' parser")
        sub = subparsers.choices[name]
        if sub.get_default("func") is None:
            raise RuntimeError(f"wavetensor._cmd_{name}.register() did not set func "
                               f"(use parser.set_defaults(func=...))")
    return parser


def main(argv=None) -> int:
    """Run the command line with ``argv`` (default ``sys.argv[1:]``); return the exit code."""
    parser = build_parser()
    argv = sys.argv[1:] if argv is None else list(argv)
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:            # --help / --version
        return _exit_code(exc.code)
    except _UsageError as exc:
        exc.parser.print_usage(sys.stderr)
        print(f"{exc.parser.prog}: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    if args.command is None:
        parser.print_help(sys.stderr)
        print("\nwavetensor: error: a command is required", file=sys.stderr)
        return EXIT_USAGE

    prog = f"wavetensor {args.command}"
    debug = os.environ.get("WAVETENSOR_DEBUG", "") not in ("", "0")
    try:
        code = args.func(args)
    except SystemExit as exc:
        return _exit_code(exc.code)
    except KeyboardInterrupt:
        print(f"{prog}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        # e.g. 'wavetensor families | head': stop quietly.
        try:
            sys.stdout = open(os.devnull, "w")
        except OSError:
            pass
        return EXIT_OK
    except (CommandError, ValueError, TypeError, OSError, MemoryError) as exc:
        if debug:
            raise
        print(f"{prog}: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except Exception as exc:             # a bug: say so, briefly
        if debug:
            raise
        print(f"{prog}: internal error: {type(exc).__name__}: {exc}\n"
              f"(set WAVETENSOR_DEBUG=1 for the traceback)", file=sys.stderr)
        return EXIT_USAGE
    return EXIT_OK if code is None else int(code)


def _exit_code(code):
    if code is None:
        return EXIT_OK
    if isinstance(code, int):
        return code
    print(code, file=sys.stderr)
    return EXIT_USAGE


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())

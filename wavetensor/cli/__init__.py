"""The ``wavetensor`` command line (docs/design.md §4).

Each command lives in its own module ``wavetensor.cli._<name>`` that exposes

    register(subparsers) -> argparse.ArgumentParser

which adds the command's parser with ``subparsers.add_parser(name, help=..., ...)`` and sets
``parser.set_defaults(func=run)``, where ``run(args) -> int | None`` parses nothing more,
calls one library function and prints its result: no work lives in the command line.  To add a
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
import os
import sys

from wavetensor._version import __version__
from wavetensor.cli._common import EXIT_OK, EXIT_USAGE, CommandError, Parser, UsageError

__all__ = ["COMMANDS", "CommandError", "build_parser", "main"]

#: Command names, in the order ``wavetensor --help`` lists them; module ``_<name>`` each.
COMMANDS = [
    "families",
    "build",
    "cache",
    "slice",
    "precompute",
    "store",
    "relight",
    "bench",
    "demo",
    "view",
]

def build_parser() -> argparse.ArgumentParser:
    """The top-level parser with one sub-parser per entry of :data:`COMMANDS`."""
    parser = Parser(
        prog="wavetensor",
        description="Product-integral binding coefficients for any mix of orthogonal "
                    "wavelet bases.",
        epilog="Run 'wavetensor COMMAND --help' for the options of a command.")
    parser.add_argument("--version", action="version", version=f"wavetensor {__version__}")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND", title="commands",
                                       parser_class=Parser)
    for name in COMMANDS:
        module = importlib.import_module(f"wavetensor.cli._{name}")
        register = getattr(module, "register", None)
        if register is None:
            raise ImportError(f"wavetensor.cli._{name} has no register(subparsers) function")
        register(subparsers)
        if name not in subparsers.choices:
            raise RuntimeError(f"wavetensor.cli._{name}.register() did not add a '{name}' parser")
        sub = subparsers.choices[name]
        if sub.get_default("func") is None:
            raise RuntimeError(f"wavetensor.cli._{name}.register() did not set func "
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
    except UsageError as exc:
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

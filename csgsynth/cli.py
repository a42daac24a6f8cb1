"""The ``csgsynth`` command line.

Each subcommand lives in :mod:`csgsynth.commands` as a module with
``register(subparsers)``; the module adds its parser and sets ``func`` to a function
``(args) -> int``. Errors the user can fix (:class:`~csgsynth.errors.InputError`)
print one line on stderr and exit with code 2, without a traceback.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys

from . import __version__
from .errors import CsgsynthError, InputError

# Subcommand modules, in the order `csgsynth --help` lists them.
COMMAND_MODULES = (
    "info",
    "render",
    "convert",
    "detect",
    "minimize",
    "inflate",
    "backends",
    "synthesize",
    "bound",
    "bsh",
    "bench",
    "report",
)

EXIT_OK = 0
EXIT_FAILURE = 1
EXIT_BAD_INPUT = 2


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="csgsynth",
        description="Turn 3D models (meshes, OpenSCAD programs) into compact CSG trees and BSH.",
    )
    parser.add_argument("--version", action="version", version=f"csgsynth {__version__}")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMAND_MODULES:
        module = importlib.import_module(f".commands.{name}", __package__)
        module.register(subparsers)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help(sys.stderr)
        return EXIT_BAD_INPUT
    try:
        return int(args.func(args) or 0)
    except InputError as exc:
        print(f"csgsynth: error: {_one_line(exc)}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except CsgsynthError as exc:
        print(f"csgsynth: error: {_one_line(exc)}", file=sys.stderr)
        return EXIT_FAILURE
    except KeyboardInterrupt:
        print("csgsynth: interrupted", file=sys.stderr)
        return 130
    except MemoryError:
        print("csgsynth: error: out of memory (try a smaller model or a lower sample count)", file=sys.stderr)
        return EXIT_FAILURE
    except BrokenPipeError:
        # The reader of stdout went away (``csgsynth info x | head``): not an error of
        # ours. Point stdout at devnull so that the interpreter's final flush is quiet.
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return EXIT_FAILURE


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split()) or type(exc).__name__


if __name__ == "__main__":
    sys.exit(main())

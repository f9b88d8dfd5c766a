"""The ``facecast`` command: one module per subcommand, each with ``register`` and ``run``.

A command module ``facecast.cli.NAME`` offers ``register(subparsers)``, which adds its
subparser with ``set_defaults(func=run)``, and ``run(args) -> int``, which does the work. A new
command is a new module named in ``COMMANDS`` (the order is the order of ``facecast --help``).
Helpers the commands share live once in ``facecast.cli.common``. While a command runs,
``facecast.cli.compiling`` says "compiling (first run only)" if numba compiles for over a second.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
import warnings
from collections.abc import Sequence
from contextlib import nullcontext

import facecast
from facecast.cli.common import error_text
from facecast.cli.compiling import compile_note
from facecast.errors import FacecastError

__all__ = ["COMMANDS", "build_parser", "main"]

#: The command modules, in the order ``facecast --help`` lists them.
COMMANDS: tuple[str, ...] = ("info", "encode", "adapt", "package", "decode", "fat", "lod",
                             "pose", "demo",
                             "render", "play", "face2d", "svg", "serve", "fetch", "capture",
                             "say", "lipsync", "gaze", "mix", "express", "profiles", "import",
                             "export", "gltf", "ttx", "batch")

#: The exit code after the reader of standard output went away (128 + SIGPIPE, as a shell
#: reports a program that a closed pipe stopped).
EXIT_BROKEN_PIPE = 141


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the facecast command and its subcommands."""
    parser = argparse.ArgumentParser(
        prog="facecast",
        description="MPEG-4 face animation: FAP files, face definitions, codec and adaptation.")
    parser.add_argument("--version", action="version", version=f"facecast {facecast.__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", title="commands")
    for name in COMMANDS:
        module = "import_" if name == "import" else name  # import is a Python keyword
        importlib.import_module(f"{__name__}.{module}").register(sub)
    return parser


def _show_warning(message, category, filename, lineno, file=None, line=None) -> None:
    """Warnings (a clamped value, a frame count that disagrees) as one line each."""
    print(f"facecast: warning: {message}", file=sys.stderr)


def _silence_stdout() -> None:
    """Point standard output at the null device, so the interpreter's last flush is quiet."""
    try:
        null = os.open(os.devnull, os.O_WRONLY)
        os.dup2(null, sys.stdout.fileno())
        os.close(null)
    except (OSError, ValueError):
        pass


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the facecast command; returns the exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        quiet = getattr(args, "quiet", False)
        with warnings.catch_warnings(), (nullcontext() if quiet else compile_note()):
            warnings.simplefilter("default")
            warnings.showwarning = _show_warning
            code = int(args.func(args) or 0)
            sys.stdout.flush()
            return code
    except BrokenPipeError:  # the reader (head, less) stopped reading: stop quietly
        _silence_stdout()
        return EXIT_BROKEN_PIPE
    except (FacecastError, OSError) as exc:  # OptionError is worded as the --option
        print(f"facecast: error: {error_text(exc)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130

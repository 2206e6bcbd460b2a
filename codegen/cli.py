"""Command line of tflm-codegen.

``tflm-codegen CONFIG [-o OUT]`` (short for ``tflm-codegen generate``) writes the
firmware folder; the subcommands are one module each under :mod:`codegen.commands`.
Every user error ends as one line ``error: ...`` on stderr with exit status 2;
``--debug`` shows the traceback.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from codegen import __version__
from codegen.commands import check, generate, hil, replay, report, tune
from codegen.errors import TflmError

__all__ = ["main"]

_SUBCOMMANDS = {"generate": generate, "check": check, "tune": tune, "report": report,
                "hil": hil, "replay": replay}


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="tflm-codegen",
        description="Generate, check and verify the TFLM vibration observer firmware. "
                    "Subcommands: " + ", ".join(_SUBCOMMANDS) + ".",
    )
    parser.add_argument("--version", action="version", version=f"tflm-codegen {__version__}")
    parser.add_argument("--debug", action="store_true", help="show tracebacks on errors")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    for module in _SUBCOMMANDS.values():
        module.add_subparser(subparsers)
    return parser


def _default_to_generate(args: list[str]) -> list[str]:
    """``tflm-codegen [--debug] CONFIG ...`` is ``tflm-codegen [--debug] generate CONFIG ...``."""
    position = 0
    while position < len(args) and args[position] == "--debug":
        position += 1
    if position < len(args) and args[position] not in (*_SUBCOMMANDS, "-h", "--help",
                                                        "--version"):
        return [*args[:position], "generate", *args[position:]]
    return args


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``tflm-codegen`` console script; returns the exit status."""
    args_list = _default_to_generate(list(sys.argv[1:] if argv is None else argv))
    parser = _parser()
    args = parser.parse_args(args_list)
    if args.command is None:
        parser.print_usage(sys.stderr)
        print("error: a COMMAND is required", file=sys.stderr)
        return 2
    try:
        return args.func(args)
    except TflmError as exc:
        if args.debug:
            raise
        print(f"error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())

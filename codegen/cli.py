"""Command line of tflm-codegen.

``tflm-codegen CONFIG [-o OUT]`` (short for ``tflm-codegen generate``) writes the
firmware folder. The subcommands are one module each exposing ``add_subparser()``,
registered in the entry-point group :data:`ENTRY_POINT_GROUP` (``pyproject.toml``): the
design-time ones under :mod:`tflm_codegen.commands`, ``hil`` and ``replay`` under
:mod:`tflm_codegen.firmware_sim.commands`, so this module imports neither. Every user
error ends as one line ``error: ...`` on stderr with exit status 2; ``--debug`` shows the
traceback.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from importlib.metadata import EntryPoint, entry_points
from typing import NoReturn

from tflm_codegen import __version__
from tflm_codegen.errors import TflmError, one_line

__all__ = ["ENTRY_POINT_GROUP", "main"]

ENTRY_POINT_GROUP = "tflm_codegen.commands"
"""Entry-point group of the subcommands (name -> module with ``add_subparser()``)."""

_ORDER = ("init", "generate", "check", "tune", "report", "hil", "replay", "identify",
          "frame")
"""Order of the subcommands in the help; any other registered one follows by name."""


class _CommandsUnavailableError(TflmError):
    """The installation registers no subcommand, or one that cannot be loaded."""


def _commands() -> list[EntryPoint]:
    """The registered subcommands in help order."""
    found = {ep.name: ep for ep in entry_points(group=ENTRY_POINT_GROUP)}
    if not found:
        raise _CommandsUnavailableError(f"no subcommands registered (entry-point group "
                               f"{ENTRY_POINT_GROUP} is empty); reinstall tflm-codegen")
    rank = {name: i for i, name in enumerate(_ORDER)}
    return sorted(found.values(), key=lambda ep: (rank.get(ep.name, len(_ORDER)), ep.name))


class _OneLineParser(argparse.ArgumentParser):
    """argparse, whose usage errors are one ``error:`` line (usage stays with ``--help``);
    the subcommands' parsers are of this class too."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"error: {self.prog}: {one_line(message)}; see {self.prog} --help\n")


def _parser(commands: Sequence[EntryPoint]) -> argparse.ArgumentParser:
    parser = _OneLineParser(
        prog="tflm-codegen",
        description="Generate, check and verify the TFLM vibration observer firmware. "
                    "Subcommands: " + ", ".join(ep.name for ep in commands) + ".",
    )
    parser.add_argument("--version", action="version", version=f"tflm-codegen {__version__}")
    parser.add_argument("--debug", action="store_true", help="show tracebacks on errors")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    for ep in commands:
        try:
            module = ep.load()
        except ImportError as exc:
            raise _CommandsUnavailableError(f"subcommand {ep.name} cannot be loaded ({ep.value}: "
                                   f"{exc}); reinstall tflm-codegen") from None
        module.add_subparser(subparsers)
    return parser


def _default_to_generate(args: list[str], names: Sequence[str]) -> list[str]:
    """``tflm-codegen [--debug] CONFIG ...`` is ``tflm-codegen [--debug] generate CONFIG ...``."""
    position = 0
    while position < len(args) and args[position] == "--debug":
        position += 1
    if position < len(args) and args[position] not in (*names, "-h", "--help", "--version"):
        return [*args[:position], "generate", *args[position:]]
    return args


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``tflm-codegen`` console script; returns the exit status."""
    args_list = list(sys.argv[1:] if argv is None else argv)
    try:
        commands = _commands()
        parser = _parser(commands)
    except _CommandsUnavailableError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    args = parser.parse_args(_default_to_generate(args_list, [ep.name for ep in commands]))
    if args.command is None:
        print("error: a COMMAND is required; one of "
              f"{', '.join(ep.name for ep in commands)} (see tflm-codegen --help)",
              file=sys.stderr)
        return 2
    try:
        return args.func(args)
    except TflmError as exc:
        if args.debug:
            raise
        print(f"error: {one_line(str(exc))}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())

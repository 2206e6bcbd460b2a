"""``tflm-codegen init [PATH] [--force]``: write a commented starting config.

Writes the shipped example ``examples/paper_table1.yaml`` (the arm of the paper's Table 1,
every key commented, the recommended design) verbatim to PATH (default ``gains.yaml``), so
a new user starts in one command and the file never drifts from the example the tests
check. Edit its ``plant:`` section for your arm: every physical parameter is required,
none has a default. An existing PATH is refused (exit 2, one line) unless ``--force``; the
file is written atomically and is yours from the start (no manifest entry, see
:func:`tflm_codegen.emit.output.write_files`).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from tflm_codegen.emit.output import write_files
from tflm_codegen.emit.resources import STARTING_CONFIG, example_dir
from tflm_codegen.errors import ConfigError

__all__ = ["add_subparser"]


def add_subparser(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("init", help="write a commented starting config",
                                   description=__doc__)
    parser.add_argument("path", nargs="?", default="gains.yaml", metavar="PATH",
                        help="config file to write (default gains.yaml)")
    parser.add_argument("--force", action="store_true", help="overwrite an existing PATH")
    parser.set_defaults(func=_run)


def _run(args: argparse.Namespace) -> int:
    path = Path(args.path)
    if path.is_dir():
        raise ConfigError("PATH", f"{path} is a folder", "a file path is allowed")
    if (path.exists() or path.is_symlink()) and not args.force:
        raise ConfigError("PATH", f"{path} exists", "a new file path is allowed (or --force "
                          "to overwrite it)")
    write_files({path: (example_dir() / STARTING_CONFIG).read_bytes()}, "PATH", record=False)
    print(f"wrote {path} (the arm of the paper's Table 1: edit plant: for yours; then "
          f"tflm-codegen check {path})")
    return 0

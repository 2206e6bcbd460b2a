"""``tflm-codegen CONFIG [-o OUT]``: design the observer and write the firmware folder.

Default ``OUT`` is ``build/<name>``. The design is refused (exit 2, nothing written) when
it is unstable or unobservable; the folder is written atomically.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from codegen.config import load_config
from codegen.design_report import build_report
from codegen.emit import emit_files
from codegen.observer import design_observer
from codegen.output import write_folder

__all__ = ["add_subparser", "generate"]


def add_subparser(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "generate", help="write the firmware folder (also: tflm-codegen CONFIG)",
        description=__doc__)
    parser.add_argument("config", help="gains.yaml")
    parser.add_argument("-o", "--out", type=Path, default=None,
                        help="output folder (default build/<name>)")
    parser.set_defaults(func=_run)


def generate(config_path: str | Path, out: Path | None = None) -> Path:
    """Validate, design, emit and write; returns the output folder."""
    config = load_config(config_path)
    design = design_observer(config)
    design.require_usable()
    files = emit_files(config, design, build_report(config, design))
    out = out if out is not None else Path("build") / config.name
    write_folder(out, files)
    return out


def _run(args: argparse.Namespace) -> int:
    out = generate(args.config, args.out)
    print(f"wrote {out}")
    return 0

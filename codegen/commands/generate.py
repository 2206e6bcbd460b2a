"""``tflm-codegen CONFIG [-o OUT]``: design the observer and write the firmware folder.

Default ``OUT`` is ``build/<name>``. The design is refused (exit 2, nothing written) when
it is unstable or unobservable; the folder is written atomically.
"""

from __future__ import annotations

import argparse
from pathlib import Path

__all__ = ["add_subparser"]


def add_subparser(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "generate", help="write the firmware folder (also: tflm-codegen CONFIG)",
        description=__doc__)
    parser.add_argument("config", help="gains.yaml")
    parser.add_argument("-o", "--out", type=Path, default=None,
                        help="output folder (default build/<name>)")
    parser.set_defaults(func=_run)


def _run(args: argparse.Namespace) -> int:
    from tflm_codegen.config.document import load_config

    config = load_config(args.config)
    from tflm_codegen.emit.pipeline import generate_config  # heavy (CasADi, SciPy)

    out = generate_config(config, args.out)
    print(f"wrote {out}")
    return 0

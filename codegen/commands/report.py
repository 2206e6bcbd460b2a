"""``tflm-codegen report CONFIG [-o DIR]``: the paper's section 4 reproduced for a config.

Designs the observer (refused designs: exit 2, nothing written), runs the section 4
scenario for the conventional (CO, K_p = 0) and the improved observer (ILO) against the
FE truth plant and writes, atomically, into DIR (default ``build/<name>-report``):
``report.md`` (what was run, CO vs ILO error table) and ``fig5_slider_position.png``,
``fig6_slider_velocity.png``, ``fig7_vibration.png``, ``fig8_vibration_error.png``
(the paper's Figs. 5–8). A previous report in DIR is replaced; other files in DIR are
left alone (:mod:`tflm_codegen.emit.output`), and one in the way of a report file is
refused before the run.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from tflm_codegen.config.document import load_config
from tflm_codegen.emit.output import check_output, write_folder
from tflm_codegen.report.paper_section4 import FIGURES, report_files, run_section4

__all__ = ["REPORT_FILES", "add_subparser", "default_folder"]

REPORT_FILES = ("report.md", *FIGURES)
"""Every file of a report folder."""


def add_subparser(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("report", help="reproduce the paper's section 4 (figures, "
                                   "error table)", description=__doc__)
    parser.add_argument("config", help="gains.yaml")
    parser.add_argument("-o", "--out", default=None,
                        help="report folder (default build/<name>-report)")
    parser.set_defaults(func=_run)


def default_folder(name: str) -> Path:
    """``build/<name>-report`` (relative to the working folder)."""
    return Path("build") / f"{name}-report"


def _run(args: argparse.Namespace) -> int:
    config = load_config(args.config)
    out = Path(args.out) if args.out is not None else default_folder(config.name)
    check_output(out, REPORT_FILES, "-o")
    files = report_files(run_section4(config), str(args.config))
    write_folder(out, files, "-o")
    print(f"wrote {out} ({', '.join(files)})")
    return 0

"""``tflm-codegen report CONFIG [-o DIR] [--workers W | --scheduler ADDRESS]``: the paper's
section 4 reproduced for a config, with robustness maps.

Designs the observer (refused designs: exit 2, nothing written), runs the config's
scenario for the improved observer (ILO) and the baselines (conventional observer CO,
also started at the measured position; static mode-shape estimate) against the FE truth
plant, sweeps payload, stiffness, tip noise and move acceleration over the envelope (on
Dask workers, as ``tune``), and writes, atomically, into DIR (default
``build/<name>-report``): ``report.md`` (what was run, error table, robustness table),
``fig5_slider_position.png``, ``fig6_slider_velocity.png``, ``fig7_vibration.png``,
``fig8_vibration_error.png`` (the paper's Figs. 5–8) and ``robustness.png``. A previous
report in DIR is replaced; other files in DIR are left alone
(:mod:`tflm_codegen.emit.output`), and one in the way of a report file is refused before
the run.

Progress goes to stderr (a bar on a terminal, plain lines elsewhere:
:mod:`tflm_codegen.commands.progress`): the scenario run, the robustness maps' levels
simulated and then scored, each with an ETA, the figures. Standard output gets the
``wrote`` line only.
"""

from __future__ import annotations

import argparse
import sys
from functools import partial
from pathlib import Path

from tflm_codegen.commands.helpers import add_executor_options, executor_option
from tflm_codegen.commands.progress import Counter, Phases, stage
from tflm_codegen.emit.output import check_output, write_folder

__all__ = ["add_subparser", "default_folder", "report_entries"]


def report_entries() -> tuple[str, ...]:
    """Every file of a report folder."""
    from tflm_codegen.report.paper_section4 import FIGURES, ROBUSTNESS_FIGURE
    return ("report.md", *FIGURES, ROBUSTNESS_FIGURE)


def add_subparser(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("report", help="reproduce the paper's section 4 (figures, "
                                   "error table)", description=__doc__)
    parser.add_argument("config", help="gains.yaml")
    parser.add_argument("-o", "--out", default=None,
                        help="report folder (default build/<name>-report)")
    add_executor_options(parser)
    parser.set_defaults(func=_run)


def default_folder(name: str) -> Path:
    """``build/<name>-report`` (relative to the working folder)."""
    return Path("build") / f"{name}-report"


def _run(args: argparse.Namespace) -> int:
    from tflm_codegen.config.document import load_config

    config = load_config(args.config)
    from tflm_codegen.report.paper_section4 import report_files, run_section4  # heavy

    out = Path(args.out) if args.out is not None else default_folder(config.name)
    check_output(out, report_entries(), "-o")
    announce = partial(stage, sys.stderr, "report")
    executor = executor_option(args, announce)
    try:
        with Phases(sys.stderr, "report: robustness maps", "levels") as sweeps:
            run = run_section4(config, executor, announce, sweeps)
    finally:
        executor.close()
    with Counter(sys.stderr, "report: figures", "figures") as drawn:
        files = report_files(run, str(args.config), drawn)
    write_folder(out, files, "-o")
    print(f"wrote {out} ({', '.join(files)})")
    return 0


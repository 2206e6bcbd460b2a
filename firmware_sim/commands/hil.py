"""``tflm-codegen hil CONFIG``: hardware-in-the-loop run of the generated firmware over CAN.

Generates and builds the firmware of CONFIG, runs it against the Python FE plant (the
section 4 scenario) over a CAN lane and writes, atomically, into DIR (default
``build/<name>-hil``): the bus log (``bus.log``, candump ``-L``; ``--log`` picks another
name or python-can format), ``hil.csv`` (per sample: truth, measurements, ILO estimates
from the firmware's frames, CO estimates of the Python float64 conventional observer on
the same measurements), ``summary.json``, figures ``fig5..fig8*.png`` and ``firmware/``
(the generated folder, for ``tflm-codegen replay``). A previous run's files in DIR are
replaced; other files (e.g. a ``*-replay`` folder of ``tflm-codegen replay``) are left alone,
and one in the way of an output file is refused before the run
(:mod:`tflm_codegen.emit.output`).

Lanes: ``vcan`` (kernel SocketCAN, the firmware's SocketCAN port as a process), ``uml``
(the same inside User-Mode Linux, for kernels without CAN; this command re-runs itself
there), ``inproc`` (the application as a library in this process on python-can's virtual
bus; for quick checks only), ``pil`` (processor in the loop: the Cortex-M4F image, built as
for flashing, on qemu-system-arm -M mps2-an386 with exact instruction counting, CAN as
python-can slcan over its UART; the summary adds the execution profile: instructions per
receive, process and sample, stack high-water mark, CPU load at ``pil.cpu_hz``). Default:
vcan if the kernel has the channel, else uml; a line on stderr says so before UML starts,
and what its first-time set-up fetches and where. When ``--lane vcan`` cannot open the
channel, the error says how to create a native one.
Modes: ``lockstep`` (firmware in event mode, one sample at a time, as fast as the bus
allows) and ``realtime`` (paced at the sample time over a modelled bus: the sensor node's
clock drifts against the firmware's (``--drift-ppm``), its frames leave with jitter
(``--jitter-us``) and may be lost, duplicated or reordered (``--loss``, ``--duplicates``,
``--reorder``, ``--bus-seed``); the firmware runs on its own timer (``--scheduling
periodic``, the default, as an observer node publishing cyclic estimate frames does) or
steps on each sensor frame (``--scheduling event``); deadline misses, latency and jitter
are reported). ``--firmware DIR`` runs a folder generated from CONFIG (its C changed, say)
instead of generating one.

Every estimate is scored against the truth of the sample it answers (the estimate frames
carry its counter). The summary ends with the verdict: at each point the firmware's error
next to the static estimate's and the CO's on the same rows, and the samples updated,
predicted, restarted and lost.

Progress goes to stderr (:mod:`tflm_codegen.commands.progress`: a bar on a terminal, plain
lines elsewhere): a line per step before the run (generating, building and starting the
firmware; for ``uml`` first the line saying why and what it sets up), then the samples run
with an ETA and a final line. The summary table goes to stdout. Exit status 0 when the
firmware beats the static estimate and the CO at every point and lost no sample, 1 when it
does not (``--exit-zero``: 0 anyway; the verdict line stays); 2 on bad input (nothing
written); the inner run's status for ``--lane uml``.
"""

from __future__ import annotations

import argparse
import sys
from functools import partial
from pathlib import Path
from typing import TYPE_CHECKING

from tflm_codegen.commands.helpers import (
    choice_option,
    integer_option,
    number_option,
)
from tflm_codegen.commands.progress import Counter, stage
from tflm_codegen.emit.output import MANIFEST, check_output
from tflm_codegen.emit.versions import check_generator_versions
from tflm_codegen.errors import ConfigError

if TYPE_CHECKING:
    from tflm_codegen.firmware_sim.hil.modes import Lane, Mode
    from tflm_codegen.firmware_sim.toolchain.scheduling import Scheduling

__all__ = ["add_subparser", "default_folder", "hil_entries"]

_BUS_OPTIONS = (("--drift-ppm", "drift_ppm", "relative drift of the sensor node's clock, ppm "
                 "(positive: its samples come further apart)"),
                ("--jitter-us", "jitter_us", "half-width of the uniform send jitter, µs"),
                ("--loss", "loss", "probability that a frame is lost"),
                ("--duplicates", "duplicates", "probability that a frame goes out twice"),
                ("--reorder", "reorder", "probability that a sample's frames go out after the "
                 "next sample's"))
"""Realtime bus-model options: (option, BusModel field, help)."""


def hil_entries() -> tuple[str, ...]:
    """Entries of a HIL folder besides the bus log (records, figures, ``firmware``)."""
    from tflm_codegen.firmware_sim.hil.records import CSV_FILE, SUMMARY_FILE
    from tflm_codegen.firmware_sim.hil.run import FIRMWARE_FOLDER
    from tflm_codegen.report.paper_section4 import FIGURES

    return (CSV_FILE, SUMMARY_FILE, *FIGURES, FIRMWARE_FOLDER)


def add_subparser(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("hil", help="hardware-in-the-loop run over CAN (vcan, uml, "
                                   "inproc, pil)", description=__doc__,
                                   formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("config", help="gains.yaml")
    parser.add_argument("--lane", default=None,
                        help="vcan, uml, inproc or pil (default vcan if the kernel has "
                             "--channel, else uml)")
    parser.add_argument("--mode", default="lockstep", help="lockstep (default) or realtime")
    parser.add_argument("--channel", default=None,
                        help="CAN interface (default vcan0); pil: the channel name written "
                             "into the bus log (default uart0)")
    parser.add_argument("--out", "-o", default=None,
                        help="output folder (default build/<name>-hil)")
    parser.add_argument("--steps", default=None,
                        help="samples to run (default the whole scenario)")
    parser.add_argument("--log", default="bus.log",
                        help="bus log file name in DIR; its suffix picks the format: .log "
                             "(candump -L, default), .asc, .blf, .csv, .trc, .db, .mf4 (needs "
                             "asammdf); .log, .asc, .csv, .trc also as .gz (e.g. bus.log.gz)")
    parser.add_argument("--scheduling", default=None,
                        help="realtime: periodic (default: the firmware on its own timer) or "
                             "event (it steps on each sensor frame)")
    for option, field, text in _BUS_OPTIONS:
        parser.add_argument(option, default=None, dest=field,
                            help=f"realtime: {text} (default {getattr(_default_bus(), field):g})")
    parser.add_argument("--bus-seed", default=None,
                        help="realtime: seed of the bus model's draws (default 0)")
    parser.add_argument("--firmware", default=None,
                        help="run this folder generated from CONFIG instead of generating one")
    parser.add_argument("--exit-zero", action="store_true",
                        help="exit 0 even when the verdict fails (the verdict line stays)")
    parser.add_argument("--as-lane", default=None, help=argparse.SUPPRESS)
    parser.set_defaults(func=_run)


def _default_bus():
    """The default realtime bus (:data:`tflm_codegen.firmware_sim.hil.bus_model.DEFAULT_BUS`)."""
    from tflm_codegen.firmware_sim.hil.bus_model import DEFAULT_BUS

    return DEFAULT_BUS


def default_folder(name: str) -> Path:
    """``build/<name>-hil`` (relative to the working folder)."""
    return Path("build") / f"{name}-hil"


def _run(args: argparse.Namespace) -> int:
    from tflm_codegen.firmware_sim.hil.modes import (
        LANES,
        MODES,
        log_suffix_ok,
        log_suffixes_text,
        missing_log_package,
    )
    from tflm_codegen.firmware_sim.hil.uml import choose_lane

    check_generator_versions()
    mode = choice_option("--mode", args.mode, tuple(MODES))
    lane = choice_option("--lane", args.lane, LANES) if args.lane is not None else None
    steps = integer_option("--steps", args.steps) if args.steps is not None else None
    if not log_suffix_ok(args.log):
        raise ConfigError("--log", f"{args.log!r} is not a log file name",
                          f"a plain file name ending in {log_suffixes_text()} is allowed")
    package = missing_log_package(args.log)
    if package is not None:
        raise ConfigError("--log", f"writing {args.log} needs the optional package {package}, "
                          f"which is not installed (pip install {package})",
                          "another format (.log, .asc, .blf, .csv, .trc, .db) is allowed")
    scheduling = (choice_option("--scheduling", args.scheduling, MODES["realtime"])
                  if args.scheduling is not None else None)
    bus = _bus_model(args, mode)
    if scheduling not in (None, *MODES[mode]):
        raise ConfigError("--scheduling", f"{scheduling} is not a scheduling of lockstep runs",
                          "event (the default of --mode lockstep) is allowed; periodic runs "
                          "with --mode realtime")
    if args.firmware is not None and not Path(args.firmware).is_dir():
        raise ConfigError("--firmware", f"{args.firmware} is not a folder",
                          "a folder generated by tflm-codegen from CONFIG is allowed")
    if args.firmware is not None:
        from tflm_codegen.emit.output import settle_folder

        settle_folder(Path(args.firmware), "--firmware")   # a generate killed while writing
    from tflm_codegen.config.document import load_config  # NumPy: after parsing

    config = load_config(args.config)
    if bus is not None:
        bus.check(config.observer.sample_time)
    samples = round(config.scenario.duration / config.observer.sample_time)
    if steps is not None and steps > samples:
        raise ConfigError("--steps", f"{steps} samples is more than the scenario has",
                          f"1..{samples} (scenario.duration / observer.sample_time) is allowed")
    out = Path(args.out) if args.out is not None else default_folder(config.name)
    _check_folder(out, args.log)
    if lane == "pil" and mode == "realtime":
        raise ConfigError("--mode", "realtime is not a mode of the pil lane",
                          "lockstep is allowed (under -icount the emulated board's clock "
                          "follows the host's only while it sleeps)")
    chosen = lane or choose_lane(args.channel or "vcan0")
    args.channel = args.channel or ("uart0" if chosen == "pil" else "vcan0")
    if chosen == "uml":
        print(_uml_notice(args.channel, by_default=lane is None), file=sys.stderr)
        return _run_in_uml(args, mode, out)
    return _run_here(args, chosen, mode, steps, out, scheduling, bus)


def _bus_model(args: argparse.Namespace, mode: Mode):
    """The realtime bus model of the options (None for lockstep, which takes none)."""
    given = [option for option, field, _ in _BUS_OPTIONS if getattr(args, field) is not None]
    if args.bus_seed is not None:
        given.append("--bus-seed")
    if mode != "realtime":
        if given:
            raise ConfigError(given[0], "models the bus of a realtime run",
                              "--mode realtime is required with it")
        return None
    from dataclasses import replace

    values = {field: number_option(option, getattr(args, field))
              for option, field, _ in _BUS_OPTIONS if getattr(args, field) is not None}
    if args.bus_seed is not None:
        values["seed"] = integer_option("--bus-seed", args.bus_seed, (0, 2**32 - 1))
    return replace(_default_bus(), **values)


def _uml_notice(channel: str, by_default: bool) -> str:
    """The one line saying why the run goes into User-Mode Linux and what that sets up."""
    from tflm_codegen.firmware_sim.hil.uml import default_cache_dir, setup_notice

    why = f"this kernel has no {channel}, so " if by_default else ""
    setup = setup_notice()
    what = (f"; first time: the project {setup}" if setup is not None
            else f" (set up in {default_cache_dir()})")
    return (f"hil: {why}the run goes inside User-Mode Linux with kernel SocketCAN{what}; "
            "--lane vcan (a native vcan interface) or --lane inproc (no kernel CAN) choose "
            "another lane")


def _run_here(args: argparse.Namespace, lane: Lane, mode: Mode, steps: int | None,
              out: Path, scheduling: Scheduling | None, bus) -> int:
    from tflm_codegen.emit.output import write_folder
    from tflm_codegen.firmware_sim.hil.records import summary_lines
    from tflm_codegen.firmware_sim.hil.run import run_hil

    label = f"hil {args.as_lane or lane} {mode}"
    with Counter(sys.stderr, label, "samples") as samples:
        run = run_hil(args.config, lane, mode, args.channel, steps, args.log, progress=samples,
                      label=args.as_lane, scheduling=scheduling, bus_model=bus,
                      firmware=Path(args.firmware) if args.firmware is not None else None,
                      stage=partial(stage, sys.stderr, label))
    write_folder(out, run.files, "--out")
    print("\n".join(summary_lines(run.records.summary, run.config.observer.points)))
    print(f"wrote {out} ({args.log}, {', '.join(hil_entries())})")
    return 0 if run.records.summary["verdict"]["passed"] or args.exit_zero else 1


def _run_in_uml(args: argparse.Namespace, mode: Mode, out: Path) -> int:
    """This command with ``--lane vcan`` inside UML (absolute paths: nothing hangs on the
    working folder)."""
    from tflm_codegen.firmware_sim.hil.run import run_in_uml_lane

    argv = ["hil", str(Path(args.config).absolute()), "--lane", "vcan", "--mode", mode,
            "--channel", args.channel, "--out", str(out.absolute()), "--log", args.log,
            "--as-lane", "uml"]
    if args.steps is not None:
        argv += ["--steps", str(args.steps)]
    for option, value in [*((option, getattr(args, field)) for option, field, _ in _BUS_OPTIONS),
                          ("--bus-seed", args.bus_seed), ("--scheduling", args.scheduling)]:
        if value is not None:
            argv += [option, str(value)]
    if args.firmware is not None:
        argv += ["--firmware", str(Path(args.firmware).absolute())]
    if args.exit_zero:
        argv.append("--exit-zero")
    if args.debug:
        argv.insert(0, "--debug")
    return run_in_uml_lane(argv)


def _check_folder(out: Path, log_name: str) -> None:
    """Refuse before the run what the final write would refuse (the firmware's manifest
    stands for the ``firmware/`` folder, whose files are known only after generating)."""
    from tflm_codegen.firmware_sim.hil.run import FIRMWARE_FOLDER

    entries = [e for e in hil_entries() if e != FIRMWARE_FOLDER]
    check_output(out, [log_name, *entries, f"{FIRMWARE_FOLDER}/{MANIFEST}"], "--out")


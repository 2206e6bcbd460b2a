"""One hardware-in-the-loop run, from a config to its records (``tflm-codegen hil``).

:func:`run_hil` designs the observer, generates the firmware folder, builds it for the lane,
opens the lane (:func:`tflm_codegen.firmware_sim.hil.lanes.open_lane`), runs the plant node
(:mod:`tflm_codegen.firmware_sim.hil.plant_node`) in lockstep or real time with a
:func:`~tflm_codegen.firmware_sim.hil.bus_log.log_writer` recording the bus, and returns
every output file (:mod:`tflm_codegen.firmware_sim.hil.records`), which the caller writes
atomically:

* ``bus.log`` (candump ``-L`` as can-utils writes it; any suffix of
  :data:`~tflm_codegen.firmware_sim.hil.modes.LOG_SUFFIXES` works, e.g. ``bus.asc``,
  ``bus.blf``, ``bus.log.gz``: :func:`~tflm_codegen.firmware_sim.hil.bus_log.log_writer`):
  every frame on the bus, timestamps never stepping backwards;
* ``hil.csv``, ``summary.json``, ``fig5..fig8*.png``;
* ``firmware/``: the generated folder that ran (for ``tflm-codegen replay``).

In the ``pil`` lane the summary also holds the image's execution profile (``profile``:
instructions per rx, process and sample, stack high-water mark, CPU load at
``pil.cpu_hz``; :meth:`tflm_codegen.firmware_sim.toolchain.pil.PilProfile.summary`).

The ``uml`` lane is this run inside User-Mode Linux: :func:`run_in_uml_lane` re-executes
the command there with ``--lane vcan`` (files land on the shared root file system).
"""

from __future__ import annotations

import json
import os
import shutil
import sys
import tempfile
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from tflm_codegen.config.document import Config, load_config
from tflm_codegen.design.observer import design_observer
from tflm_codegen.emit.pipeline import generate
from tflm_codegen.firmware_sim.hil.bus_log import log_writer
from tflm_codegen.firmware_sim.hil.bus_model import DEFAULT_BUS, BusModel
from tflm_codegen.firmware_sim.hil.can_codec import CanCodec
from tflm_codegen.firmware_sim.hil.lanes import LaneError, open_lane
from tflm_codegen.firmware_sim.hil.modes import LOG_SUFFIXES, MODES, Lane, Mode, log_suffix_ok
from tflm_codegen.firmware_sim.hil.plant_node import PlantNode, Progress
from tflm_codegen.firmware_sim.hil.records import HilRecords, build_records
from tflm_codegen.firmware_sim.toolchain.scheduling import Scheduling

__all__ = ["FIRMWARE_FOLDER", "LOG_SUFFIXES", "MODES", "TRANSPORTS", "HilRun",
           "log_suffix_ok", "run_hil", "run_in_uml_lane", "uml_lane_command"]

TRANSPORTS = {"vcan": "kernel SocketCAN, firmware process",
              "inproc": "python-can virtual, firmware library in-process",
              "uml": "kernel SocketCAN inside User-Mode Linux",
              "pil": "python-can slcan over the UART of the Cortex-M4F image on qemu mps2-an386"}

FIRMWARE_FOLDER = "firmware"


def _silent(text: str) -> None:
    return None


@dataclass(frozen=True)
class HilRun:
    """A finished run: its records and every file to write (relative path -> bytes)."""

    config: Config
    records: HilRecords
    files: dict[str, bytes]


def run_hil(config_path: str | Path, lane: Lane, mode: Mode, channel: str = "vcan0",
            steps: int | None = None, log_name: str = "bus.log",
            progress: Progress | None = None, answer_timeout: float = 0.5,
            label: str | None = None, scheduling: Scheduling | None = None,
            bus_model: BusModel | None = None, firmware: Path | None = None,
            stage: Callable[[str], None] | None = None) -> HilRun:
    """Run the scenario of ``config_path`` against the firmware on ``lane``.

    Parameters
    ----------
    config_path : path
        ``gains.yaml``.
    lane : Lane
        ``vcan``, ``inproc`` or ``pil`` (``uml``: see :func:`run_in_uml_lane`).
    mode : Mode
        ``lockstep`` (firmware in event mode) or ``realtime`` (paced by the bus model).
    channel : str
        CAN interface.
    steps : int, optional
        Samples to run (default the whole scenario).
    log_name : str
        File name of the bus log; its suffix chooses the python-can writer.
    progress : callable, optional
        ``progress(done, total)``.
    answer_timeout : float
        Lockstep wait for one answer, s.
    label : str, optional
        Lane name recorded in the summary (default ``lane``).
    scheduling : Scheduling, optional
        Firmware scheduling, one of :data:`MODES` of ``mode`` (default its first).
    bus_model : BusModel, optional
        Realtime: the bus between the sensor node and the firmware (default
        :data:`DEFAULT_BUS`).
    firmware : Path, optional
        A generated folder to run instead of generating one (e.g. one whose C was
        changed); it must come from this config (its ``report.json`` config hash).
    stage : callable, optional
        ``stage(text)`` announces each step: generating the firmware, building and
        starting it on the lane, writing the records (default: nothing).

    Returns
    -------
    HilRun

    Raises
    ------
    tflm_codegen.errors.TflmError
        Invalid config, refused design, a lane that cannot be opened, out-of-range values.
    """
    if mode not in MODES:
        raise LaneError(f"--mode: {mode!r} is not a mode; lockstep or realtime is allowed")
    scheduling = scheduling or MODES[mode][0]
    if scheduling not in MODES[mode]:
        raise LaneError(f"--scheduling: {scheduling} is not a scheduling of --mode {mode}; "
                        f"{' or '.join(MODES[mode])} is allowed")
    bus_model = (bus_model or DEFAULT_BUS) if mode == "realtime" else None
    announce = stage if stage is not None else _silent
    config = load_config(config_path)
    design = design_observer(config)
    design.require_usable()
    if bus_model is not None:
        bus_model.check(config.observer.sample_time)
    with tempfile.TemporaryDirectory(prefix="tflm-hil-") as tmp:
        work = Path(tmp)
        out = work / FIRMWARE_FOLDER
        if firmware is None:
            announce("generating the firmware")
            generate(config_path, out)
        else:
            announce(f"taking the firmware folder {firmware}")
            _copy_firmware(Path(firmware), config.config_hash, out)
        codec = CanCodec.from_folder(out)
        log_path = work / log_name
        announce(_START.get(lane, f"opening the {lane} lane"))
        with open_lane(lane, out, work / "build", channel, scheduling,
                       sample_time=config.observer.sample_time,
                       realtime=mode == "realtime") as (bus, running):
            logger = log_writer(log_path)
            try:
                node = PlantNode(config, codec, bus, [logger], answer_timeout=answer_timeout)
                log = (node.run_lockstep(steps, progress) if mode == "lockstep"
                       else node.run_realtime(steps, progress, bus_model=bus_model))
            finally:
                logger.stop()
            stopped = running.stop()
            profile = getattr(running, "profile", None)
        announce("writing the records and figures")
        run_info: dict[str, Any] = {
            "name": config.name, "config": str(config_path), "config_hash": config.config_hash,
            "lane": label or lane, "transport": TRANSPORTS[label or lane], "mode": mode,
            "scheduling": scheduling, "channel": channel, "log": log_name,
            "bus": bus_model.describe() if bus_model is not None else None,
            "firmware": stopped.stderr.strip() or f"exit status {stopped.returncode}"}
        if profile is not None:
            run_info["profile"] = profile.summary(config.pil.cpu_hz, config.observer.sample_time,
                                                  config.pil.load_warning)
        records = build_records(config, design, codec, log, run_info,
                                node.loop.plant.natural_frequencies_hz(3))
        files = dict(records.files)
        files[log_name] = log_path.read_bytes()
        for path in sorted(p for p in out.rglob("*") if p.is_file()):
            files[f"{FIRMWARE_FOLDER}/{path.relative_to(out)}"] = path.read_bytes()
    return HilRun(config, records, files)


_START = {"vcan": "building the firmware (host C compiler) and starting its process",
          "inproc": "building the firmware as a library and loading it",
          "pil": "building the Cortex-M4F image and booting it on qemu-system-arm"}
"""What opening each lane does (the step before the run)."""


def _copy_firmware(source: Path, config_hash: str, out: Path) -> None:
    """``source``, a generated folder of this config, copied to ``out``."""
    try:
        report = json.loads((source / "report.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        raise LaneError(f"--firmware: {source} holds no readable report.json; a folder written "
                        "by tflm-codegen is allowed") from None
    found = report.get("config_hash") if isinstance(report, dict) else None
    if found != config_hash:
        raise LaneError(f"--firmware: {source} was generated from another config (config "
                        f"hash {found!r}); a folder generated from this config "
                        f"({config_hash}) is allowed")
    shutil.copytree(source, out, symlinks=True)


def uml_lane_command(argv: Sequence[str]) -> list[str]:
    """``python -P -m tflm_codegen.cli ARGV`` with this process's own interpreter.

    ``sys.executable`` as it is, not resolved: a virtual environment's ``bin/python`` is a
    link to the base interpreter, and only started through the link does it find its
    ``pyvenv.cfg`` and so its site-packages. ``-P`` keeps the working folder off
    ``sys.path``, so a folder that happens to hold a ``tflm_codegen`` cannot shadow the
    installed package. User and system installs need nothing more: the guest has the same
    root file system, ``HOME`` and environment.
    """
    if not sys.executable:
        raise LaneError("--lane uml: this Python does not know its own interpreter "
                        "(sys.executable is empty); a python started from a file is required")
    return [sys.executable, "-P", "-m", "tflm_codegen.cli", *argv]


def run_in_uml_lane(argv: Sequence[str], timeout: float = 900.0) -> int:
    """Run ``tflm-codegen ARGV`` inside User-Mode Linux; returns its exit status.

    ``argv`` is the ``hil`` command line with ``--lane vcan`` (absolute paths); output is
    streamed. The guest's root is the host's, so the files it writes land where the caller
    asked, and the command runs with this process's interpreter and environment
    (:func:`uml_lane_command`; ``VIRTUAL_ENV`` is set to ``sys.prefix`` in a virtual
    environment, as its ``activate`` script would).

    Raises
    ------
    LaneError
        UML cannot be set up or did not finish (the message says why).
    """
    from tflm_codegen.firmware_sim.hil.uml import UmlError, run_in_uml

    env = dict(os.environ)
    if sys.prefix != sys.base_prefix:
        env["VIRTUAL_ENV"] = sys.prefix
    try:
        result = run_in_uml(uml_lane_command(argv), env=env, timeout=timeout, stream=True)
    except UmlError as exc:
        first = str(exc).splitlines()[0]
        raise LaneError(f"--lane uml: {first}") from None
    return result.returncode

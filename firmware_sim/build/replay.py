"""Build and run the replay programs of a generated folder (rungs L1 and L3).

A generated folder ``OUT`` holds the observer core (``<name>.c``, ``<name>_casadi.c``) and
two replay mains: ``ports/host/<name>_replay.c`` (stdio) and
``ports/baremetal/<name>_replay_bm.c`` (semihosting on the emulated Cortex-M4). Both read
the same binary input (:func:`write_input`) and print the same lines of float32 bit
patterns, parsed here by :func:`parse_output`.
"""

from __future__ import annotations

import json
import struct
import subprocess
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from tflm_codegen.firmware_sim.build import qemu, toolchain

__all__ = [
    "ReplayOutput",
    "build_arm_replay",
    "build_host_replay",
    "core_sources",
    "folder_name",
    "parse_output",
    "run_arm_replay",
    "run_host_replay",
    "write_input",
]


@dataclass(frozen=True)
class ReplayOutput:
    """What a replay printed, as float32 arrays.

    Attributes
    ----------
    states : ndarray (N, nx) float32
        x̂[k+1] after each step.
    estimates : ndarray (N, 3 + n_points) float32
        Ẑ, dẐ/dt, ω̂(L), ω̂(x_l) read after each step.
    text : str
        The raw lines (for byte-for-byte comparison).
    counts : dict[str, int]
        Instruction counts reported by the bare-metal replay (empty on the host).
    """

    states: np.ndarray
    estimates: np.ndarray
    text: str
    counts: dict[str, int]


def folder_name(out: Path) -> str:
    """The observer name of a generated folder (from its ``report.json``)."""
    return str(json.loads((Path(out) / "report.json").read_text())["name"])


def core_sources(out: Path) -> list[Path]:
    """The portable observer sources of a generated folder."""
    name = folder_name(out)
    return [Path(out) / f"{name}.c", Path(out) / f"{name}_casadi.c"]


def write_input(path: Path, slider_pos0: float, records: np.ndarray) -> Path:
    """Write a replay input: float32 slider_pos0, then (force, Z, w(L)) records."""
    records = np.asarray(records, dtype="<f4").reshape(-1, 3)
    path.write_bytes(struct.pack("<f", slider_pos0) + records.tobytes())
    return path


def parse_output(text: str, nx: int) -> ReplayOutput:
    """Parse replay lines (hex float32 words; ``bm-count`` lines are collected apart)."""
    words, counts = [], {}
    for line in text.splitlines():
        if line.startswith("bm-count "):
            _, label, value = line.split()
            counts[label] = int(value)
        elif line:
            words.append([int(w, 16) for w in line.split()])
    bits = np.array(words, dtype=np.uint32)
    values = bits.view(np.float32)
    lines = "\n".join(line for line in text.splitlines() if line and
                      not line.startswith("bm-count "))
    return ReplayOutput(states=values[:, :nx], estimates=values[:, nx:], text=lines,
                        counts=counts)


def build_host_replay(out: Path, build_dir: Path) -> Path:
    """Compile the host replay of ``out`` with the strict flags; returns the executable."""
    name = folder_name(out)
    return toolchain.host_build_executable(
        [*core_sources(out), Path(out) / "ports" / "host" / f"{name}_replay.c"],
        Path(build_dir) / f"{name}_replay", include_dirs=[out])


def build_arm_replay(out: Path, build_dir: Path) -> toolchain.ArmImage:
    """Cross-compile the bare-metal replay of ``out`` for the emulated Cortex-M4F."""
    name = folder_name(out)
    port = Path(out) / "ports" / "baremetal"
    return toolchain.arm_build_semihosted(
        [*core_sources(out), port / f"{name}_replay_bm.c"],
        Path(build_dir) / f"{name}_replay_bm.elf", include_dirs=[out], port_dir=port)


def run_host_replay(executable: Path, input_path: Path, nx: int) -> ReplayOutput:
    """Run the host replay on an input file."""
    result = subprocess.run([str(executable), str(input_path)], capture_output=True,
                            text=True, timeout=120, check=True)
    return parse_output(result.stdout, nx)


def run_arm_replay(elf: Path, input_path: Path, nx: int, timeout: float = 300.0) -> ReplayOutput:
    """Run the bare-metal replay under qemu (``-icount shift=0``: exact counts)."""
    result = qemu.run_semihosted(elf, args=[Path(input_path)], timeout=timeout, check=True)
    return parse_output(result.stdout, nx)

"""Input and output of the observer replay programs of a generated folder (rungs L1 and L3).

A generated folder ``OUT`` holds the observer core (``<name>.c``, ``<name>_casadi.c``) and
two replay mains: ``ports/host/<name>_replay.c`` (stdio) and
``ports/baremetal/<name>_replay_bm.c`` (semihosting on the emulated Cortex-M4), built and
run as :data:`tflm_codegen.firmware_sim.toolchain.programs.OBSERVER_REPLAY`. Both read the same
binary input (:func:`write_input`) and print the same lines of float32 bit patterns, parsed
here by :func:`parse_output`.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass
from pathlib import Path

import numpy as np

__all__ = ["ReplayOutput", "parse_output", "write_input"]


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

"""The PIL execution profile as the harness reads it from the guest's memory (pil_profile.h).

Bytes laid out as ``pil_profile_t`` and a painted stack are decoded by
:class:`tflm_codegen.firmware_sim.build.pil.PilProfile`: the rings (also once they wrapped),
the stack high-water mark from the paint, the figures and the CPU-load warning.
"""

from __future__ import annotations

import numpy as np
import pytest

from tflm_codegen.firmware_sim.build.pil import PROFILE_MAGIC, STACK_PAINT, PilProfile

CAPACITY = 8


def _profile(rx: list[int], process: list[int], sample: list[int], **header: int) -> bytes:
    """``pil_profile_t`` bytes: 11 header words, then rings of 2C, C and C words."""
    words = dict(magic=PROFILE_MAGIC, capacity=CAPACITY, rx_calls=len(rx),
                 process_calls=len(process), samples=len(sample), idle_calls=3, idle_max=700,
                 invalid=0, pending=0, steps=len(sample), state=1)
    words.update(header)
    rings = []
    for values, size in ((rx, 2 * CAPACITY), (process, CAPACITY), (sample, CAPACITY)):
        ring = np.zeros(size, dtype="<u4")
        for i, value in enumerate(values):
            ring[i % size] = value
        rings.append(ring)
    return np.concatenate([np.array(list(words.values()), dtype="<u4"), *rings]).tobytes()


def _stack(used: int, size: int = 1024) -> bytes:
    """A painted stack of ``size`` bytes whose top ``used`` bytes were written."""
    words = np.full(size // 4, STACK_PAINT, dtype="<u4")
    words[(size - used) // 4:] = 0x12345678
    return words.tobytes()


def test_profile_figures_stack_and_load() -> None:
    profile = PilProfile.parse(_profile([250, 264, 260], [1800, 2500], [2060, 2880]),
                               _stack(572))
    assert profile.stack_high_water == 572 and profile.stack_size == 1024
    summary = profile.summary(cpu_hz=168e6, sample_time=1e-3, load_warning=0.5)
    assert summary["rx"] == {"calls": 3, "max": 264, "p99": 264, "median": 260, "min": 250}
    assert summary["process"]["max"] == 2500 and summary["sample"]["calls"] == 2
    assert summary["idle_process"] == {"calls": 3, "max": 700}
    assert summary["load"]["max"] == pytest.approx(2880 / 168e3)
    assert summary["warning"] is None
    warned = profile.summary(cpu_hz=1e6, sample_time=1e-3, load_warning=0.5)
    assert warned["warning"].startswith("worst-case CPU load 288.0% of the sample time at 1 MHz")


def test_wrapped_rings_keep_the_last_entries_and_lifetimes_merge() -> None:
    sample = list(range(1, 2 * CAPACITY + 3))              # 18 samples into 8 slots
    first = PilProfile.parse(_profile([5] * 20, [7] * 10, sample), _stack(100))
    assert sorted(first.sample.tolist()) == sample[-CAPACITY:]
    assert first.rx.size == 2 * CAPACITY and first.process.size == CAPACITY
    later = PilProfile.parse(_profile([9], [11], [20], idle_max=900, state=2), _stack(300))
    merged = first.merged(later)
    assert merged.sample.size == CAPACITY + 1 and merged.rx.max() == 9
    assert (merged.idle_calls, merged.idle_max, merged.state) == (6, 900, 2)
    assert merged.stack_high_water == 300


def test_memory_without_a_profile_is_refused() -> None:
    with pytest.raises(ValueError, match="bad magic"):
        PilProfile.parse(_profile([], [], [], magic=0), _stack(0))

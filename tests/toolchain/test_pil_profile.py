"""The PIL execution profile (pil_profile.h): the image's accounting and the harness's reading.

The runtime's ``pil_profile_add``, built on the host with the strict flags, books each call
into its ring and each sample's work (the boot's idle supervision before the first frame
belongs to no sample). Bytes laid out as ``pil_profile_t`` and a painted stack are decoded
by :class:`tflm_codegen.firmware_sim.toolchain.pil.PilProfile`: the rings (also once they
wrapped), the stack high-water mark from the paint, the figures and the CPU-load warning.
"""

from __future__ import annotations

import subprocess
from pathlib import Path

import numpy as np
import pytest

from tflm_codegen.firmware_sim.toolchain import toolchain
from tflm_codegen.firmware_sim.toolchain.pil import PROFILE_MAGIC, STACK_PAINT, PilProfile

ROOT = Path(__file__).resolve().parents[2]
CAPACITY = 8

ACCOUNTING_DRIVER = r"""
#include <stdio.h>
#include "bm_counter.h"
#include "pil_profile.h"
#define RX PIL_PROFILE_RX
#define PROCESS PIL_PROFILE_PROCESS
int main(void)
{
    /* kind, instructions, steps after the call */
    static const unsigned calls[][3] = {
        {PROCESS, 820u, 0u}, {PROCESS, 839u, 0u},       /* boot: supervision, no frame */
        {RX, 213u, 0u}, {PROCESS, 1893u, 1u},           /* sample 1 */
        {PROCESS, 810u, 1u},                            /* a status frame between */
        {RX, 228u, 1u}, {PROCESS, 1905u, 2u},           /* sample 2 */
        {RX, 228u, 2u}, {PROCESS, 2631u, 3u},           /* sample 3 */
    };
    unsigned i;
    pil_profile_init();
    for (i = 0u; i < sizeof calls / sizeof calls[0]; ++i) {
        pil_profile_add((pil_profile_kind_t)calls[i][0], calls[i][1], calls[i][2], 2u);
    }
    pil_profile_add(RX, BM_COUNTER_INVALID, 3u, 2u);
    printf("%lu %lu %lu %lu %lu %lu\n", (unsigned long)pil_profile.rx_calls,
           (unsigned long)pil_profile.process_calls, (unsigned long)pil_profile.idle_calls,
           (unsigned long)pil_profile.idle_max, (unsigned long)pil_profile.invalid,
           (unsigned long)pil_profile.samples);
    for (i = 0u; i < pil_profile.samples; ++i) {
        printf("%lu %lu\n", (unsigned long)pil_profile.sample[i],
               (unsigned long)pil_profile.process[i]);
    }
    return 0;
}
"""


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


@pytest.mark.toolchain
def test_the_image_books_each_sample_from_its_first_frame(tmp_path: Path) -> None:
    driver = tmp_path / "profile_driver.c"
    driver.write_text(ACCOUNTING_DRIVER)
    ports = ROOT / "templates" / "ports"
    exe = toolchain.host_build_executable(
        [driver, ports / "pil" / "pil_profile.c"], tmp_path / "profile_driver",
        include_dirs=[ports / "pil", ports / "baremetal"])
    lines = subprocess.run([str(exe)], capture_output=True, text=True,
                           check=True).stdout.splitlines()
    assert lines[0].split() == ["3", "3", "3", "839", "1", "3"]
    assert [line.split() for line in lines[1:]] == [
        ["2106", "1893"],                      # the boot's supervision left out
        [str(810 + 228 + 1905), "1905"],       # the status frame since the last step in
        [str(228 + 2631), "2631"],
    ]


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

"""The CAN application built with -fsanitize=address,undefined runs the RX/TX tests clean.

tests/toolchain/test_can_app.py is rerun in a subprocess with TFLM_CAN_SANITIZE=1 (its library
is then built with tflm_codegen.firmware_sim.toolchain.can_app.SANITIZE_FLAGS, aborting on the
first report) and the ASan runtime preloaded into the interpreter, so any memory error or
undefined behaviour in the generated C fails the run.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.toolchain

ROOT = Path(__file__).resolve().parents[2]


def _runtime(library: str) -> str:
    path = subprocess.run(["gcc", f"-print-file-name={library}"], capture_output=True,
                          text=True, check=True).stdout.strip()
    assert Path(path).is_absolute() and Path(path).exists(), f"{library} not found"
    return str(Path(path).resolve())


def test_rx_tx_tests_pass_under_address_and_undefined_behaviour_sanitizers(tmp_path) -> None:
    env = dict(os.environ, TFLM_CAN_SANITIZE="1",
               LD_PRELOAD=f"{_runtime('libasan.so')} {_runtime('libubsan.so')}",
               ASAN_OPTIONS="detect_leaks=0:abort_on_error=1",
               UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1")
    result = subprocess.run(
        [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider",
         f"--basetemp={tmp_path / 'run'}", str(ROOT / "tests" / "toolchain" / "test_can_app.py")],
        capture_output=True, text=True, env=env, cwd=ROOT, timeout=300)
    output = result.stdout + result.stderr
    assert result.returncode == 0, output[-4000:]
    assert "ERROR: AddressSanitizer" not in output and "runtime error:" not in output
    libraries = sorted(p.name for p in (tmp_path / "run").rglob("lib*_app*.so"))
    assert libraries and all(name.endswith("_san.so") for name in libraries), libraries
    summary = output.strip().splitlines()[-1]
    assert " passed" in summary and "failed" not in summary and "skipped" not in summary, summary

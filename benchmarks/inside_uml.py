"""Run a benchmark's vcan lane inside User-Mode Linux and read back its JSON result.

Shared by ``hil_throughput.py`` and ``realtime.py`` (run as scripts from this folder, which
is then on ``sys.path``): on a kernel without CAN they re-run themselves with ``--inside``
in UML, where that run measures the vcan lane and prints its result as one JSON line last.
"""

from __future__ import annotations

import json
import sys
from collections.abc import Sequence
from pathlib import Path

from tflm_codegen.firmware_sim.hil import uml


def measure_inside_uml(script: str, args: Sequence[str], cwd: Path, timeout: float
                       ) -> dict | None:
    """The JSON result of ``python script --inside *args`` run in UML.

    Returns ``None`` (after printing the run's output to standard error) when it fails.
    """
    inner = uml.run_in_uml([sys.executable, str(Path(script).resolve()), "--inside", *args],
                           cwd=cwd, timeout=timeout)
    if inner.returncode != 0:
        print(inner.stdout, inner.stderr, file=sys.stderr)
        return None
    return json.loads(inner.stdout.strip().splitlines()[-1])

"""Suite-wide pytest hooks: the choice of the vcan lane and the vcan measurement report.

Tests marked ``vcan`` need kernel SocketCAN with ``vcan0`` up. Where the running kernel has
it they run natively; elsewhere they are deselected here (reported in the header and the
terminal summary) and ``tests/hil/test_uml.py`` runs them inside User-Mode Linux instead, so
they never silently not run.

The ``vcan_report`` fixture lets a test record a measurement (e.g. frames/s), printed in a
"vcan measurements" section at the end of the run.

The collection guard (:mod:`helpers.collection_guard`) fails a bare ``pytest`` that leaves a
test file under ``tests/`` uncollected.
"""

from __future__ import annotations

from collections.abc import Callable

import pytest

from tflm_codegen.firmware_sim.hil.uml import kernel_has_vcan

pytest_plugins = ["helpers.collection_guard"]

_LANE = pytest.StashKey[str]()
_DESELECTED = pytest.StashKey[int]()
_MEASUREMENTS = pytest.StashKey[list[str]]()


def pytest_configure(config: pytest.Config) -> None:
    config.stash[_LANE] = "vcan" if kernel_has_vcan() else "uml"
    config.stash[_DESELECTED] = 0
    config.stash[_MEASUREMENTS] = []


def pytest_report_header(config: pytest.Config) -> str:
    if config.stash[_LANE] == "vcan":
        return "vcan lane: native (the kernel has vcan0); vcan-marked tests run here"
    return ("vcan lane: uml (the kernel has no vcan0); vcan-marked tests are deselected here "
            "and run inside User-Mode Linux by tests/hil/test_uml.py")


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    if config.stash[_LANE] == "vcan":
        return
    deselected = [item for item in items if item.get_closest_marker("vcan")]
    if deselected:
        items[:] = [item for item in items if not item.get_closest_marker("vcan")]
        config.hook.pytest_deselected(items=deselected)
        config.stash[_DESELECTED] = len(deselected)


def pytest_terminal_summary(terminalreporter: pytest.TerminalReporter,
                            config: pytest.Config) -> None:
    measurements = config.stash[_MEASUREMENTS]
    if measurements:
        terminalreporter.section("vcan measurements")
        for line in measurements:
            terminalreporter.write_line(line)
    count = config.stash[_DESELECTED]
    if count:
        terminalreporter.write_line(
            f"note: {count} vcan-marked test(s) deselected: this kernel has no vcan0. "
            "tests/hil/test_uml.py runs them inside User-Mode Linux; by hand: "
            "python -m tflm_codegen.firmware_sim.hil.uml -- python -m pytest -m vcan tests/vcan")


@pytest.fixture
def vcan_report(request: pytest.FixtureRequest) -> Callable[[str, float, str], None]:
    """Record ``name: value unit`` for the "vcan measurements" summary (and print it)."""
    measurements = request.config.stash[_MEASUREMENTS]

    def report(name: str, value: float, unit: str) -> None:
        line = f"{name}: {value:,.0f} {unit}"
        print(line)
        measurements.append(line)

    return report

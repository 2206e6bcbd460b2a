"""A folder's host replay is built once per content in a process (``build_host_once``):
a second replay of the same folder runs the executable already built, a folder whose
bytes changed is built again, and an unreadable file of the build is one error."""

from __future__ import annotations

from pathlib import Path

import pytest

from tflm_codegen.emit.pipeline import generate
from tflm_codegen.firmware_sim.toolchain import programs, toolchain

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "paper_table1.yaml"


def test_a_folder_is_built_once_per_content(tmp_path: Path,
                                            monkeypatch: pytest.MonkeyPatch) -> None:
    out = generate(EXAMPLE, tmp_path / "tflm")
    builds: list[Path] = []
    real = toolchain.host_build_executable

    def counted(sources, output, *args, **kwargs):
        builds.append(Path(output))
        return real(sources, output, *args, **kwargs)

    monkeypatch.setattr(toolchain, "host_build_executable", counted)
    monkeypatch.setattr(programs, "_BUILT", {})   # this process may have built the example
    first = programs.build_host_once(programs.CAN_REPLAY, out)
    assert programs.build_host_once(programs.CAN_REPLAY, out) == first and len(builds) == 1
    header = out / "tflm_app.h"
    header.write_text(header.read_text() + "/* another folder */\n")
    second = programs.build_host_once(programs.CAN_REPLAY, out)
    assert second != first and second.is_file() and len(builds) == 2
    (out / "ports" / "host" / "tflm_can_replay.c").unlink()
    with pytest.raises(toolchain.ToolchainError, match=r"reading .*tflm_can_replay\.c: "):
        programs.build_host_once(programs.CAN_REPLAY, out)

"""The generated Makefile fragment and CMake library target work from a consumer build."""

from __future__ import annotations

import subprocess
from pathlib import Path

import numpy as np
import pytest

from tflm_codegen.emit.pipeline import generate
from tflm_codegen.firmware_sim.toolchain import programs, replay, toolchain

pytestmark = pytest.mark.toolchain

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / "examples" / "paper_table1.yaml"
STRICT = " ".join(toolchain.COMMON_FLAGS)


@pytest.fixture(scope="module")
def out(tmp_path_factory) -> Path:
    return generate(EXAMPLE, tmp_path_factory.mktemp("gen") / "tflm")


@pytest.fixture(scope="module")
def reference_output(out: Path, tmp_path_factory) -> tuple[Path, str]:
    work = tmp_path_factory.mktemp("ref")
    records = np.random.default_rng(3).normal(size=(50, 3)).astype(np.float32) * [1, 0.1, 1e-3]
    path = replay.write_input(work / "in.bin", 0.25, records)
    executable = programs.build_host(programs.OBSERVER_REPLAY, out, work)
    return path, replay.parse_output(programs.run_host(executable, [path]), 4).text


def _make(folder: Path, *args: str) -> None:
    subprocess.run(["make", "-s", "-C", str(folder), *args], check=True, capture_output=True,
                   text=True, timeout=120)


def test_makefile_fragment_builds_an_application_and_a_library(out: Path, tmp_path: Path,
                                                                reference_output) -> None:
    (tmp_path / "Makefile").write_text(
        f"include {out}/tflm.mk\n"
        f"CFLAGS := {STRICT}\n"
        "app: $(TFLM_SRCS) main.c\n"
        "\t$(CC) $(CFLAGS) $(TFLM_CFLAGS) $^ -o $@\n")
    (tmp_path / "main.c").write_bytes((out / "ports" / "host" / "tflm_replay.c").read_bytes())
    _make(tmp_path, "app")
    path, expected = reference_output
    got = subprocess.run([str(tmp_path / "app"), str(path)], capture_output=True, text=True,
                         check=True).stdout
    assert replay.parse_output(got, 4).text == expected
    _make(tmp_path, f"TFLM_OBJDIR={tmp_path}/obj", f"{tmp_path}/obj/libtflm.a")
    assert (tmp_path / "obj" / "libtflm.a").is_file()


def test_makefile_fragment_cross_compiles_the_library_for_cortex_m4f(out: Path,
                                                                     tmp_path: Path) -> None:
    (tmp_path / "Makefile").write_text(f"include {out}/tflm.mk\nall: $(TFLM_LIB)\n")
    arm_flags = " ".join((*toolchain.COMMON_FLAGS, *toolchain.ARM_FLAGS))
    _make(tmp_path, "CC=arm-none-eabi-gcc", "AR=arm-none-eabi-ar", f"CFLAGS={arm_flags}",
          f"TFLM_OBJDIR={tmp_path}/arm")
    members = subprocess.run(["arm-none-eabi-ar", "t", str(tmp_path / "arm" / "libtflm.a")],
                             capture_output=True, text=True, check=True).stdout.split()
    assert sorted(members) == ["tflm.o", "tflm_casadi.o"]
    for obj in (tmp_path / "arm").glob("*.o"):
        assert toolchain.forbidden_double_symbols(obj) == set()
    assert not list(out.rglob("*.o"))  # the generated folder stays clean


def test_cmake_library_target_links_into_an_application(out: Path, tmp_path: Path,
                                                         reference_output) -> None:
    (tmp_path / "main.c").write_bytes((out / "ports" / "host" / "tflm_replay.c").read_bytes())
    (tmp_path / "CMakeLists.txt").write_text(
        "cmake_minimum_required(VERSION 3.13)\nproject(app C)\n"
        f"add_subdirectory({out} tflm)\n"
        "add_executable(app main.c)\ntarget_link_libraries(app PRIVATE tflm)\n")
    build = tmp_path / "build"
    subprocess.run(["cmake", "-S", str(tmp_path), "-B", str(build), f"-DCMAKE_C_FLAGS={STRICT}"],
                   check=True, capture_output=True, timeout=120)
    subprocess.run(["cmake", "--build", str(build)], check=True, capture_output=True,
                   timeout=120)
    path, expected = reference_output
    got = subprocess.run([str(build / "app"), str(path)], capture_output=True, text=True,
                         check=True).stdout
    assert replay.parse_output(got, 4).text == expected

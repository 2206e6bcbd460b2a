"""Build/run infrastructure of verification rungs L1–L3
(tflm_codegen.firmware_sim.toolchain.toolchain, .qemu).

Fixtures in tests/data/toolchain: a float32 library (dot product, biquad step), a driver
that prints results as float bits on the host (stdio) and on the emulated Cortex-M4
(semihosting), a double-using file for the soft-double detector, a file that must not
compile under the strict flags, the known-count fixture of the instruction counter, and a
program exercising exit, fault and hang paths. Missing tools fail these tests (never skip).
"""

from __future__ import annotations

import ctypes
import re
import struct
import subprocess
from pathlib import Path

import numpy as np
import pytest

from tflm_codegen.firmware_sim.toolchain import qemu, toolchain
from tflm_codegen.firmware_sim.toolchain.toolchain import Include

pytestmark = pytest.mark.toolchain

DATA = Path(__file__).resolve().parents[1] / "data" / "toolchain"
LIB_SOURCES = [DATA / "fixture_lib.c"]
FX_N = 16
FX_SAMPLES = 64


def _input_floats() -> list[float]:
    """Deterministic fixture input, representable in float32."""
    rng = np.random.default_rng(20240611)
    values = rng.uniform(-1.0, 1.0, 2 * FX_N + FX_SAMPLES).astype(np.float32)
    return [float(v) for v in values]


def _bits(value: np.float32) -> str:
    return f"{int(np.float32(value).view(np.uint32)):08x}"


@pytest.fixture(scope="module")
def build(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """Build every artifact once: host executable and library, arm objects and images."""
    out = tmp_path_factory.mktemp("toolchain")
    inputs = out / "input.f32"
    inputs.write_bytes(struct.pack(f"<{2 * FX_N + FX_SAMPLES}f", *_input_floats()))
    arm_objs = toolchain.arm_compile_objects(
        [*LIB_SOURCES, DATA / "fixture_double.c"], out / "arm_obj", [DATA]
    )
    driver = [DATA / "driver.c", *LIB_SOURCES]
    return {
        "input": inputs,
        "lib_o": arm_objs[0],
        "double_o": arm_objs[1],
        "host_exe": toolchain.host_build_executable(
            [*driver, DATA / "io_host.c"], out / "driver_host", [DATA]
        ),
        "host_so": toolchain.host_build_shared_library(LIB_SOURCES, out / "libfx.so", [DATA]),
        "driver_elf": toolchain.arm_build_semihosted(
            [*driver, DATA / "io_arm.c"], out / "driver.elf", [DATA]
        ).elf,
        "count_elf": toolchain.arm_build_semihosted(
            [DATA / "count.c", *LIB_SOURCES], out / "count.elf", [DATA]
        ).elf,
        "modes_elf": toolchain.arm_build_semihosted([DATA / "modes.c"], out / "modes.elf").elf,
    }


def test_flag_sets_are_the_strict_set() -> None:
    for flag in (
        "-std=c99",
        "-Wconversion",
        "-Wdouble-promotion",
        "-Werror",
        "-Wundef",
        "-Wstrict-prototypes",
        "-Wmissing-prototypes",
        "-ffp-contract=off",
    ):
        assert flag in toolchain.COMMON_FLAGS
    assert toolchain.HOST_FLAGS == ("-O2",)
    assert toolchain.ARM_FLAGS == (
        "-mcpu=cortex-m4",
        "-mthumb",
        "-mfloat-abi=hard",
        "-mfpu=fpv4-sp-d16",
        "-Os",
    )
    assert set(toolchain.ARM_ANALYSIS_FLAGS) == {
        "-ffunction-sections",
        "-fdata-sections",
        "-fstack-usage",
    }


def test_host_shared_library_matches_float32_reference(build: dict[str, Path]) -> None:
    values = np.array(_input_floats(), dtype=np.float32)
    a, b = values[:FX_N], values[FX_N : 2 * FX_N]
    lib = ctypes.CDLL(str(build["host_so"]))
    lib.fx_dot.restype = ctypes.c_float
    lib.fx_dot.argtypes = [ctypes.POINTER(ctypes.c_float)] * 2 + [ctypes.c_uint32]
    pa = a.ctypes.data_as(ctypes.POINTER(ctypes.c_float))
    pb = b.ctypes.data_as(ctypes.POINTER(ctypes.c_float))
    acc = np.float32(0.0)
    for x, y in zip(a, b, strict=True):
        acc = np.float32(acc + np.float32(x * y))
    assert _bits(np.float32(lib.fx_dot(pa, pb, FX_N))) == _bits(acc)


def test_arm_object_size_and_stack_usage(build: dict[str, Path]) -> None:
    size = toolchain.arm_size(build["lib_o"])
    assert set(size) == {"text", "data", "bss"}
    assert 16 < size["text"] < 512
    assert size["data"] == 0 and size["bss"] == 0
    su = build["lib_o"].with_suffix(".su")
    usage = toolchain.stack_usage([su])
    assert set(usage) == {"fx_dot", "fx_mean_product", "fx_biquad_step"}
    assert all(0 <= frame <= 64 for frame in usage.values())
    assert toolchain.dynamic_stack_functions([su]) == []
    elf_size = toolchain.arm_size(build["driver_elf"])
    assert elf_size["text"] > size["text"] and elf_size["bss"] >= 4 * (2 * FX_N + FX_SAMPLES)


def test_symbol_tables(build: dict[str, Path]) -> None:
    assert toolchain.undefined_symbols(build["lib_o"]) == set()
    assert {"fx_dot", "fx_mean_product", "fx_biquad_step"} <= toolchain.defined_symbols(
        build["lib_o"]
    )
    elf_defined = toolchain.defined_symbols(build["driver_elf"])
    assert {"main", "Reset_Handler", "bm_vector_table", "fx_dot"} <= elf_defined
    assert "bm_stdout_handle" not in elf_defined  # a static variable of bm_semihost.c
    assert "bm_stdout_handle" in toolchain.defined_symbols(build["driver_elf"], include_local=True)


def test_forbidden_double_detector(build: dict[str, Path]) -> None:
    assert toolchain.forbidden_double_symbols(build["lib_o"]) == set()
    assert toolchain.forbidden_double_symbols(build["driver_elf"]) == set()
    assert toolchain.forbidden_double_symbols(build["count_elf"]) == set()
    found = toolchain.forbidden_double_symbols(build["double_o"])
    assert {"__aeabi_f2d", "__aeabi_dmul", "__aeabi_d2f"} <= found


def test_includes_and_allowed_include_check() -> None:
    assert toolchain.includes_of(DATA / "fixture_lib.c") == [Include("fixture_lib.h", False, 2)]
    assert toolchain.includes_of(DATA / "fixture_lib.h") == [Include("stdint.h", True, 10)]
    assert toolchain.disallowed_includes(DATA / "fixture_lib.c") == []
    bad = toolchain.disallowed_includes(DATA / "io_host.c")
    assert [inc.name for inc in bad] == ["stdio.h"]
    assert toolchain.disallowed_includes(DATA / "io_arm.c", own_headers={"fixture_io.h"}) == [
        Include("bm_semihost.h", False, 3)
    ]


def test_baremetal_port_is_dependency_free() -> None:
    port = toolchain.baremetal_port_dir()
    # *.in.c are templates, checked once rendered (tests/toolchain/test_ladder.py)
    files = sorted(p for p in port.glob("*.[ch]") if ".in." not in p.name)
    assert {f.name for f in files} >= {
        "bm_startup.c",
        "bm_semihost.c",
        "bm_semihost.h",
        "bm_counter.c",
        "bm_counter.h",
    }
    assert (port / "mps2_an386.ld").is_file()
    for path in files:
        assert toolchain.disallowed_includes(path) == [], path.name
        assert path.read_text().startswith("/*\n * " + path.name + " - "), path.name


def test_compile_failure_raises_with_compiler_stderr(tmp_path: Path) -> None:
    bad = DATA / "fixture_warns.c"
    with pytest.raises(toolchain.ToolchainError) as host_err:
        toolchain.host_compile_objects([bad], tmp_path / "host")
    assert "-Werror" in host_err.value.stderr and "fixture_warns.c" in str(host_err.value)
    with pytest.raises(toolchain.ToolchainError) as arm_err:
        toolchain.arm_compile_objects([bad], tmp_path / "arm")
    assert re.search(r"-Werror=(conversion|missing-prototypes)", arm_err.value.stderr)


def test_missing_tool_names_debian_package(
    monkeypatch: pytest.MonkeyPatch, build: dict[str, Path]
) -> None:
    monkeypatch.setenv("PATH", "/nonexistent")
    with pytest.raises(toolchain.ToolNotFoundError, match="gcc-arm-none-eabi"):
        toolchain.arm_compile_objects(LIB_SOURCES, build["input"].parent / "never")
    with pytest.raises(toolchain.ToolNotFoundError, match="binutils-arm-none-eabi"):
        toolchain.arm_size(build["lib_o"])
    with pytest.raises(toolchain.ToolNotFoundError, match="apt-get install qemu-system-arm"):
        qemu.run_semihosted(build["modes_elf"], ["exit7"])


def test_host_and_qemu_outputs_are_bit_identical(build: dict[str, Path]) -> None:
    host = subprocess.run(
        [str(build["host_exe"]), str(build["input"])],
        capture_output=True,
        text=True,
        check=True,
        timeout=30,
    )
    target = qemu.run_semihosted(build["driver_elf"], [build["input"]], timeout=30, check=True)
    lines = host.stdout.splitlines()
    assert len(lines) == 2 + FX_SAMPLES + 2
    assert all(re.fullmatch(r"[a-z0-9]+ [0-9a-f]{8}", line) for line in lines)
    assert target.stdout == host.stdout
    values = np.array(_input_floats(), dtype=np.float32)
    acc = np.float32(0.0)
    for x, y in zip(values[:FX_N], values[FX_N : 2 * FX_N], strict=True):
        acc = np.float32(acc + np.float32(x * y))
    assert lines[0] == f"dot {_bits(acc)}"
    assert lines[1] == f"mean {_bits(np.float32(acc / np.float32(FX_N)))}"


def test_qemu_exit_status_arguments_fault_and_timeout(build: dict[str, Path]) -> None:
    elf = build["modes_elf"]
    assert qemu.run_semihosted(elf, ["exit7"]).exit_code == 7
    echo = qemu.run_semihosted(elf, ["echo", "a=1", "b,c", build["input"]], check=True)
    assert echo.stdout.splitlines() == ["a=1", "b,c", str(build["input"].resolve())]
    assert qemu.run_semihosted(elf, ["float"], check=True).stdout == (
        _bits(np.float32(3.0) / np.float32(7.0)) + "\n"
    )
    fault = qemu.run_semihosted(elf, ["fault"])
    assert fault.exit_code == qemu.FAULT_EXIT_STATUS
    assert "bm: fault: HardFault" in fault.stderr
    with pytest.raises(qemu.QemuError, match="status 70"):
        qemu.run_semihosted(elf, ["fault"], check=True)
    with pytest.raises(qemu.QemuError, match=r"did not finish within 1\.0 s"):
        qemu.run_semihosted(elf, ["hang"], timeout=1.0)
    with pytest.raises(ValueError, match="without spaces"):
        qemu.run_semihosted(elf, ["two words"])


def test_qemu_reports_unloadable_image(tmp_path: Path) -> None:
    junk = tmp_path / "junk.elf"
    junk.write_text("not an ELF\n")
    with pytest.raises(qemu.QemuError, match="qemu failed to run the image") as err:
        qemu.run_semihosted(junk)
    assert "Lockup" in err.value.stderr
    with pytest.raises(FileNotFoundError):
        qemu.run_semihosted(tmp_path / "missing.elf")


def _branch_target(insn: toolchain.Instruction) -> int | None:
    """Target address of a direct branch (not a call or return), else None."""
    target = re.match(r"([0-9a-f]+) <", insn.operands)
    if insn.mnemonic.startswith("b") and not insn.mnemonic.startswith(("bl", "bx")) and target:
        return int(target.group(1), 16)
    return None


def _loop_length(insns: list[toolchain.Instruction]) -> int:
    """Instructions executed per iteration of a function's single loop.

    Walks from the target of the backward branch to that branch, following the forward
    branches that stay inside the loop (the loop-continue path, as read in the disassembly).
    """
    back = [
        (i, t)
        for i, t in ((i, _branch_target(i)) for i in insns)
        if t is not None and t < i.address
    ]
    assert len(back) == 1
    end, head = back[0][0].address, back[0][1]
    by_address = {i.address: n for n, i in enumerate(insns)}
    index, executed = by_address[head], 0
    while True:
        insn = insns[index]
        executed += 1
        if insn.address == end:
            return executed
        target = _branch_target(insn)
        if target is not None and insn.address < target <= end:
            index = by_address[target]
        else:
            index += 1


def test_instruction_counter_is_exact(build: dict[str, Path]) -> None:
    run = qemu.run_semihosted(build["count_elf"], timeout=30, check=True)
    counts = qemu.parse_counts(run.stdout)
    for n in [*range(46), 1000, 12345]:
        assert counts[f"nop{n}"] == n, f"{n} nops"
    for n in (1, 100, 10000):
        assert counts[f"loop{n}"] == 1 + 2 * n
    per_element = _loop_length(toolchain.disassemble(build["lib_o"], "fx_dot"))
    assert per_element == 6
    for n in (1, 2, 16, 64):
        assert counts[f"dot{n}"] - counts["dot0"] == per_element * n
    body = len(toolchain.disassemble(build["lib_o"], "fx_biquad_step"))
    assert body + 1 <= counts["biquad"] <= body + 8
    again = qemu.parse_counts(qemu.run_semihosted(build["count_elf"], check=True).stdout)
    assert again == counts


def test_instruction_counter_reports_invalid_samples(build: dict[str, Path]) -> None:
    run = qemu.run_semihosted(build["count_elf"], icount=False, timeout=30, check=True)
    with pytest.raises(ValueError, match="icount"):
        qemu.parse_counts(run.stdout)
    no_init = qemu.run_semihosted(build["modes_elf"], ["noinit"], timeout=10, check=True)
    assert no_init.stdout == f"bm-count noinit {qemu.COUNTER_INVALID}\n"


def test_tick_conversion_and_command_line(build: dict[str, Path]) -> None:
    assert qemu.instructions_per_tick() == 40.0
    assert qemu.instructions_per_tick(shift=1) == 20.0
    assert qemu.ticks_to_instructions(25) == 1000.0
    assert qemu.ticks_to_instructions((1 << 24) + 2) == 80.0
    assert qemu.instructions_to_seconds(168, 168e6) == pytest.approx(1e-6)
    cmd = qemu.qemu_command(build["modes_elf"], ["x"])
    assert cmd[:5] == ["qemu-system-arm", "-M", "mps2-an386", "-cpu", "cortex-m4"]
    assert "enable=on,target=native,arg=modes.elf,arg=x" in cmd
    assert cmd[cmd.index("-icount") + 1] == "shift=0"
    assert "-icount" not in qemu.qemu_command(build["modes_elf"], icount=False)
    assert qemu.parse_counts("bm-count a 3\nnoise\nbm-count b 0\n") == {"a": 3, "b": 0}

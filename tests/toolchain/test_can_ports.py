"""The CAN side of the generated folder on the toolchain: embedded rules (L2), the
bare-metal port on the emulated Cortex-M4 against the host build (L3), the SocketCAN port,
and the Makefile/CMake port targets."""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

import can
import numpy as np
import pytest

from tflm_codegen.can.e2e import data_id_list, frame_crc
from tflm_codegen.emit.pipeline import generate
from tflm_codegen.firmware_sim.hil.can_codec import CanCodec, E2EReceiver, E2ESender
from tflm_codegen.firmware_sim.toolchain import toolchain
from tflm_codegen.firmware_sim.toolchain.can_app import Event, ReplayLog, parse_replay, write_events
from tflm_codegen.firmware_sim.toolchain.programs import (
    CAN_REPLAY,
    app_sources,
    build_arm,
    build_host,
    run_arm,
    run_host,
)

pytestmark = pytest.mark.toolchain

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / "examples" / "paper_table1.yaml"
STRICT = " ".join((*toolchain.COMMON_FLAGS, *toolchain.HOST_FLAGS))
ARM = " ".join((*toolchain.COMMON_FLAGS, *toolchain.ARM_FLAGS))
CORE = ("tflm", "tflm_casadi", "tflm_can", "tflm_app")


@pytest.fixture(scope="module")
def out(tmp_path_factory) -> Path:
    return generate(EXAMPLE, tmp_path_factory.mktemp("gen") / "tflm")


@pytest.fixture(scope="module")
def arm_image(out: Path, tmp_path_factory) -> toolchain.ArmImage:
    return build_arm(CAN_REPLAY, out, tmp_path_factory.mktemp("arm"))


def _host(executable: Path, events: Path, mode: str) -> ReplayLog:
    return parse_replay(run_host(executable, [events, mode]))


def _arm(elf: Path, events: Path, mode: str) -> ReplayLog:
    return parse_replay(run_arm(elf, [events, mode], timeout=120.0))


def _events(codec: CanCodec) -> list[Event]:
    """300 samples of a move with every rejection class, a timeout, ticks and commands."""
    sender = E2ESender()
    events: list[Event] = []
    t = 0
    for k in range(300):
        t = k * 1000
        z = 0.3 + 0.5e-6 * k * k
        w = 2e-3 * np.sin(2 * np.pi * 4.9 * k * 1e-3)
        msg = codec.encode("Sensor", {"SliderPosition": z, "TipDeflection": w,
                                      "Force": 50.0 * np.cos(k * 1e-2)}, sender.next("Sensor"))
        events.append(Event(t, msg))
        events.append(Event(t + 500))
        if k % 37 == 5:                         # a corrupted copy: CRC, length, unknown id
            bad = bytearray(msg.data)
            bad[2] ^= 0x01
            events.append(Event(t + 100, can.Message(arbitration_id=msg.arbitration_id,
                                                     is_extended_id=False, data=bytes(bad))))
            events.append(Event(t + 101, can.Message(arbitration_id=msg.arbitration_id,
                                                     is_extended_id=False, data=msg.data[:5])))
            events.append(Event(t + 102, can.Message(arbitration_id=0x555, is_extended_id=False,
                                                     data=bytes(8))))
            events.append(Event(t + 103, msg))                         # repeated counter
        if k == 150:
            events.append(Event(t + 200, codec.encode("Command", {"Reset": 1, "Mode": 0,
                                                                  "ResetPosition": 0.3},
                                                      sender.next("Command"))))
    for _ in range(5):                                              # jumped counter
        sender.next("Sensor")
    events.append(Event(t + 1000, codec.encode("Sensor", {"SliderPosition": 0.0,
                                                          "TipDeflection": 0.0, "Force": 0.0},
                                               sender.next("Sensor"))))
    events += [Event(t + 1000 * j) for j in range(2, 80)]           # input stale: timeout
    return events


def test_l2_app_and_codecs_follow_the_embedded_rules(out: Path, arm_image) -> None:
    core = [o for o in arm_image.objects if o.stem in CORE]
    assert sorted(o.stem for o in core) == sorted(CORE)
    defined = set().union(*(toolchain.defined_symbols(o) for o in core))
    sizes = {}
    for obj in core:
        assert toolchain.undefined_symbols(obj) <= defined | {"tflm_port_send"}, obj.name
        assert toolchain.forbidden_double_symbols(obj) == set(), obj.name
        size = toolchain.arm_size(obj)
        assert size["data"] == 0 and size["bss"] == 0, obj.name     # no mutable static state
        sizes[obj.stem] = size["text"]
    print("arm text bytes (-Os, per-function sections):", sizes)
    su = [o.with_suffix(".su") for o in core]
    assert toolchain.dynamic_stack_functions(su) == []
    stacks = toolchain.stack_usage(su)
    entries = ("tflm_app_rx", "tflm_app_process", "tflm_app_init")
    print("stack bytes:", {f: stacks[f] for f in entries})
    assert max(stacks[f] for f in entries) < 256
    assert toolchain.forbidden_double_symbols(arm_image.elf) == set()


def test_template_port_builds_for_the_cortex_m4f_with_the_core(out: Path, tmp_path) -> None:
    """ports/template: the blank MCU port compiles warning-free (strict flags, host and
    Cortex-M4F) with the lock functions wired in, and needs nothing but the core."""
    sources = [*app_sources(out), out / "ports" / "template" / "tflm_port_template.c"]
    flags = ("-DTFLM_PORT_LOCK_FUNCTIONS",)
    toolchain.host_compile_objects(sources, tmp_path / "host", [out], flags)
    objects = toolchain.arm_compile_objects(sources, tmp_path / "arm", [out], flags)
    defined = set().union(*(toolchain.defined_symbols(o) for o in objects))
    port = objects[-1]
    assert toolchain.undefined_symbols(port) <= defined
    assert {"tflm_port_send", "tflm_port_lock", "tflm_port_unlock", "tflm_port_on_can_rx",
            "tflm_port_poll"} <= toolchain.defined_symbols(port)
    size = toolchain.arm_size(port)
    assert size["data"] == 0 and size["bss"] == 0
    text = (out / "ports" / "template" / "tflm_port_template.c").read_text()
    assert text.count("TODO") >= 4 and "interrupt" in text


def test_generated_can_sources_include_only_allowed_headers(out: Path) -> None:
    for stem in ("tflm_can", "tflm_app", "tflm_port"):
        for suffix in (".c", ".h"):
            path = out / f"{stem}{suffix}"
            if path.exists():
                assert toolchain.disallowed_includes(path) == [], path.name
    assert "cantools version" in (out / "tflm_can.c").read_text()
    for text in ((out / "tflm_can.c").read_text(), (out / "tflm_can.h").read_text()):
        assert not re.search(r"\bmemset\b|\bdouble\b|\broundf\(|<math\.h>|<string\.h>", text)


def test_l3_bare_metal_port_sends_the_same_frames_as_the_host_build(out: Path, arm_image,
                                                                   tmp_path: Path) -> None:
    codec = CanCodec.from_folder(out)
    events = write_events(tmp_path / "events.bin", _events(codec))
    host_exe = build_host(CAN_REPLAY, out, tmp_path / "host")
    for mode in ("event", "periodic"):
        host = _host(host_exe, events, mode)
        arm = _arm(arm_image.elf, events, mode)
        assert arm.text == host.text
        assert {"ACCEPTED", "BAD_CRC", "BAD_DLC", "UNKNOWN_ID", "REPEATED_COUNTER",
                "JUMPED_COUNTER"} <= set(host.verdicts)
        assert host.state == "DEGRADED" and host.steps > 250
        receiver = E2EReceiver(codec)
        names = [receiver.receive(msg).name for _, msg in host.sent]
        assert {"Estimate1", "Estimate2", "Status"} <= set(names)
        status = [codec.decode(m) for _, m in host.sent if m.arbitration_id == 0x300]
        assert any(s.signals["Page"] == 4 and s.signals["Timeouts"] == 1 for s in status)


def test_socketcan_port_builds_strict_and_fails_cleanly_without_the_interface(
        out: Path, tmp_path: Path) -> None:
    exe = toolchain.host_build_executable(
        [*(out / f"{s}.c" for s in CORE), out / "ports" / "socketcan" / "tflm_socketcan.c"],
        tmp_path / "tflm_socketcan", include_dirs=[out])
    missing = subprocess.run([str(exe), "tflm_no_such_can9"], capture_output=True, text=True,
                             timeout=30)
    assert missing.returncode == 1 and missing.stdout == ""
    assert missing.stderr.startswith("error: tflm_no_such_can9: ")
    assert missing.stderr.count("\n") == 1
    usage = subprocess.run([str(exe), "vcan0", "--mode", "sometimes"], capture_output=True,
                           text=True, timeout=30)
    assert usage.returncode == 2
    assert usage.stderr == f"usage: {exe} IFACE [--mode event|periodic]\n"


def _make(folder: Path, *args: str) -> None:
    subprocess.run(["make", "-s", "-C", str(folder), *args], check=True, capture_output=True,
                   text=True, timeout=300)


def test_makefile_builds_the_can_library_and_both_ports(out: Path, tmp_path: Path) -> None:
    (tmp_path / "Makefile").write_text(
        f"all:\ninclude {out}/tflm.mk\n"
        "host: $(TFLM_SOCKETCAN) $(TFLM_CAN_REPLAY)\narm: $(TFLM_BAREMETAL_ELF)\n")
    _make(tmp_path, "host", f"CFLAGS={STRICT}", f"TFLM_OBJDIR={tmp_path}/host")
    assert (tmp_path / "host" / "tflm_socketcan").is_file()
    _make(tmp_path, "arm", "CC=arm-none-eabi-gcc", "AR=arm-none-eabi-ar", f"CFLAGS={ARM}",
          f"TFLM_OBJDIR={tmp_path}/arm")
    members = subprocess.run(["arm-none-eabi-ar", "t", str(tmp_path / "arm" / "libtflm_can.a")],
                             capture_output=True, text=True, check=True).stdout.split()
    assert sorted(members) == sorted(f"{s}.o" for s in CORE)
    codec = CanCodec.from_folder(out)
    events = write_events(tmp_path / "events.bin", _events(codec)[:200])
    host = _host(tmp_path / "host" / "tflm_can_replay", events, "event")
    arm = _arm(tmp_path / "arm" / "tflm_can_replay_bm.elf", events, "event")
    assert arm.text == host.text and host.sent
    assert not list(out.rglob("*.o"))


def test_cmake_builds_the_can_library_and_the_host_ports(out: Path, tmp_path: Path) -> None:
    build = tmp_path / "build"
    subprocess.run(["cmake", "-S", str(out), "-B", str(build), f"-DCMAKE_C_FLAGS={STRICT}"],
                   check=True, capture_output=True, timeout=120)
    subprocess.run(["cmake", "--build", str(build), "--target", "tflm_socketcan",
                    "tflm_can_replay"], check=True, capture_output=True, timeout=300)
    codec = CanCodec.from_folder(out)
    events = write_events(tmp_path / "events.bin", _events(codec)[:50])
    log = _host(build / "tflm_can_replay", events, "event")
    assert log.verdicts[0] == "ACCEPTED" and log.steps > 0
    assert (build / "tflm_socketcan").is_file() and (build / "libtflm_can.a").is_file()


def test_replay_output_parses_frames_and_final_state() -> None:
    payload = bytearray(6)
    payload[0] = frame_crc(data_id_list(0x0111), bytes(payload))
    text = (f"rx 0 100 2\ntx 1000 201 0 6 {payload.hex()}\ntick 1500\n"
            "end 2 7 3f800000 00000000\n")
    log = parse_replay(text)
    assert log.verdicts == ["BAD_CRC"] and log.state == "DEGRADED" and log.steps == 7
    assert log.sent[0][0] == 1000 and log.sent[0][1].arbitration_id == 0x201
    assert bytes(log.sent[0][1].data) == bytes(payload)
    assert log.xhat.tolist() == [1.0, 0.0]

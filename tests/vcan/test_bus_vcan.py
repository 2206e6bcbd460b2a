"""Kernel SocketCAN on vcan0: python-can buses and a C raw-socket echo program.

These run where the kernel has vcan0 (natively, or inside User-Mode Linux through
``python -m tflm_codegen.firmware_sim.hil.uml``; ``tests/hil/test_uml.py`` does the latter on
kernels without CAN). The throughput tests report their rates in the "vcan measurements" summary and
assert only correctness, never speed.
"""

from __future__ import annotations

import subprocess
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import can
import pytest

pytestmark = pytest.mark.vcan

CHANNEL = "vcan0"
CANFD_MTU = 72
ECHO_TIMEOUT_S = 20.0

Report = Callable[[str, float, str], None]

ECHO_C = r"""
/* Raw SocketCAN echo and ping: `can_echo echo IF N` answers N frames with id + 1 and every
 * data byte inverted; `can_echo ping IF N` sends N frames, checks each answer and prints
 * round trips per second. Both print "ready" once bound; a 5 s receive timeout exits 1. */
#define _DEFAULT_SOURCE
#include <linux/can.h>
#include <linux/can/raw.h>
#include <net/if.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/ioctl.h>
#include <sys/socket.h>
#include <sys/time.h>
#include <time.h>
#include <unistd.h>

static int open_bus(const char *ifname) {
    int s = socket(PF_CAN, SOCK_RAW, CAN_RAW);
    if (s < 0) { perror("socket"); exit(2); }
    int on = 1;
    (void)setsockopt(s, SOL_CAN_RAW, CAN_RAW_FD_FRAMES, &on, sizeof on);
    struct timeval tv = {5, 0};
    if (setsockopt(s, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv) < 0) { perror("rcvtimeo"); exit(2); }
    struct ifreq ifr;
    memset(&ifr, 0, sizeof ifr);
    strncpy(ifr.ifr_name, ifname, IFNAMSIZ - 1);
    if (ioctl(s, SIOCGIFINDEX, &ifr) < 0) { perror("SIOCGIFINDEX"); exit(2); }
    struct sockaddr_can addr;
    memset(&addr, 0, sizeof addr);
    addr.can_family = AF_CAN;
    addr.can_ifindex = ifr.ifr_ifindex;
    if (bind(s, (struct sockaddr *)&addr, sizeof addr) < 0) { perror("bind"); exit(2); }
    return s;
}

static int echo(int s, long n) {
    struct canfd_frame f;
    for (long i = 0; i < n; i++) {
        ssize_t got = read(s, &f, sizeof f);
        if (got != CAN_MTU && got != CANFD_MTU) { perror("echo read"); return 1; }
        f.can_id = (f.can_id & ~CAN_EFF_MASK) | ((f.can_id + 1) & CAN_EFF_MASK);
        for (int k = 0; k < f.len; k++) f.data[k] = (unsigned char)~f.data[k];
        if (write(s, &f, (size_t)got) != got) { perror("echo write"); return 1; }
    }
    return 0;
}

static int ping(int s, long n) {
    struct can_frame out, in;
    struct timespec t0, t1;
    memset(&out, 0, sizeof out);
    out.can_id = 0x100;
    out.len = 8;
    clock_gettime(CLOCK_MONOTONIC, &t0);
    for (long i = 0; i < n; i++) {
        memcpy(out.data, &i, sizeof i);
        if (write(s, &out, sizeof out) != sizeof out) { perror("ping write"); return 1; }
        if (read(s, &in, sizeof in) != sizeof in) { perror("ping read"); return 1; }
        for (int k = 0; k < 8; k++) {
            if (in.can_id != 0x101 || (in.data[k] ^ out.data[k]) != 0xFF) {
                fprintf(stderr, "bad answer at %ld\n", i);
                return 1;
            }
        }
    }
    clock_gettime(CLOCK_MONOTONIC, &t1);
    double dt = (double)(t1.tv_sec - t0.tv_sec) + 1e-9 * (double)(t1.tv_nsec - t0.tv_nsec);
    printf("round_trips_per_s %.1f\n", (double)n / dt);
    return 0;
}

int main(int argc, char **argv) {
    if (argc != 4) { fprintf(stderr, "usage: %s echo|ping IF N\n", argv[0]); return 2; }
    int s = open_bus(argv[2]);
    long n = strtol(argv[3], NULL, 10);
    printf("ready\n");
    fflush(stdout);
    int rc = strcmp(argv[1], "echo") == 0 ? echo(s, n) : ping(s, n);
    close(s);
    return rc;
}
"""


def _fd_supported() -> bool:
    try:
        return int(Path(f"/sys/class/net/{CHANNEL}/mtu").read_text()) == CANFD_MTU
    except OSError:
        return False


@pytest.fixture(scope="module")
def can_echo(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The C echo/ping program, compiled with gcc."""
    folder = tmp_path_factory.mktemp("can_echo")
    source, exe = folder / "can_echo.c", folder / "can_echo"
    source.write_text(ECHO_C)
    proc = subprocess.run(["gcc", "-std=gnu99", "-O2", "-Wall", "-Wextra", "-Werror", "-o",
                           str(exe), str(source)], capture_output=True, text=True, check=False)
    assert proc.returncode == 0, f"gcc failed:\n{proc.stderr}"
    return exe


@pytest.fixture
def bus_pair() -> Iterator[tuple[can.BusABC, can.BusABC]]:
    """Two python-can socketcan buses on vcan0 (CAN FD enabled where the link allows)."""
    fd = _fd_supported()
    a = can.Bus(interface="socketcan", channel=CHANNEL, fd=fd)
    b = can.Bus(interface="socketcan", channel=CHANNEL, fd=fd)
    try:
        yield a, b
    finally:
        a.shutdown()
        b.shutdown()


def _start(exe: Path, mode: str, count: int) -> subprocess.Popen[str]:
    """Start ``can_echo MODE vcan0 COUNT`` and wait until its socket is bound."""
    proc = subprocess.Popen([str(exe), mode, CHANNEL, str(count)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    assert proc.stdout is not None
    line = proc.stdout.readline()
    assert line == "ready\n", f"can_echo did not start: {line!r} {proc.stderr.read()!r}"
    return proc


def _finish(proc: subprocess.Popen[str]) -> str:
    out, err = proc.communicate(timeout=ECHO_TIMEOUT_S)
    assert proc.returncode == 0, f"can_echo failed ({proc.returncode}): {err}"
    return out


def _same(sent: can.Message, got: can.Message | None) -> None:
    assert got is not None, f"no frame received for {sent}"
    assert got.arbitration_id == sent.arbitration_id
    assert got.is_extended_id == sent.is_extended_id
    assert got.is_remote_frame == sent.is_remote_frame
    assert got.is_fd == sent.is_fd
    assert got.dlc == sent.dlc
    assert bytes(got.data) == bytes(sent.data)


def test_classic_frames_between_two_buses(bus_pair: tuple[can.BusABC, can.BusABC]) -> None:
    a, b = bus_pair
    frames = [
        can.Message(arbitration_id=0x123, data=bytes(range(8)), is_extended_id=False),
        can.Message(arbitration_id=0x1ABCDE0, data=b"\x01\x02\x03", is_extended_id=True),
        can.Message(arbitration_id=0x7FF, data=b"", is_extended_id=False),
        can.Message(arbitration_id=0x42, is_remote_frame=True, dlc=4, is_extended_id=False),
    ]
    for frame in frames:
        a.send(frame)
        _same(frame, b.recv(timeout=2.0))
    assert a.recv(timeout=0.05) is None, "a bus must not receive its own frames by default"


def test_fd_frames_between_two_buses(bus_pair: tuple[can.BusABC, can.BusABC]) -> None:
    if not _fd_supported():
        pytest.skip(f"{CHANNEL} has no CAN FD MTU ({CANFD_MTU})")
    a, b = bus_pair
    for size, brs in ((64, True), (12, False), (48, True)):
        frame = can.Message(arbitration_id=0x18DAF110, data=bytes(range(size)), is_fd=True,
                            bitrate_switch=brs, is_extended_id=True)
        a.send(frame)
        got = b.recv(timeout=2.0)
        _same(frame, got)
        assert got is not None and got.bitrate_switch == brs


def test_c_echo_round_trip(can_echo: Path) -> None:
    fd = _fd_supported()
    frames = [can.Message(arbitration_id=0x100 + i, data=bytes([i] * 8), is_extended_id=False)
              for i in range(8)]
    frames.append(can.Message(arbitration_id=0x1FFFFFF0, data=b"\x00\xff\x5a",
                              is_extended_id=True))
    if fd:
        frames.append(can.Message(arbitration_id=0x200, data=bytes(range(64)), is_fd=True,
                                  bitrate_switch=True, is_extended_id=False))
    proc = _start(can_echo, "echo", len(frames))
    with can.Bus(interface="socketcan", channel=CHANNEL, fd=fd) as bus:
        for frame in frames:
            bus.send(frame)
            expected = can.Message(arbitration_id=frame.arbitration_id + 1,
                                   data=bytes(~x & 0xFF for x in frame.data), is_fd=frame.is_fd,
                                   is_extended_id=frame.is_extended_id)
            _same(expected, bus.recv(timeout=2.0))
    _finish(proc)


def test_python_can_ping_pong_rate(can_echo: Path, vcan_report: Report) -> None:
    count = 2000
    proc = _start(can_echo, "echo", count)
    with can.Bus(interface="socketcan", channel=CHANNEL) as bus:
        start = time.perf_counter()
        for i in range(count):
            bus.send(can.Message(arbitration_id=0x100, data=i.to_bytes(8, "little"),
                                 is_extended_id=False))
            got = bus.recv(timeout=2.0)
            assert got is not None and got.arbitration_id == 0x101
            assert bytes(got.data) == bytes(~x & 0xFF for x in i.to_bytes(8, "little"))
        elapsed = time.perf_counter() - start
    _finish(proc)
    vcan_report("python-can <-> C echo, frames", 2 * count / elapsed, "frames/s")
    vcan_report("python-can <-> C echo, round trips", count / elapsed, "round trips/s")


def test_python_can_two_bus_rate(bus_pair: tuple[can.BusABC, can.BusABC],
                                 vcan_report: Report) -> None:
    a, b = bus_pair
    count = 1000
    start = time.perf_counter()
    for i in range(count):
        a.send(can.Message(arbitration_id=0x10, data=i.to_bytes(4, "little"),
                           is_extended_id=False))
        got = b.recv(timeout=2.0)
        assert got is not None and int.from_bytes(got.data, "little") == i
        b.send(can.Message(arbitration_id=0x11, data=got.data, is_extended_id=False))
        back = a.recv(timeout=2.0)
        assert back is not None and back.arbitration_id == 0x11
    elapsed = time.perf_counter() - start
    vcan_report("python-can <-> python-can (one thread), frames", 2 * count / elapsed,
                "frames/s")


def test_c_ping_pong_rate(can_echo: Path, vcan_report: Report) -> None:
    count = 10000
    echo = _start(can_echo, "echo", count)
    ping = _start(can_echo, "ping", count)
    out = _finish(ping)
    _finish(echo)
    rate = float(out.split()[-1])
    assert out.startswith("round_trips_per_s") and rate > 0
    vcan_report("C raw socket ping <-> C echo", rate, "round trips/s")

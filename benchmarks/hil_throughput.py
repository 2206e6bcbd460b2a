"""HIL throughput: lockstep steps/s per lane against the lane's own ping-pong floor; jitter.

For each lane, interleaved ``--repeats`` times in the same run (medians reported):

* **lockstep**: :meth:`tflm_codegen.firmware_sim.hil.plant_node.PlantNode.run_lockstep` over the
  whole section 4 scenario of the shipped example (FE truth plant, controller, E2E frames, the
  firmware in ``event`` mode answering every sample), as opened by
  :func:`tflm_codegen.firmware_sim.hil.lanes.open_lane`;
* **floor**: a plain python-can ping-pong on the same lane bus (the same
  :class:`tflm_codegen.firmware_sim.hil.lanes.EchoBus` over the same python-can interface): the
  pre-encoded sensor frames of the scenario go out one at a time and each waits for two
  frames back (the two estimate frames the firmware sends per step; its 10 ms status frame
  is left out), sent by a trivial responder: on vcan a C raw-socket echo process (compiled
  here with gcc), in process a python-can ``virtual`` bus answering in the lane's
  ``after_send`` hook, as the inproc firmware does.

Lanes: ``uml`` = the vcan lane inside User-Mode Linux (this script re-runs itself there
with ``--inside``; natively ``vcan`` when the kernel has vcan0) and ``inproc``. Also, in
the uml/vcan lane, **realtime**: :meth:`PlantNode.run_realtime` for 5 s at 1 kHz against
the firmware in ``periodic`` mode (the scenario stretched to 5 s with half the
acceleration, so that the slider stays inside the ±1 m frame range). Reported: p50/p99/max
of the plant's send period; of the interval between complete estimate sets as the kernel
queued them to the plant's socket (SocketCAN receive timestamps; sets lost before the
plant show up as longer intervals); of the latency from sending sample k to the next
complete set (kernel timestamps, and as read by the node); missed deadlines (a send one
period or more late); the firmware's own step count against the sets the plant received.

Targets (issue 5): lockstep in the uml lane ≥ 1,000 steps/s and ≥ 0.5 × its floor; inproc
≥ 50,000 steps/s; realtime 5 s at 1 kHz in the uml lane without a missed deadline. The
plant alone (``ClosedLoop`` sample + advance, no bus) is printed as a reference row.
Exit status 1 when a target is missed.

Run: python3 benchmarks/hil_throughput.py [--repeats 5]
"""

from __future__ import annotations

import argparse
import json
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import can
import numpy as np
from floor_frames import answer_frames, sensor_frames
from inside_uml import measure_inside_uml

from tflm_codegen.config.document import Config, load_config
from tflm_codegen.emit.pipeline import generate
from tflm_codegen.firmware_sim.hil import uml
from tflm_codegen.firmware_sim.hil.can_codec import CanCodec
from tflm_codegen.firmware_sim.hil.lanes import EchoBus, build_firmware, lane_bus, open_lane
from tflm_codegen.firmware_sim.hil.plant_node import PlantNode
from tflm_codegen.firmware_sim.toolchain import toolchain
from tflm_codegen.sim.scenario import ClosedLoop

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "paper_table1.yaml"
CHANNEL = "vcan0"
LOCKSTEP_TARGET = {"uml": 1_000.0, "vcan": 1_000.0, "inproc": 50_000.0}
FLOOR_RATIO_TARGET = 0.5
REALTIME_SECONDS = 5.0

ECHO_C = r"""
/* hil_echo IFACE SENSOR_ID ID:LEN...: answers each classic frame with identifier SENSOR_ID
 * with one frame per ID:LEN (payload: the received bytes, zero-padded); "ready" once
 * bound; SIGTERM ends it with status 0. */
#define _DEFAULT_SOURCE
#include <linux/can.h>
#include <net/if.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/socket.h>
#include <sys/time.h>
#include <unistd.h>

static volatile sig_atomic_t stop = 0;
static void on_term(int s) { (void)s; stop = 1; }

int main(int argc, char **argv) {
    if (argc < 4) { fprintf(stderr, "usage: %s IFACE SENSOR_ID ID:LEN...\n", argv[0]); return 2; }
    int n = argc - 3;
    struct can_frame answers[16];
    if (n > 16) return 2;
    for (int i = 0; i < n; i++) {
        memset(&answers[i], 0, sizeof answers[i]);
        answers[i].can_id = (canid_t)strtoul(argv[3 + i], NULL, 0);
        answers[i].len = (unsigned char)atoi(strchr(argv[3 + i], ':') + 1);
    }
    canid_t sensor = (canid_t)strtoul(argv[2], NULL, 0);
    struct sigaction sa;
    memset(&sa, 0, sizeof sa);
    sa.sa_handler = on_term;
    sigaction(SIGTERM, &sa, NULL);
    int s = socket(PF_CAN, SOCK_RAW, CAN_RAW);
    struct timeval tv = {0, 200000};
    setsockopt(s, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
    struct sockaddr_can addr;
    memset(&addr, 0, sizeof addr);
    addr.can_family = AF_CAN;
    addr.can_ifindex = (int)if_nametoindex(argv[1]);
    if (s < 0 || addr.can_ifindex == 0 || bind(s, (struct sockaddr *)&addr, sizeof addr) < 0) {
        perror("hil_echo");
        return 1;
    }
    printf("ready\n");
    fflush(stdout);
    struct can_frame in;
    while (!stop) {
        if (read(s, &in, sizeof in) != (ssize_t)sizeof in || in.can_id != sensor) continue;
        for (int i = 0; i < n; i++) {
            memcpy(answers[i].data, in.data, answers[i].len);
            if (write(s, &answers[i], sizeof answers[i]) != (ssize_t)sizeof answers[i]) return 1;
        }
    }
    close(s);
    return 0;
}
"""


# ----------------------------------------------------------------------------- set-up


def _prepare(work: Path) -> tuple[Config, Path, CanCodec]:
    """Generate the shipped example into ``work`` (once; the guest reuses it)."""
    out = work / "tflm"
    if not (out / "report.json").is_file():
        generate(EXAMPLE, out)
    return load_config(EXAMPLE), out, CanCodec.from_folder(out)


# ----------------------------------------------------------------------------- measurements


def _plant_alone(config: Config) -> float:
    loop = ClosedLoop(config)
    start = time.perf_counter()
    for _ in range(loop.steps):
        loop.sample()
        loop.advance()
    return loop.steps / (time.perf_counter() - start)


def _lockstep(lane: str, config: Config, out: Path, built: Path, codec: CanCodec) -> float:
    with open_lane(lane, out, out.parent / f"build-{lane}", firmware_file=built) as (bus, _):
        log = PlantNode(config, codec, bus).run_lockstep()
    if log.counts["unanswered"]:
        raise RuntimeError(f"{lane}: {log.counts['unanswered']} samples unanswered")
    return log.steps / log.elapsed


def _ping_pong(bus: can.BusABC, frames: list[can.Message], answers: set[int]) -> float:
    """Round trips per second: each frame out, then two answer frames back."""
    start = time.perf_counter()
    for frame in frames:
        bus.send(frame)
        got = 0
        while got < 2:
            msg = bus.recv(1.0)
            if msg is None:
                raise RuntimeError("ping-pong: no answer within 1 s")
            got += msg.arbitration_id in answers
    return len(frames) / (time.perf_counter() - start)


class _VirtualEcho:
    """The inproc floor's responder: a python-can virtual bus answering in ``pump``."""

    def __init__(self, channel: str, answers: list[tuple[int, int]]) -> None:
        self.bus = can.Bus(interface="virtual", channel=channel)
        self.answers = answers

    def pump(self) -> None:
        while (msg := self.bus.recv(0.0)) is not None:
            for ident, length in self.answers:
                self.bus.send(can.Message(arbitration_id=ident, is_extended_id=False,
                                          data=bytes(msg.data[:length]).ljust(length, b"\0")))


def _floor_inproc(frames: list[can.Message], codec: CanCodec) -> float:
    answers = answer_frames(codec)
    channel = f"hil-floor-{time.monotonic_ns()}"
    echo = _VirtualEcho(channel, answers)
    bus = EchoBus(lane_bus("inproc", channel), clock=lambda msg: msg.timestamp,
                  after_send=echo.pump)
    try:
        return _ping_pong(bus, frames, {ident for ident, _ in answers})
    finally:
        bus.shutdown()
        echo.bus.shutdown()


def _build_echo(work: Path) -> Path:
    source, exe = work / "hil_echo.c", work / "hil_echo"
    if not exe.is_file():
        source.write_text(ECHO_C)
        subprocess.run([toolchain.require_tool("gcc"), "-std=gnu99", "-O2", "-Wall", "-o",
                        str(exe), str(source)], check=True)
    return exe


def _floor_vcan(frames: list[can.Message], codec: CanCodec, echo: Path) -> float:
    answers = answer_frames(codec)
    args = [f"{ident:#x}:{length}" for ident, length in answers]
    proc = subprocess.Popen([str(echo), CHANNEL, str(codec.message("Sensor").frame_id), *args],
                            stdout=subprocess.PIPE, text=True)
    try:
        assert proc.stdout is not None and proc.stdout.readline() == "ready\n"
        bus = EchoBus(lane_bus("vcan", CHANNEL))
        try:
            return _ping_pong(bus, frames, {ident for ident, _ in answers})
        finally:
            bus.shutdown()
    finally:
        proc.send_signal(signal.SIGTERM)
        proc.wait(10)


class _Timeline(can.Listener):
    """Send times of the plant's sensor frames and arrival times of complete estimate sets.

    Both on the ``time.time()`` clock: the lane bus stamps its own (echoed) frames when
    they are sent, SocketCAN stamps a received frame when the kernel queues it, so the
    figures do not include the plant node's own delay in reading its socket.
    """

    def __init__(self, codec: CanCodec) -> None:
        self.sensor_id = codec.message("Sensor").frame_id
        self.last_id = max(m.frame_id for m in codec.db.messages
                           if m.name.startswith("Estimate"))
        self.sent: list[float] = []
        self.sets: list[float] = []

    def on_message_received(self, msg: can.Message) -> None:
        if msg.arbitration_id == self.sensor_id and not msg.is_rx:
            self.sent.append(msg.timestamp)
        elif msg.arbitration_id == self.last_id and msg.is_rx:
            self.sets.append(msg.timestamp)

    def latency(self) -> np.ndarray:
        """Send of each sensor frame to the next complete set's arrival, s (NaN: none)."""
        sent, sets = np.asarray(self.sent), np.asarray(self.sets)
        following = np.searchsorted(sets, sent, side="right")
        found = following < sets.size
        latency = np.full(sent.size, np.nan)
        latency[found] = sets[following[found]] - sent[found]
        return latency


def _realtime(out: Path, built: Path, codec: CanCodec) -> dict[str, float]:
    config = load_config(EXAMPLE)
    scenario = replace(config.scenario, duration=REALTIME_SECONDS,
                       acceleration=config.scenario.acceleration / 2)
    config = replace(config, scenario=scenario)
    with open_lane("vcan", out, out.parent / "build-vcan", mode="periodic",
                   firmware_file=built) as (bus, firmware):
        timeline = _Timeline(codec)
        log = PlantNode(config, codec, bus, listeners=[timeline]).run_realtime()
        stopped = firmware.stop().stderr
    firmware_steps = int(stopped.split()[1])
    tx_failed = max((f.signals["TxFailed"] for _, f in log.status if "TxFailed" in f.signals),
                    default=0)
    period = np.diff(log.send_time) * 1e3
    steps = np.diff(timeline.sets) * 1e3
    latency = timeline.latency() * 1e3
    node_latency = log.latency[np.isfinite(log.latency)] * 1e3
    result = {"samples": float(log.steps), "missed": float(log.counts["deadline_misses"]),
              "unanswered": float(log.counts["unanswered"]),
              "firmware_steps": float(firmware_steps),
              "sets_seen": float(len(timeline.sets)),
              "e2e_rejected": float(log.counts["rejected"]), "tx_failed": float(tx_failed)}
    for name, values in (("period", period), ("step", steps),
                         ("latency", latency[np.isfinite(latency)]),
                         ("node_latency", node_latency)):
        result.update({f"{name}_p50": float(np.percentile(values, 50)),
                       f"{name}_p99": float(np.percentile(values, 99)),
                       f"{name}_max": float(values.max())})
    return result


def measure_lane(lane: str, work: Path, repeats: int) -> dict[str, object]:
    """Interleaved floor and lockstep repeats on ``lane`` (``vcan`` or ``inproc``)."""
    config, out, codec = _prepare(work)
    built = build_firmware(lane, out, work / f"build-{lane}")
    frames = sensor_frames(config, codec)
    echo = _build_echo(work) if lane == "vcan" else None
    floors, locksteps, plants = [], [], []
    for _ in range(repeats):
        floors.append(_floor_vcan(frames, codec, echo) if echo else _floor_inproc(frames, codec))
        locksteps.append(_lockstep(lane, config, out, built, codec))
        plants.append(_plant_alone(config))
    result: dict[str, object] = {"floor": floors, "lockstep": locksteps, "plant": plants}
    if lane == "vcan":
        result["realtime"] = _realtime(out, built, codec)
    return result


# ----------------------------------------------------------------------------- report


def _verdict(ok: bool) -> str:
    return "PASS" if ok else "FAIL"


def report(results: dict[str, dict[str, object]]) -> bool:
    """Print the table; True when every target is met."""
    ok_all = True
    print(f"{'lane':<7} {'lockstep steps/s':>17} {'floor round trips/s':>20} "
          f"{'lockstep/floor':>15} {'plant alone steps/s':>20}  targets")
    for lane, result in results.items():
        lock = statistics.median(result["lockstep"])
        floor = statistics.median(result["floor"])
        plant = statistics.median(result["plant"])
        ratio = lock / floor
        target = LOCKSTEP_TARGET[lane]
        checks = [(f">= {target:,.0f} steps/s", lock >= target)]
        if lane != "inproc":
            checks.append((f"ratio >= {FLOOR_RATIO_TARGET}", ratio >= FLOOR_RATIO_TARGET))
        ok_all &= all(ok for _, ok in checks)
        verdicts = "; ".join(f"{what} {_verdict(ok)}" for what, ok in checks)
        print(f"{lane:<7} {lock:>17,.0f} {floor:>20,.0f} {ratio:>15.2f} {plant:>20,.0f}  "
              f"{verdicts}")
    for lane, result in results.items():
        rt = result.get("realtime")
        if not isinstance(rt, dict):
            continue
        ok = rt["missed"] == 0
        ok_all &= ok
        print(f"\nrealtime, {lane} lane, {rt['samples']:.0f} samples at 1 kHz "
              f"({REALTIME_SECONDS:g} s), firmware in periodic mode:")
        print(f"  {'ms':<30} {'p50':>7} {'p99':>7} {'max':>7}")
        for name, label in (("period", "plant send period"),
                            ("step", "estimate sets, kernel arrival"),
                            ("latency", "send -> next set (kernel)"),
                            ("node_latency", "send -> set read by node")):
            print(f"  {label:<30} {rt[name + '_p50']:>7.3f} {rt[name + '_p99']:>7.3f} "
                  f"{rt[name + '_max']:>7.3f}")
        print(f"  missed deadlines (send >= 1 T late): {rt['missed']:.0f} (goal 0: "
              f"{_verdict(ok)}); samples without an answer: {rt['unanswered']:.0f}")
        print(f"  firmware steps (its own 1 kHz timer): {rt['firmware_steps']:.0f}; estimate "
              f"sets the plant received: {rt['sets_seen']:.0f}; Observer frames failing "
              f"the plant's E2E check (frames lost before it): {rt['e2e_rejected']:.0f}; "
              f"firmware TxFailed: {rt['tx_failed']:.0f}")
    return ok_all


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--inside", action="store_true",
                        help="measure the vcan lane here and print JSON (used inside UML)")
    parser.add_argument("--work", type=Path, help="working folder (default: a temporary one)")
    args = parser.parse_args()
    if args.inside:
        print(json.dumps(measure_lane("vcan", args.work, args.repeats)))
        return 0
    with tempfile.TemporaryDirectory(prefix="hil-bench-") as tmp:
        work = args.work or Path(tmp)
        _prepare(work)
        results = {"inproc": measure_lane("inproc", work, args.repeats)}
        if uml.kernel_has_vcan(CHANNEL):
            results["vcan"] = measure_lane("vcan", work, args.repeats)
        else:
            inner = measure_inside_uml(__file__, ["--work", str(work), "--repeats",
                                                  str(args.repeats)], cwd=ROOT, timeout=900)
            if inner is None:
                return 2
            results["uml"] = inner
    print(f"medians of {args.repeats} interleaved repeats; scenario: "
          f"{ClosedLoop(load_config(EXAMPLE)).steps} samples of the shipped example\n")
    return 0 if report(results) else 1


if __name__ == "__main__":
    sys.exit(main())

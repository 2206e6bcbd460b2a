"""One measurement, one update: the C application through a schedule of missing, late,
repeated, reordered and gapped samples, against a Python float64 reference.

The application (``<name>_app.c`` with the observer, through ctypes) gets the frames of a
stretch of the shipped example's scenario with faults at known samples, in event mode (a
process call after each frame) and in periodic mode (frames at given times between the
ticks of its own 1 ms grid). The sequence of update and predict-only steps each schedule
must produce is written out below by hand from the rules in ``<name>_app.h`` ("Samples",
"Scheduling"), not taken from the code: the C must answer exactly those samples, in that
order, with the stated ``EstStep``, and after every call its state must equal the float64
reference of the same sequence (:meth:`DiscreteObserver.run`) to 1e-5 of each state's
range over the run.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import can
import numpy as np
import pytest

from helpers.can_plant import Plant
from tflm_codegen.can.layout import STEP_SIGNAL
from tflm_codegen.config.document import Config, load_config
from tflm_codegen.design.discretize import Step
from tflm_codegen.design.observer import design_observer
from tflm_codegen.emit.pipeline import generate
from tflm_codegen.firmware_sim.hil.can_codec import CanCodec
from tflm_codegen.firmware_sim.toolchain.can_app import CanApp, build_app_library
from tflm_codegen.sim.scenario import simulate_truth

pytestmark = pytest.mark.toolchain

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / "examples" / "paper_table1.yaml"
SAMPLES = 110
RELATIVE = 1e-5
UPDATE, PREDICT, RESTART = 0, 1, 2


@pytest.fixture(scope="module")
def setup(tmp_path_factory: pytest.TempPathFactory) -> tuple[Config, CanApp, CanCodec, list]:
    work = tmp_path_factory.mktemp("schedule")
    config = load_config(EXAMPLE)
    assert config.can.max_counter_delta == 4          # the schedules below bridge 3 at most
    out = generate(EXAMPLE, work / "out")
    app = CanApp(build_app_library(out, work / "lib"), out)
    short = replace(config, scenario=replace(config.scenario, duration=SAMPLES * 1e-3))
    truth = simulate_truth(short)
    codec = CanCodec.from_folder(out)
    plant = Plant(codec)
    assert not plant.separate                         # the force travels in the sensor frame
    records = [plant.quantized(f, z, w) for f, (z, w) in zip(truth.force, truth.measurements,
                                                             strict=True)]
    return config, app, codec, records


def _frame(codec: CanCodec, records: list, k: int):
    """Sample k's sensor frame, counter k mod 16 (the sensor node counts every sample)."""
    force, z, w = records[k]
    return codec.encode("Sensor", {"SliderPosition": z, "TipDeflection": w, "Force": force},
                        k % 16)


def _reference(config: Config, records: list, ops: list[tuple[str, int]]) -> np.ndarray:
    """x̂ after each step of ``ops`` ((kind, sample) pairs), float64, from x̂ = [Z_0, 0...].

    A predict-only step for a missing sample uses the held force: that of the last sample
    used before it; a restart starts at the sample's slider position (beam at rest).
    """
    design = design_observer(config)
    nx = design.model.state_dim
    x = np.zeros(nx)
    x[0] = records[0][1]
    states, held = [x], records[0][0]
    for kind, k in ops:
        force, z, w = records[k]
        if kind == "restart":
            x = np.zeros(nx)
            x[0] = z
        if kind == "predict":
            step = Step(held)
        else:
            held = force
            step = Step(force, np.array([z, w]))
        x = design.discrete.run([step], x)[-1]
        states.append(x)
    return np.array(states)


def _drive(app, codec, records, events, mode: str):
    """Start the application and feed it ``events`` ((time µs, sample or None for a
    tick)); after each, yield the event and the frames the application sent."""
    app.init(mode, records[0][1])
    if mode == "periodic":
        app.process(0)                                       # the port's timer starts
    for time_us, k in events:
        if k is None:
            app.process(time_us)
        elif mode == "event":
            app.rx(_frame(codec, records, k), time_us)          # rx, then process
        else:
            app.receive(_frame(codec, records, k), time_us)     # the RX interrupt alone
        yield time_us, k, app.sent()


def _check(config, app, codec, records, events, ops, mode: str,
           relative: float = RELATIVE) -> None:
    """Drive ``events``; compare with ``ops``, the state to ``relative`` of each state's
    range over the run."""
    reference = _reference(config, records, ops)
    scale = np.abs(reference).max(axis=0) + 1e-12
    answers = []
    for time_us, k, sent in _drive(app, codec, records, events, mode):
        frames = [codec.decode(m) for m in sent]
        answers += [(f.counter, f.signals[STEP_SIGNAL]) for f in frames
                    if STEP_SIGNAL in f.signals]
        steps = int(app.counters()["steps"])
        error = np.abs(app.xhat().astype(float) - reference[steps]) / scale
        assert error.max() <= relative, (time_us, k, steps, error.max())
    kinds = {"update": UPDATE, "predict": PREDICT, "restart": RESTART}
    assert answers == [(k % 16, kinds[kind]) for kind, k in ops]
    assert int(app.counters()["steps"]) == len(ops)


def test_event_mode_bridges_gaps_drops_repeats_and_late_ones_and_restarts(setup) -> None:
    config, app, codec, records = setup
    sent = [*range(0, 20), *range(21, 31), 30, *range(31, 40), 41, 40, *range(42, 50),
            *range(53, 60), *range(64, SAMPLES)]
    events = [(1000 * t + (20_000 if k >= 90 else 0), k) for t, k in enumerate(sent)]
    ops = [("update", k) for k in range(20)]
    ops += [("predict", 20), ("update", 21)]                 # 20 missing: bridged
    ops += [("update", k) for k in range(22, 40)]            # 30 twice: the copy is repeated
    ops += [("predict", 40), ("update", 41)]                 # 41 before 40: 40 comes late
    ops += [("update", k) for k in range(42, 50)]
    ops += [("predict", 50), ("predict", 51), ("predict", 52), ("update", 53)]   # gap of 3
    ops += [("update", k) for k in range(54, 60)]
    ops += [("restart", 65)]          # 60..63 missing: 64 is a jump of 5 (rejected), 65 restarts
    ops += [("update", k) for k in range(66, SAMPLES)]   # 90 comes 21 ms after 89: a timeout,
    _check(config, app, codec, records, events, ops, "event")     # but nothing was lost
    counters = app.counters()
    assert counters["REPEATED_COUNTER"] == 1 and counters["LATE_COUNTER"] == 1
    assert counters["JUMPED_COUNTER"] == 1 and counters["restarts"] == 1
    assert counters["predicted"] == 5 and counters["timeouts"] == 1


def test_periodic_mode_uses_each_sample_once_whatever_its_timing(setup) -> None:
    config, app, codec, records = setup
    arrival = {k: 1000 * k + 300 for k in range(SAMPLES)}
    arrival.update({11: 11_950, 12: 12_010})                 # jitter across a tick
    arrival.update({21: 20_900})                             # two samples in one period
    arrival.update({30: 31_100})                             # a period without one
    arrival.update({40: 42_700})                             # after its prediction
    arrival.update({61: 60_400, 60: 60_600})                 # 61 before 60
    arrival.update({k: 97_310 + 10 * (k - 92) for k in range(92, 98)})   # 92..96 held up
    for k in (41, 42, 70, 71, 72, 73, 74):                    # lost
        del arrival[k]
    events = [(t, k) for k, t in arrival.items()]
    events += [(50_550, 50)]                                 # a duplicate
    events += [(1000 * j, None) for j in range(1, SAMPLES + 1)]
    events.sort(key=lambda event: (event[0], event[1] is None))
    ops = [("update", k) for k in range(40)]                 # 11..12, 20..21, 30..31 as they come
    ops += [("predict", 40), ("predict", 41)]                # 40 overdue at 42 ms, 41 at 43 ms
    ops += [("predict", 42), ("update", 43)]                 # 40 came late; 43 bridges 42
    ops += [("update", k) for k in range(44, 60)]
    ops += [("predict", 60), ("update", 61)]
    ops += [("update", k) for k in range(62, 70)]
    ops += [("predict", 70), ("predict", 71), ("predict", 72)]   # at 72, 73, 74 ms; no more
    ops += [("restart", 76)]          # 75 is a jump of 6 from 69 (rejected); 76 restarts
    ops += [("update", k) for k in range(77, 92)]
    # 92..97 held up 5 ms (no timeout): 92..94 predicted at 94, 95, 96 ms, none at 97 ms
    # (3 in a row); at 98 ms 92..94 are late and 95..97 updates
    ops += [("predict", 92), ("predict", 93), ("predict", 94)]
    ops += [("update", k) for k in range(95, SAMPLES)]
    _check(config, app, codec, records, events, ops, "periodic")
    counters = app.counters()
    assert counters["REPEATED_COUNTER"] == 1 and counters["LATE_COUNTER"] == 1
    assert counters["late_samples"] == 4 and counters["JUMPED_COUNTER"] == 1
    assert counters["predicted"] == 10 and counters["restarts"] == 1
    assert counters["timeouts"] == 0


def _held_up_task(resume_ms: int) -> list[tuple[int, int | None]]:
    """Every sample on time (k ms + 300 µs, through the RX interrupt); the task's ticks at
    every ms except 41 .. resume_ms - 1 (held up: a flash erase, a loaded host)."""
    events: list[tuple[int, int | None]] = [(1000 * k + 300, k) for k in range(SAMPLES)]
    events += [(1000 * j, None) for j in range(1, SAMPLES + 1) if not 41 <= j < resume_ms]
    return sorted(events, key=lambda event: (event[0], event[1] is None))


def _estimate_frames(app, codec, records, events) -> list[tuple[int, bytes]]:
    """Periodic mode: every estimate frame the application sends for ``events``, as
    (identifier, data)."""
    return [(m.arbitration_id, bytes(m.data))
            for _, _, sent in _drive(app, codec, records, events, "periodic")
            for m in sent if codec.decode(m).name.startswith("Estimate")]


def test_a_task_held_up_within_the_queue_answers_every_sample_afterwards(setup) -> None:
    _, app, codec, records = setup
    # held up from 41 to 65 ms: samples 40..64 wait in the mailbox (25 of 32 places); they
    # came on time, so no timeout: at 65 ms every one is an update, in order, and every
    # estimate frame is bit for bit the one of a task that ran on time
    on_time = _estimate_frames(app, codec, records, _held_up_task(41))
    held_up = _estimate_frames(app, codec, records, _held_up_task(65))
    counters = app.counters()
    assert counters["timeouts"] == 0 and counters["restarts"] == 0
    assert counters["predicted"] == 0 and counters["late_samples"] == 0
    assert int(counters["steps"]) == SAMPLES
    assert len(on_time) == 2 * SAMPLES and held_up == on_time
    answers = [codec.decode(can.Message(arbitration_id=i, data=d, is_extended_id=False))
               for i, d in held_up]
    assert [(f.counter, f.signals[STEP_SIGNAL]) for f in answers
            if STEP_SIGNAL in f.signals] == [(k % 16, UPDATE) for k in range(SAMPLES)]


def test_a_task_held_up_past_the_queue_restarts_after_the_exact_gap(setup) -> None:
    config, app, codec, records = setup
    # held up from 41 to 88 ms: 48 samples (40..87) came, the mailbox kept the newest 32
    # (56..87): 16 missing, which the 4-bit counter alone cannot tell from none; more than
    # predictions bridge, so 56 restarts the observer
    ops = [("update", k) for k in range(40)] + [("restart", 56)]
    ops += [("update", k) for k in range(57, SAMPLES)]
    _check(config, app, codec, records, _held_up_task(88), ops, "periodic", 10 * RELATIVE)
    counters = app.counters()
    assert counters["timeouts"] == 0 and counters["restarts"] == 1
    assert counters["predicted"] == 0 and counters["late_samples"] == 0

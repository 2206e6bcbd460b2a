"""Which sample an estimate set answers (:class:`AnswerBook`), by its 4-bit counter.

A realtime firmware whose task the host held up answers a run of samples after the bus has
gone on by more than the 7 samples the counter tells apart from the latest one on the bus;
in sequence those answers still belong to the samples after the last answered one. The
cases of the realtime runs that a rule of the latest sample on the bus misplaced by 16 on a
loaded host (a first answer 8 behind, a burst of the plant node 77 ahead) are here too.
"""

from __future__ import annotations

from tflm_codegen.firmware_sim.hil.answers import AnswerBook

FRAMES = frozenset({"EstimateA", "EstimateB"})


def _answer(book: AnswerBook[str], counter: int, kind: str = "update") -> int | None:
    book.add("EstimateA", counter, kind, 0.0)
    done = book.add("EstimateB", counter, kind, 0.0)
    assert done is not None
    return done.sample


def _realtime() -> AnswerBook[str]:
    return AnswerBook(FRAMES, in_sequence=True, restarted=lambda parts: "restart" in parts)


def test_answers_far_behind_the_bus_belong_to_the_samples_in_sequence() -> None:
    book = _realtime()
    for k in range(20):
        book.on_sensor(k, k % 16)
        assert _answer(book, k % 16) == k
    for k in range(20, 45):                 # the task held up: 25 samples on the bus ...
        book.on_sensor(k, k % 16)
    answered = [_answer(book, k % 16) for k in range(20, 45)]   # ... then all answered
    assert answered == list(range(20, 45))
    by_bus = AnswerBook(FRAMES)             # by the bus alone, 20 would be 52 (8 ahead)
    by_bus.on_sensor(44, 44 % 16)
    assert _answer(by_bus, 20 % 16) == 52


def test_a_restart_and_an_answer_out_of_sequence_are_placed_by_the_bus() -> None:
    book = _realtime()
    for k in range(10):
        book.on_sensor(k, k % 16)
        _answer(book, k % 16)
    for k in range(10, 40):                 # silent firmware, then it restarts at 39 ...
        book.on_sensor(k, k % 16)
    assert _answer(book, 39 % 16, "restart") == 39
    assert _answer(book, 40 % 16, "predict") == 40            # ... and goes on from there
    book = _realtime()
    for k in range(10):
        book.on_sensor(k, k % 16)
        _answer(book, k % 16)
    for k in range(10, 27):                 # restart at 26 = 10 + 16: the counter of 10
        book.on_sensor(k, k % 16)
    assert _answer(book, 26 % 16, "restart") == 26
    for k in range(27, 39):                 # held up after a timeout: it restarts at 27 ...
        book.on_sensor(k, k % 16)
    assert _answer(book, 27 % 16, "restart") == 27            # ... 11 behind the bus
    assert _answer(book, 28 % 16) == 28
    book = _realtime()
    for k in range(5):
        book.on_sensor(k, k % 16)
        _answer(book, k % 16)
    for k in range(5, 95):                  # the firmware killed: silence on its side ...
        book.on_sensor(k, k % 16)
    book.on_firmware_start()                # ... started again (its INIT status) at 94
    for k in range(95, 100):
        book.on_sensor(k, k % 16)
    assert _answer(book, 5 % 16) == 101     # in sequence (5) would be 96 behind the bus;
    assert _answer(book, 6 % 16) == 102     # from 7 before 94 with its counter: 101


def test_the_first_answer_is_the_oldest_sample_with_its_counter() -> None:
    book = _realtime()
    book.on_firmware_start()                # INIT before any answer: nothing to start over
    for k in range(9):                      # the firmware started late: 9 samples sent ...
        book.on_sensor(k, (k + 5) % 16)     # (the sensor counter of sample 0 is 5)
    assert _answer(book, 5) == 0            # ... before its first answer, of sample 0
    assert _answer(book, 6) == 1
    by_bus = AnswerBook(FRAMES)             # 8 behind is 8 ahead by the bus alone
    for k in range(9):
        by_bus.on_sensor(k, (k + 5) % 16)
    assert _answer(by_bus, 5) == 16


def test_a_burst_of_the_plant_node_far_ahead_keeps_the_sequence() -> None:
    book = _realtime()
    for k in range(1433):
        book.on_sensor(k, k % 16)
        assert _answer(book, k % 16) == k
    for k in range(1433, 1511):             # the plant node catches up: 77 ahead at once
        book.on_sensor(k, k % 16)
    assert [_answer(book, k % 16) for k in range(1433, 1511)] == list(range(1433, 1511))


def test_sets_lost_on_the_way_skip_to_the_next_sample_with_the_counter() -> None:
    book = _realtime()
    for k in range(30):
        book.on_sensor(k, k % 16)
    for k in range(10):
        _answer(book, k % 16)
    assert _answer(book, 13 % 16) == 13     # the sets of 10, 11, 12 lost
    assert _answer(book, 14 % 16) == 14

"""The ``inproc`` lane: the generated CAN application in this process, on python-can ``virtual``.

The same C as the firmware (``<name>_app.c`` with the observer and the cantools codecs) is
built as a host shared library and driven through ctypes
(:class:`tflm_codegen.firmware_sim.toolchain.can_app.CanApp`). :class:`AppPort` is the port: a
python-can :class:`can.Listener` on its own ``virtual`` bus that hands every received frame to
``<name>_app_rx`` and then ``<name>_app_process`` and puts every frame the application sends
(its ``port_send``, captured by the library's port and drained after each call) on that bus.
:class:`InprocFirmware` has the start/stop/kill interface of
:class:`tflm_codegen.firmware_sim.toolchain.firmware.FirmwareProcess`, so a harness does not care
which it drives.

Clock (the ``now_us`` the application gets):

* ``event`` mode (lockstep): the timestamp of the received frame, never going backwards.
  The plant node stamps its frames with the sample time t_k, so an inproc lockstep run is
  deterministic (timeouts and the 10 ms status frame follow the simulated time, not the
  host's load). The application's own status/timeout supervision runs in the
  ``process`` call after each frame. No
  thread: :meth:`InprocFirmware.pump` handles the waiting frames, called by the lane after
  every frame the plant side sends.
* ``periodic`` mode (realtime): the wall clock (``time.time``, the clock of the frame
  timestamps in the bus log); ``<name>_app_rx`` gets each frame's bus timestamp, as the
  SocketCAN port gets the kernel's; a ticker thread calls
  ``<name>_app_process`` every sample time on absolute deadlines, like the SocketCAN port.

For fast tests and tuning only; it never replaces the vcan lane (kernel SocketCAN, the port
built by the Makefile fragment, a separate process).
"""

from __future__ import annotations

import signal
import threading
import time
from pathlib import Path

import can

from tflm_codegen.firmware_sim.toolchain.can_app import STATES, CanApp
from tflm_codegen.firmware_sim.toolchain.firmware import FirmwareError, FirmwareResult
from tflm_codegen.firmware_sim.toolchain.scheduling import SCHEDULINGS, Scheduling

__all__ = ["AppPort", "InprocFirmware"]



class AppPort(can.Listener):
    """python-can Listener delivering frames to the application; its sends go on ``bus``.

    Parameters
    ----------
    app : CanApp
        The initialized application.
    bus : can.BusABC
        The firmware's own bus (``virtual``, ``preserve_timestamps=True``).
    clock : callable or None
        ``clock() -> float`` in s (wall clock, periodic mode); None: the received frames'
        timestamps (event mode).
    """

    def __init__(self, app: CanApp, bus: can.BusABC, clock=None) -> None:
        self.app = app
        self.bus = bus
        self.lock = threading.Lock()
        self._clock = clock
        self._now = 0.0

    def now(self, msg: can.Message | None = None) -> float:
        """Current application time in s (frame time, monotonic; or the wall clock)."""
        if self._clock is not None:
            self._now = self._clock()
        elif msg is not None and msg.timestamp > self._now:
            self._now = msg.timestamp
        return self._now

    def on_message_received(self, msg: can.Message) -> None:
        if msg.is_error_frame or msg.is_remote_frame:
            return
        with self.lock:
            now = self.now(msg)
            self.app.receive(msg, round(self.reception(msg, now) * 1e6))
            self.app.process(round(now * 1e6))
            self._transmit(now)

    def reception(self, msg: can.Message, now: float) -> float:
        """When ``msg`` came, s: its bus timestamp (on the wall clock, periodic mode), never
        after ``now``; a frame that waited while this thread was held up keeps its time, as
        the SocketCAN port's kernel stamps do."""
        if self._clock is None or msg.timestamp <= 0.0:
            return now
        return min(msg.timestamp, now)

    def tick(self) -> None:
        """``<name>_app_process`` at the current time (the port's timer)."""
        with self.lock:
            now = self.now()
            self.app.process(round(now * 1e6))
            self._transmit(now)

    def _transmit(self, now: float) -> None:
        for frame in self.app.sent():
            frame.timestamp = now
            self.bus.send(frame)


class InprocFirmware:
    """The application as a "firmware" on a python-can virtual channel.

    Parameters
    ----------
    library : Path
        From :func:`tflm_codegen.firmware_sim.toolchain.can_app.build_app_library`.
    out : Path
        The generated folder it was built from.
    channel : str
        Virtual channel name (shared with the plant's bus).
    mode : Scheduling
        ``event`` or ``periodic``.
    sample_time : float
        Tick period of the periodic mode, s.
    """

    def __init__(self, library: Path, out: Path, channel: str, mode: Scheduling = "event",
                 sample_time: float = 1e-3) -> None:
        if mode not in SCHEDULINGS:
            raise ValueError(f"mode: {mode!r} is not a mode; event or periodic is allowed")
        self.app = CanApp(library, out)
        self.channel = channel
        self.mode = mode
        self.sample_time = sample_time
        self._bus: can.BusABC | None = None
        self._notifier: can.Notifier | None = None
        self._port: AppPort | None = None
        self._ticker: threading.Thread | None = None
        self._stop = threading.Event()

    @property
    def running(self) -> bool:
        return self._bus is not None

    def start(self) -> InprocFirmware:
        """Power on: ``<name>_app_init`` with the slider at 0 m, then receive (and tick)."""
        if self.running:
            raise FirmwareError("inproc firmware is already running")
        self.app.init(self.mode, 0.0)
        self._bus = can.Bus(interface="virtual", channel=self.channel,
                            preserve_timestamps=True)
        clock = time.time if self.mode == "periodic" else None
        self._port = AppPort(self.app, self._bus, clock)
        self._stop.clear()
        if self.mode == "periodic":
            self._notifier = can.Notifier(self._bus, [self._port], timeout=0.05)
            self._ticker = threading.Thread(target=self._tick_loop, name="inproc-tick",
                                            daemon=True)
            self._ticker.start()
        return self

    def pump(self) -> int:
        """Event mode: handle every frame waiting on the firmware's bus now; returns how many.

        :func:`tflm_codegen.firmware_sim.hil.lanes.open_lane` calls it after each frame the plant
        side sends, so the answer is on the bus when ``send`` returns. A stopped firmware handles
        nothing (its frames are lost, as on a powered-off node).
        """
        bus, port = self._bus, self._port
        if bus is None or port is None or self._notifier is not None:
            return 0
        handled = 0
        while (msg := bus.recv(0.0)) is not None:
            port.on_message_received(msg)
            handled += 1
        return handled

    def stop(self, signum: int = signal.SIGTERM, timeout: float = 10.0) -> FirmwareResult:
        """Stop receiving and ticking; the summary line is the SocketCAN port's."""
        del signum
        if self._bus is None:
            raise FirmwareError("inproc firmware is not running")
        self._halt(timeout)
        counters = self.app.counters()
        return FirmwareResult(0, f"stopped: {counters['steps']} steps ({counters['predicted']} "
                                 f"predicted), {counters['late_samples']} late, "
                                 f"{counters['restarts']} restarts, state "
                                 f"{STATES.index(str(counters['state']))}\n")

    def kill(self) -> FirmwareResult:
        """Power loss: stop at once; the application state is lost (next start re-inits)."""
        if self._bus is None:
            raise FirmwareError("inproc firmware is not running")
        self._halt(1.0)
        return FirmwareResult(-signal.SIGKILL, "")

    def __enter__(self) -> InprocFirmware:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        if self.running:
            self.stop()

    def _halt(self, timeout: float) -> None:
        self._stop.set()
        if self._ticker is not None:
            self._ticker.join(timeout)
            self._ticker = None
        assert self._bus is not None
        if self._notifier is not None:
            self._notifier.stop(timeout)
        self._bus.shutdown()
        self._bus = self._notifier = self._port = None

    def _tick_loop(self) -> None:
        port, period = self._port, self.sample_time
        assert port is not None
        port.tick()                     # starts the application's sample grid with the timer
        deadline = time.monotonic() + period
        while not self._stop.is_set():
            delay = deadline - time.monotonic()
            if delay > 0:
                self._stop.wait(delay)
                continue
            port.tick()
            deadline += period
            if time.monotonic() - deadline > 10 * period:
                deadline = time.monotonic() + period

"""The ``can:`` section: identifiers, E2E data IDs, signal ranges, timeouts, fault bounds.

Validated into a :class:`~tflm_codegen.can.settings.CanConfig` whose frame layout
(:func:`tflm_codegen.can.layout.frame_layout`) is known to succeed, with distinct
identifiers and data IDs. Its keys, defaults and ranges are the schema's
(:mod:`tflm_codegen.can.settings`' field settings); this module adds what depends on other
sections (the cycle defaults of the sample time, the frame layout of the points) and on
other keys (the force in the sensor frame, a signal's bits).
"""

from __future__ import annotations

import math

from tflm_codegen.can.e2e import data_id_list
from tflm_codegen.can.layout import FrameLayout, frame_layout
from tflm_codegen.can.settings import (
    DEFAULT_FRAMES,
    FRAME_ROLES,
    MAX_11BIT_ID,
    MAX_29BIT_ID,
    MAX_SIGNAL_BITS,
    SEPARATE_FORCE_DATA_ID,
    CanConfig,
    FaultConfig,
    FrameConfig,
    SignalRange,
    default_signals,
)
from tflm_codegen.config.section import Section
from tflm_codegen.errors import ConfigError
from tflm_codegen.schema import key_path

__all__ = ["TIMEOUT_SAMPLES", "default_cycles_ms", "parse_can"]

TIMEOUT_SAMPLES = 10
"""Default ``can.timeout_ms``: this many samples (an input missing for 10 samples is stale)."""

_FRAMES = key_path(CanConfig, "frames")
_ID, _EXTENDED, _DATA_ID = (key_path(FrameConfig, name) for name in ("id", "extended", "data_id"))
_MIN, _MAX = key_path(SignalRange, "minimum"), key_path(SignalRange, "maximum")
"""The YAML keys the messages name (:mod:`tflm_codegen.schema`)."""


def parse_can(sec: Section, points: tuple[float, ...], sample_time: float) -> CanConfig:
    """Validate the ``can:`` section (``sec``, a section of :class:`CanConfig`).

    Parameters
    ----------
    sec : section
        The ``can`` mapping.
    points : tuple of float
        ``observer.points`` in m (their number sets the estimate frames).
    sample_time : float
        ``observer.sample_time`` in s (cycle time of inputs and estimates).

    Returns
    -------
    CanConfig
        Whose :func:`frame_layout` is known to succeed.

    Raises
    ------
    ConfigError
        For a bad value, overlapping identifiers or data IDs, a signal that does not fit
        its frame, or a resolution that cannot cover its range.
    """
    fd = sec.value("fd")
    default_timeout, default_status = default_cycles_ms(sample_time)
    timeout_ms = sec.value("timeout_ms", default_timeout)
    if timeout_ms < sample_time * 1000.0:
        raise ConfigError(sec.path("timeout_ms"), f"{timeout_ms} ms is shorter than one sample",
                          f"at least observer.sample_time = {sample_time * 1000.0:g} ms "
                          "is allowed")
    config = CanConfig(
        fd=fd,
        timeout_ms=timeout_ms,
        max_counter_delta=sec.value("max_counter_delta"),
        status_cycle_ms=sec.value("status_cycle_ms", default_status),
        frames=_parse_frames(sec.part("frames")),
        signals=_parse_signals(sec.part("signals")),
        fault=_parse_fault(sec.part("fault")),
    )
    layout = frame_layout(config, points, sample_time, prefix=sec.path(""))
    _check_fits(layout, sec.path(""))
    _check_unique(layout, sec.path(""))
    return config


def _check_fits(layout: tuple[FrameLayout, ...], prefix: str) -> None:
    """The consecutive identifiers and data IDs of a role's frames (Estimate1, Estimate2
    …: ``id + k``, ``data_id + k``) fit their fields."""
    for frame in layout:
        top = MAX_29BIT_ID if frame.extended else MAX_11BIT_ID
        for value, key, limit, what in ((frame.frame_id, _ID, top, "identifier"),
                                        (frame.data_id, _DATA_ID, 0xFFFF, "E2E data ID")):
            if value > limit:
                count = sum(other.role == frame.role for other in layout)
                raise ConfigError(f"{prefix}{_FRAMES}.{frame.role}.{key}", f"{frame.name} gets "
                                  f"0x{value:X}, past the largest {what} 0x{limit:X}",
                                  f"{key} <= 0x{limit - count + 1:X} (room for the role's "
                                  f"{count} consecutive frames) is allowed")


def default_cycles_ms(sample_time: float) -> tuple[int, int]:
    """Defaults of ``can.timeout_ms`` and ``can.status_cycle_ms`` for ``sample_time`` (s).

    They follow the sample time, so a slow observer needs no ``can:`` section: the timeout
    is :data:`TIMEOUT_SAMPLES` samples, the status period 10 ms but at least one sample
    (the application sends it from its per-sample calls), both rounded up to whole ms. At
    T = 1 ms both are 10 ms (:class:`~tflm_codegen.can.settings.CanConfig`'s defaults).
    """
    sample_ms = sample_time * 1000.0
    timeout = max(1, math.ceil(TIMEOUT_SAMPLES * sample_ms - 1e-9))
    status = max(CanConfig.status_cycle_ms, math.ceil(sample_ms - 1e-9))
    return timeout, status


def _parse_frames(sec: Section) -> dict[str, FrameConfig]:
    """``can.frames`` (the mapping of the named field :attr:`CanConfig.frames`): each frame's
    keys default to :data:`DEFAULT_FRAMES`' values; the force to the sensor frame's, and a
    force frame of its own to the data ID :data:`SEPARATE_FORCE_DATA_ID`."""
    frames = {}
    for role in (r for r in FRAME_ROLES if r != "force"):       # the force after the sensor
        frames[role] = _parse_frame(sec.entry(role), DEFAULT_FRAMES[role])
    force_sec = sec.entry("force")
    sensor = frames["sensor"]
    if force_sec.value("id", sensor.id) == sensor.id:
        for key in (_EXTENDED, _DATA_ID):
            if force_sec.has(key):
                raise ConfigError(force_sec.path(key), "is given for a force sharing the "
                                  "sensor frame", f"omitting it (the frame's {key} is "
                                  f"{sec.path('sensor')}.{key}) is allowed")
        frames["force"] = sensor
    else:
        frames["force"] = _parse_frame(force_sec, FrameConfig(sensor.id, False,
                                                              SEPARATE_FORCE_DATA_ID))
    return {role: frames[role] for role in FRAME_ROLES}


def _parse_frame(sec: Section, default: FrameConfig) -> FrameConfig:
    """A frame of ``can.frames`` whose keys default to ``default``'s values."""
    extended = sec.value("extended", default.extended)
    frame_id = sec.value("id", default.id)
    if not extended and frame_id > MAX_11BIT_ID:
        raise ConfigError(sec.path(_ID), f"0x{frame_id:X} does not fit an 11-bit identifier",
                          "0..0x7FF is allowed (or extended: true for 0..0x1FFFFFFF)")
    data_id = sec.value("data_id", default.data_id)
    return FrameConfig(id=frame_id, extended=extended, data_id=data_id)


def _parse_signals(sec: Section) -> dict[str, SignalRange]:
    """``can.signals`` (the mapping of the named field :attr:`CanConfig.signals`): each
    signal's keys default to :func:`default_signals`' values."""
    signals = {}
    for key, d in default_signals().items():
        sub = sec.entry(key)
        lo = sub.value("minimum", d.minimum)
        hi = sub.value("maximum", d.maximum)
        if hi <= lo:
            raise ConfigError(sub.path(_MAX), f"{hi:g} is not above {_MIN} = {lo:g}",
                              f"{_MAX} > {_MIN} is allowed")
        resolution = sub.value("resolution", d.resolution)
        signal = SignalRange(lo, hi, resolution)
        if signal.bits > MAX_SIGNAL_BITS:
            finest = max(abs(lo), abs(hi)) / ((1 << (MAX_SIGNAL_BITS - 1)) - 1)
            raise ConfigError(sub.path("resolution"), f"{resolution:g} needs {signal.bits} bits "
                              f"to cover [{lo:g}, {hi:g}]", f"a resolution >= {finest:.6g} "
                              f"(at most {MAX_SIGNAL_BITS} bits) is allowed")
        if resolution > hi - lo:
            raise ConfigError(sub.path("resolution"), f"{resolution:g} is coarser than the "
                              f"range [{lo:g}, {hi:g}]", f"a resolution <= {hi - lo:g} is allowed")
        signals[key] = signal
    return signals


def _parse_fault(sec: Section) -> FaultConfig:
    """``can.fault`` (a section of :class:`FaultConfig`; the innovation thresholds are
    float32 constants of the firmware: at most FLOAT32_MAX)."""
    return FaultConfig(innovation_slider_position=sec.value("innovation_slider_position"),
                       innovation_tip_deflection=sec.value("innovation_tip_deflection"),
                       samples=sec.value("samples"))


def _check_unique(layout: tuple[FrameLayout, ...], prefix: str) -> None:
    """Distinct identifiers (11- and 29-bit alike: tools key frames by number), data IDs and
    profile 2 DataIDLists (:func:`~tflm_codegen.can.e2e.data_id_list` maps the 65,536 data
    IDs onto 256 lists, each two of them different at every counter value)."""
    ids: dict[int, str] = {}
    data_ids: dict[int, str] = {}
    lists: dict[tuple[int, ...], FrameLayout] = {}
    for frame in layout:
        role_path = f"{prefix}{_FRAMES}.{frame.role}"
        for table, value, key, what in ((ids, frame.frame_id, _ID, "identifier"),
                                        (data_ids, frame.data_id, _DATA_ID, "E2E data ID")):
            if value in table:
                raise ConfigError(f"{role_path}.{key}", f"0x{value:X} ({frame.name}) is already "
                                  f"the {what} of {table[value]}", f"a distinct {what} "
                                  "for every frame is allowed")
            table[value] = frame.name
        other = lists.setdefault(data_id_list(frame.data_id), frame)
        if other is not frame:
            raise ConfigError(f"{role_path}.{_DATA_ID}", f"0x{frame.data_id:X} ({frame.name}) "
                              f"gives the same E2E DataIDList as 0x{other.data_id:X} "
                              f"({other.name})", "a data ID whose DataIDList "
                              "(tflm_codegen.can.e2e.data_id_list) is that of no other frame "
                              "is allowed")

"""The motions of a scenario: ``scenario.move`` and each entry of ``tuning.scenarios.moves``.

Three kinds, chosen by the key ``kind`` (default ``point_to_point``, so a mapping without it
is the trapezoid move it always was):

* ``point_to_point`` (:class:`MoveConfig`): ``{distance, velocity, acceleration}``, a
  trapezoid, or with ``jerk`` a jerk-limited S-curve; ``legs`` > 1 goes back and forth
  (leg 2 returns to the start) with ``dwell`` s at rest between legs;
* ``scan`` (:class:`ScanConfig`): ``{amplitude, start_frequency, end_frequency}``, a
  logarithmic chirp of the slider reference about the start position over the scenario;
* ``tap`` (:class:`TapConfig`): ``{impulse, time, width}``, the slider held at its start
  while a hammer blow the observer's model does not know hits the tip.

The profiles themselves are :mod:`tflm_codegen.sim.motion`'s.
"""

from __future__ import annotations

from dataclasses import MISSING, dataclass, fields
from typing import Any, ClassVar, Literal, get_args

from tflm_codegen.config.section import Section
from tflm_codegen.errors import ConfigError
from tflm_codegen.schema import Setting, keys, setting

__all__ = ["KIND", "MAX_LEGS", "MOTIONS", "MOTION_KINDS", "Motion", "MotionKind", "MoveConfig",
           "ScanConfig", "TapConfig", "motion_values", "parse_motion"]

MotionKind = Literal["point_to_point", "scan", "tap"]
"""The kinds of motion, the value of the key ``kind``."""
MOTION_KINDS: tuple[MotionKind, ...] = get_args(MotionKind)
KIND = Setting("choice", "the kind of motion", key="kind", choices=MOTION_KINDS,
               what="a motion kind")
"""The key that chooses the kind of a motion's mapping (default ``point_to_point``)."""
MAX_LEGS = 1000


@dataclass(frozen=True)
class MoveConfig:
    """A point-to-point move: ``distance`` m (signed), peak ``velocity`` m/s and
    ``acceleration`` m/s² (both > 0).

    Without ``jerk`` a trapezoid (triangular when the distance is too short to reach the
    velocity); with it (m/s³, > 0) a jerk-limited S-curve whose acceleration ramps at
    ±``jerk``. ``legs`` >= 1 legs of the move alternate in direction (2: there and back to
    the start), with ``dwell`` s (>= 0) at rest between two legs.
    """

    distance: float = setting("number", "distance of the move (signed, not 0)", "m")
    velocity: float = setting("number", "peak velocity", "m/s", minimum=0.0, strict=True)
    acceleration: float = setting("number", "peak acceleration", "m/s^2", minimum=0.0,
                                  strict=True)
    jerk: float | None = setting("number", "jerk of an S-curve (none: a trapezoid)", "m/s^3",
                                 default=None, minimum=0.0, strict=True)
    legs: int = setting("integer", "legs, alternating in direction", default=1, minimum=1,
                        maximum=MAX_LEGS)
    dwell: float = setting("number", "rest between two legs", "s", default=0.0, minimum=0.0)
    kind: ClassVar[MotionKind] = "point_to_point"

    def label(self) -> str:
        """Short description, e.g. ``move 0.5 m at 1 m/s, 30 m/s2, j 2000, x2 legs``."""
        text = f"move {self.distance:g} m at {self.velocity:g} m/s, {self.acceleration:g} m/s2"
        if self.jerk is not None:
            text += f", j {self.jerk:g}"
        if self.legs > 1:
            text += f", x{self.legs} legs"
        if self.dwell:
            text += f", dwell {self.dwell:g} s"
        return text


@dataclass(frozen=True)
class ScanConfig:
    """A logarithmic chirp of the slider reference about its start position.

    ``amplitude`` m (> 0); the frequency sweeps exponentially from ``start_frequency`` Hz
    (> 0) at t = 0 to ``end_frequency`` Hz (above the start, below the Nyquist frequency of
    ``observer.sample_time``) at t = ``scenario.duration``, faded in smoothly from 0.
    """

    amplitude: float = setting("number", "amplitude of the chirp", "m", minimum=0.0,
                               strict=True)
    start_frequency: float = setting("number", "frequency at t = 0", "Hz", minimum=0.0,
                                     strict=True)
    end_frequency: float = setting("number", "frequency at t = scenario.duration", "Hz",
                                   minimum=0.0, strict=True)
    kind: ClassVar[MotionKind] = "scan"

    def label(self) -> str:
        """Short description, e.g. ``scan 1 mm 0.5-30 Hz``."""
        return (f"scan {self.amplitude * 1e3:g} mm {self.start_frequency:g}-"
                f"{self.end_frequency:g} Hz")


@dataclass(frozen=True)
class TapConfig:
    """A hammer blow on the tip while the slider reference holds its start position.

    A rectangular force pulse ``impulse`` / ``width`` N (``impulse`` in N s, signed, along
    the guide like the slider force) on the payload during [``time``, ``time`` +
    ``width``) s, inside the scenario; the observer's model does not know it.
    """

    impulse: float = setting("number", "impulse of the blow (signed, not 0)", "N s")
    time: float = setting("number", "start of the blow", "s")
    width: float = setting("number", "length of the blow", "s", default=0.002, minimum=0.0,
                           strict=True)
    kind: ClassVar[MotionKind] = "tap"

    def label(self) -> str:
        """Short description, e.g. ``tap 0.01 N s at 0.8 s`` (and the width when not 2 ms)."""
        text = f"tap {self.impulse:g} N s at {self.time:g} s"
        if self.width != TapConfig.width:
            text += f", {self.width * 1e3:g} ms"
        return text


Motion = MoveConfig | ScanConfig | TapConfig
MOTIONS: tuple[type, ...] = (MoveConfig, ScanConfig, TapConfig)
"""The dataclasses of the kinds, in the order of :data:`MOTION_KINDS`."""


def parse_motion(raw: Any, path: str, duration: float, sample_time: float) -> Motion:
    """The motion of the mapping ``raw`` at key path ``path``.

    ``duration`` (``scenario.duration``, s) bounds a tap's time; ``sample_time``
    (``observer.sample_time``, s) a scan's end frequency (below 1 / (2 T)).
    """
    present = set(raw) if isinstance(raw, dict) else set()
    kind = Section(raw, path, present).read(KIND, str(KIND.key), MoveConfig.kind)
    motion = MOTIONS[MOTION_KINDS.index(kind)]
    sec = Section(raw, path, keys(motion) | {str(KIND.key)}, motion)
    if kind == "scan":
        return _parse_scan(sec, sample_time)
    if kind == "tap":
        return _parse_tap(sec, duration)
    distance = sec.value("distance")
    if distance == 0.0:
        raise ConfigError(sec.path("distance"), "is 0", "a non-zero distance in m is allowed")
    return MoveConfig(distance=distance, velocity=sec.value("velocity"),
                      acceleration=sec.value("acceleration"),
                      jerk=sec.value("jerk") if sec.has("jerk") else None,
                      legs=sec.value("legs"), dwell=sec.value("dwell"))


def _parse_scan(sec: Section, sample_time: float) -> ScanConfig:
    start = sec.value("start_frequency")
    end = sec.value("end_frequency")
    nyquist = 0.5 / sample_time
    if not start < end < nyquist:
        raise ConfigError(sec.path("end_frequency"), f"{end:g} Hz is out of range",
                          f"start_frequency = {start:g} Hz < end_frequency < {nyquist:g} Hz "
                          "(the Nyquist frequency of observer.sample_time) is allowed")
    return ScanConfig(amplitude=sec.value("amplitude"), start_frequency=start,
                      end_frequency=end)


def _parse_tap(sec: Section, duration: float) -> TapConfig:
    impulse = sec.value("impulse")
    if impulse == 0.0:
        raise ConfigError(sec.path("impulse"), "is 0", "a non-zero impulse in N s is allowed")
    width = sec.value("width", maximum=duration)
    time = sec.value("time")
    if not 0.0 <= time <= duration - width:
        raise ConfigError(sec.path("time"), f"{time:g} s is not within the scenario",
                          f"0 <= time <= scenario.duration - width = {duration - width:g} s "
                          "is allowed")
    return TapConfig(impulse=impulse, time=time, width=width)


def motion_values(motion: Motion) -> dict[str, Any]:
    """The motion as its YAML mapping, the canonical form of the config hash.

    Keys at their defaults are left out and a point-to-point move has no ``kind``, so the
    hash of a config whose moves use none of the newer keys is what it was before them;
    the other kinds name their ``kind``.
    """
    values: dict[str, Any] = {} if isinstance(motion, MoveConfig) else {
        str(KIND.key): motion.kind}
    for f in fields(motion):
        value = getattr(motion, f.name)
        if f.default is MISSING or value != f.default:
            values[f.name] = value
    return values

"""The ``pil:`` section: the target the processor-in-the-loop profile is judged against.

``tflm-codegen hil CONFIG --lane pil`` runs the Cortex-M4F image on the emulated board and
counts its instructions exactly; these keys turn the counts into a CPU load of the real
drive controller. They say nothing about the observer, so they are not part of the
config hash (as ``tuning``).
"""

from __future__ import annotations

from dataclasses import dataclass

from tflm_codegen.config.section import Section
from tflm_codegen.schema import setting

__all__ = ["PilConfig", "parse_pil"]


@dataclass(frozen=True)
class PilConfig:
    """Core clock and load limit of the processor-in-the-loop profile.

    Attributes
    ----------
    cpu_hz : float
        Core clock of the target, Hz (default 168 MHz, an STM32F4-class Cortex-M4F). The
        load assumes one cycle per instruction: a lower bound.
    load_warning : float
        Share of the sample time (0..1] above which the run warns about the worst-case
        load (default 0.5: half the sample time left for the rest of the drive firmware).
    """

    cpu_hz: float = setting("number", "core clock of the target", "Hz", default=168e6,
                            minimum=0.0, strict=True)
    load_warning: float = setting("number", "share of the sample time above which the "
                                  "worst-case load warns", default=0.5, minimum=0.0,
                                  strict=True, maximum=1.0)


def parse_pil(sec: Section) -> PilConfig:
    """Validate ``pil:`` (a section of :class:`PilConfig`)."""
    load = sec.value("load_warning")
    return PilConfig(cpu_hz=sec.value("cpu_hz"), load_warning=load)

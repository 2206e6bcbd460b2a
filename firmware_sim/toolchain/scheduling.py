"""The scheduling modes of the generated CAN application, apart from the code that runs it.

``event``: the application steps the observer on each sensor frame; ``periodic``: on its own
timer, one step per ``observer.sample_time`` (``<name>_app_init``'s mode argument). Standard
library only, so that a command can check an option against :data:`SCHEDULINGS` before it
imports the harness.
"""

from __future__ import annotations

from typing import Literal, get_args

__all__ = ["SCHEDULINGS", "Scheduling"]

Scheduling = Literal["event", "periodic"]
"""A scheduling mode of the application (module doc)."""

SCHEDULINGS: tuple[Scheduling, ...] = get_args(Scheduling)
"""Every :data:`Scheduling`, ``event`` first."""

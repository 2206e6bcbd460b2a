"""What the subcommands share: option parsers with one-line errors.

The parsers raise :class:`~tflm_codegen.errors.ConfigError` on the option's name, so a bad
value ends as ``error: --steps: 'x' is not an integer; a positive integer is allowed``.
The progress display of the long-running commands is :mod:`.progress`.
"""

from __future__ import annotations

import argparse
import math
import os
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TypeVar

from tflm_codegen.errors import ConfigError
from tflm_codegen.sim.executor import Executor, open_executor

__all__ = ["add_executor_options", "check_yaml_output", "choice_option",
           "executor_option", "integer_option", "number_option"]

_Choice = TypeVar("_Choice", bound=str)


def add_executor_options(parser: argparse.ArgumentParser) -> None:
    """``--workers W`` and ``--scheduler ADDRESS`` of the commands that run scenario sets."""
    parser.add_argument("--workers", default=None,
                        help="local Dask workers (default one per CPU; 1: no Dask)")
    parser.add_argument("--scheduler", default=None,
                        help="address of a running Dask scheduler (tcp://host:8786)")


def executor_option(args: argparse.Namespace,
                    stage: Callable[[str], None] | None = None) -> Executor:
    """The executor of :func:`add_executor_options` (close it when done); ``stage(text)``
    announces a local cluster before it starts (a few seconds)."""
    workers = integer_option("--workers", args.workers, (1, 256)) \
        if args.workers is not None else None
    if stage is not None and args.scheduler is None and workers != 1:
        stage(f"starting {workers or os.cpu_count() or 1} local Dask workers")
    try:
        return open_executor(args.scheduler, workers)
    except (OSError, ValueError) as exc:        # no scheduler there, or no address at all
        if args.scheduler is None:
            raise
        raise ConfigError("--scheduler", f"{args.scheduler}: no Dask scheduler answered "
                          f"({exc})", "the address of a running scheduler "
                          "(tcp://host:8786) is allowed") from None


def choice_option(option: str, value: str, allowed: Sequence[_Choice]) -> _Choice:
    """``value`` if it is one of ``allowed`` (typed as its members, e.g. a ``Literal``), else
    a :class:`ConfigError` on ``option``."""
    if value not in allowed:
        raise ConfigError(option, f"{value!r} is not allowed", f"one of {', '.join(allowed)} "
                          "is allowed")
    return allowed[allowed.index(value)]


def integer_option(option: str, text: str, bounds: tuple[int, int] | None = None) -> int:
    """The integer ``text`` of ``option``: within ``bounds`` (inclusive), or positive.

    Raises
    ------
    ConfigError
        ``text`` is not an integer or out of range, e.g. ``--runs: 0 is out of range; an
        integer 1..100 is allowed`` (``bounds=(1, 100)``) or ``--steps: 0 is not positive;
        a positive integer is allowed`` (no ``bounds``).
    """
    allowed = ("a positive integer is allowed" if bounds is None
               else f"an integer {bounds[0]}..{bounds[1]} is allowed")
    try:
        value = int(text)
    except ValueError:
        raise ConfigError(option, f"{text!r} is not an integer", allowed) from None
    if bounds is None and value < 1:
        raise ConfigError(option, f"{value} is not positive", allowed)
    if bounds is not None and not bounds[0] <= value <= bounds[1]:
        raise ConfigError(option, f"{value} is out of range", allowed)
    return value


def number_option(option: str, text: str) -> float:
    """The finite number ``text`` of ``option`` (its range is the caller's to check).

    Raises
    ------
    ConfigError
        ``text`` is not a finite number, e.g. ``--loss: 'x' is not a number; a finite
        number is allowed``.
    """
    try:
        value = float(text)
    except ValueError:
        raise ConfigError(option, f"{text!r} is not a number", "a finite number is allowed"
                          ) from None
    if not math.isfinite(value):
        raise ConfigError(option, f"{text!r} is not finite", "a finite number is allowed")
    return value


def check_yaml_output(out: Path, config_path: Path) -> None:
    """Refuse an output config path ``-o`` that is a folder, does not end in .yaml/.yml, or
    is the input ``config_path`` itself (which stays as it is)."""
    if out.is_dir():
        raise ConfigError("-o", f"{out} is a folder", "a file path ending in .yaml is allowed")
    if out.suffix not in (".yaml", ".yml"):
        raise ConfigError("-o", f"{out} does not end in .yaml",
                          "a file path ending in .yaml or .yml is allowed")
    if out.exists() and config_path.exists() and out.samefile(config_path):
        raise ConfigError("-o", f"{out} is the input config",
                          "another file path (the input is kept as it is) is allowed")

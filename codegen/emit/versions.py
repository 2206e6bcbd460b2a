"""The releases of CasADi and cantools the emitter is tested with, checked before generating.

The emitter reads the C that CasADi generates with anchored patterns
(:mod:`tflm_codegen.emit.casadi_step`) and rewrites the codecs cantools generates
(:mod:`tflm_codegen.emit.can_codecs`); the golden files carry both versions. A release
outside :data:`SUPPORTED` may change that output, so generating with one stops at the start
with one line, unless :data:`OVERRIDE_ENV` is ``1`` (how CI tries the newest releases).
``pyproject.toml`` states the same ranges (a test keeps them equal) and ``constraints.txt``
pins the exact versions CI installs.
"""

from __future__ import annotations

import os
import re
from importlib.metadata import PackageNotFoundError, version

from tflm_codegen.errors import TflmError

__all__ = ["OVERRIDE_ENV", "SUPPORTED", "check_generator_versions", "requirement"]

SUPPORTED: dict[str, tuple[str, str]] = {"casadi": ("3.7", "3.9"), "cantools": ("44.2", "46")}
"""Distribution -> (lowest tested release, first untested one): ``low <= version < high``."""

OVERRIDE_ENV = "TFLM_CODEGEN_UNTESTED_GENERATORS"
"""Set to ``1`` to generate with a CasADi or cantools release outside :data:`SUPPORTED`."""


def requirement(distribution: str) -> str:
    """The requirement of ``distribution`` as pip writes it, e.g. ``casadi>=3.7,<3.9``."""
    low, high = SUPPORTED[distribution]
    return f"{distribution}>={low},<{high}"


def _release(text: str) -> tuple[int, ...]:
    """The leading numbers of a version: ``3.9.0rc1`` -> (3, 9, 0)."""
    match = re.match(r"\d+(\.\d+)*", text)
    return tuple(int(part) for part in match.group(0).split(".")) if match else ()


def check_generator_versions() -> None:
    """Refuse to generate with an untested CasADi or cantools (see the module docstring).

    Raises
    ------
    TflmError
        E.g. ``casadi 3.9.0: untested release (the emitter parses the C it generates);
        casadi>=3.7,<3.9 is allowed: pip install 'casadi>=3.7,<3.9', or
        TFLM_CODEGEN_UNTESTED_GENERATORS=1 to try it``.
    """
    if os.environ.get(OVERRIDE_ENV) == "1":
        return
    for distribution, (low, high) in SUPPORTED.items():
        wanted = requirement(distribution)
        try:
            installed = version(distribution)
        except PackageNotFoundError:
            raise TflmError(f"{distribution}: not installed; {wanted} is required (pip install "
                            f"'{wanted}')") from None
        if not _release(low) <= _release(installed) < _release(high):
            raise TflmError(f"{distribution} {installed}: untested release (the emitter parses "
                            f"the C it generates); {wanted} is allowed: pip install "
                            f"'{wanted}', or {OVERRIDE_ENV}=1 to try it")

"""C99 literals of the emitted code: every float constant as the exact float32 it denotes."""

from __future__ import annotations

from fractions import Fraction

import numpy as np

from tflm_codegen.can.settings import FLOAT32_MAX

__all__ = ["FLOAT32_MAX", "format_float32"]


def format_float32(value: float) -> str:
    """Shortest C float literal (``f`` suffix) denoting the float32 nearest to ``value``.

    Parameters
    ----------
    value : float
        A finite float64 of magnitude at most the largest float32.

    Returns
    -------
    str
        E.g. ``0.1f``, ``2.0f``, ``-3.77190664e-02f`` style text; a correctly rounding C
        compiler turns it into exactly ``numpy.float32(value)`` (round to nearest even).

    Raises
    ------
    ValueError
        If ``value`` is not finite or overflows float32.

    Examples
    --------
    >>> format_float32(0.1)
    '0.1f'
    >>> format_float32(-2.0)
    '-2.0f'
    """
    if not np.isfinite(value) or abs(value) > FLOAT32_MAX:
        raise ValueError(f"constant: expected a finite float32 value but found {value!r}")
    target = np.float32(value)
    for digits in range(1, 10):
        text = f"{float(target):.{digits}g}"
        if _rounds_to_float32(text, target):
            break
    else:  # 9 significant digits always identify a float32
        raise AssertionError(f"no 9-digit literal for {value!r}")
    if "." not in text and "e" not in text:
        text += ".0"
    return text + "f"


def _rounds_to_float32(text: str, target: np.float32) -> bool:
    """Whether the decimal ``text`` rounds to ``target`` under float32 round-to-nearest-even.

    Checked with exact rationals (no double rounding through float64): the decimal must
    lie strictly inside the rounding interval of ``target``, or on its edge if the
    significand of ``target`` is even.
    """
    exact = Fraction(text)
    centre = Fraction(float(target))
    with np.errstate(over="ignore"):
        below = Fraction(float(np.nextafter(target, np.float32(-np.inf))))
        above = np.nextafter(target, np.float32(np.inf))
    # Beyond the largest float32 the spacing continues (it is not a power of two).
    above = Fraction(float(above)) if np.isfinite(above) else 2 * centre - below
    low, high = (centre + below) / 2, (centre + above) / 2
    even = int(target.view(np.uint32)) % 2 == 0
    if low < exact < high:
        return True
    return even and exact in (low, high)

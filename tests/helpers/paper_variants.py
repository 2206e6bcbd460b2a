"""Variants of the shipped configs (``examples/paper_section4.yaml``, ``examples/
paper_table1.yaml``) for tests."""

from __future__ import annotations

from tflm_codegen.config.yaml_splice import without_key

__all__ = ["three_modes", "with_tip_bias"]

TIP_BIAS_DRIFT = 1.0e-3
"""σ_b of :func:`with_tip_bias`, m s^-1/2 (its slowest error mode: 1.7 1/s)."""


def three_modes(text: str) -> str:
    """The paper's example with 3 cantilever modes and 4 points (its K_p on mode 1 only).

    Raises
    ------
    AssertionError
        A rewrite no longer applies (the example changed).
    """
    original = text
    text = text.replace("modes: 1", "modes: 3").replace("points: [0.4, 0.5]",
                                                         "points: [0.1, 0.3, 0.5, 0.635]")
    text = text.replace("Q: [1.0e-2, 1.0e-6, 1.0, 1.0e-6]",
                        "Q: [1.0e-2, 1.0e-6, 1.0e-6, 1.0e-6, 1.0, 1.0e-6, 1.0e-6, 1.0e-6]")
    text = text.replace("K_p: [-2000.0, 2000.0, 2000.0, 2000.0]",
                        "K_p: [-2000.0, 2000.0, 0, 0, 2000.0, 2000.0, 0, 0]")
    if not (text.count("modes: 3") == 1 and "0, 0, 2000.0" in text and text != original):
        raise AssertionError("a rewrite of the paper's example no longer applies")
    return text


def with_tip_bias(text: str, tip_offset: float = 0.0) -> str:
    """``examples/paper_table1.yaml`` with the tip-sensor bias state (``model.tip_bias``,
    σ_b :data:`TIP_BIAS_DRIFT`), without its gain schedule, and its scenario's tip sensor
    offset by ``tip_offset`` m.

    Raises
    ------
    AssertionError
        A rewrite no longer applies (the example changed).
    """
    original = text
    text = without_key(text, "observer", "schedule")
    text = text.replace("  force_disturbance: true",
                        "  tip_bias: true\n  force_disturbance: true", 1)
    text = text.replace("    force_drift:",
                        f"    tip_bias_drift: {TIP_BIAS_DRIFT}\n    force_drift:", 1)
    text = text.replace("    seed: 0\n", f"    seed: 0\n    tip_offset: {tip_offset}\n", 1)
    if not (text.count("tip_bias") == 2 and "tip_offset" in text and text != original
            and "schedule:" not in text):
        raise AssertionError("a rewrite of the shipped example no longer applies")
    return text

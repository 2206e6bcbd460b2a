"""Variants of the paper's section 4 config (``examples/paper_section4.yaml``) for tests."""

from __future__ import annotations

__all__ = ["three_modes"]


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

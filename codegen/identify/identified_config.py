"""The config written by ``tflm-codegen identify``: the input config with the identified
plant values and a comment block stating the fit.

The values are spliced into the user's text (:mod:`tflm_codegen.config.yaml_splice`):
every comment, the key order, the layout and every other number stay as written; a key the
plant section lacks (``coulomb_friction``) is added after its last entry. Floats are
written with ``repr`` precision. An earlier identify's block at the top is replaced.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from tflm_codegen.config.yaml_loader import parse_yaml
from tflm_codegen.config.yaml_splice import comment_block, set_values, without_block
from tflm_codegen.identify.identify import Identification

__all__ = ["HEADER", "identified_yaml"]

HEADER = "Plant values identified by tflm-codegen"
"""How the first comment line of the block starts: the mark a later identify replaces."""


def identified_yaml(text: str, raw: dict[str, Any], result: Identification,
                    comments: Sequence[str]) -> str:
    """The config ``text`` (parsed: ``raw``) with every estimate of ``result`` in
    ``plant:``, after ``comments`` as ``#`` lines and an empty line.

    Raises
    ------
    RuntimeError
        The spliced text does not read back as the input with those values (a bug, never
        a user error: nothing is written then).
    """
    values = {e.name: e.value for e in result.estimates}
    body = without_block(set_values(text, "plant", values), HEADER)
    identified = comment_block(comments) + "\n" + body
    expected = {**raw, "plant": {**raw["plant"], **values}}
    if parse_yaml(identified) != expected:
        raise RuntimeError("the identified config does not read back as the input with the "
                           "identified values")
    return identified

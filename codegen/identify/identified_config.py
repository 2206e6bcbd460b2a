"""The config written by ``tflm-codegen identify``: the input config with the identified
plant values and a comment block stating the fit, and, when asked, the tuning envelope
narrowed to the identified arm.

The values are spliced into the user's text (:mod:`tflm_codegen.config.yaml_splice`):
every comment, the key order, the layout and every other number stay as written; a key the
plant section lacks (``coulomb_friction``) is added after its last entry. Floats are
written with ``repr`` precision. An earlier identify's block at the top is replaced.

The envelope (``tuning.scenarios``) states the arms the observer's weights are tuned for:
on the data sheet's uncertainty, e.g. payload 0.1-0.4 kg and E +-10 %. Once the arm is
identified, :func:`identified_envelope` gives the levels of the identified values at the
ends of their 95 % intervals, so that ``tflm-codegen tune`` designs the observer for this
arm; whether to narrow is the user's choice (``identify --envelope identified``): a payload
that changes in service belongs in the envelope whatever one log says.
"""

from __future__ import annotations

from collections.abc import Collection, Mapping, Sequence
from typing import Any

from tflm_codegen.config.document import Config
from tflm_codegen.config.plant import PlantConfig
from tflm_codegen.config.tuning import ScenarioSetConfig, TuningConfig
from tflm_codegen.config.yaml_loader import parse_yaml
from tflm_codegen.config.yaml_splice import comment_block, set_values, without_block
from tflm_codegen.identify.identify import Identification
from tflm_codegen.schema import key_path

__all__ = ["ENVELOPE_LEVELS", "HEADER", "identified_envelope", "identified_yaml"]

HEADER = "Plant values identified by tflm-codegen"
"""How the first comment line of the block starts: the mark a later identify replaces."""


ENVELOPE_LEVELS = {name: key_path(ScenarioSetConfig, levels) for name, levels in (
    ("payload_mass", "payload_mass"), ("youngs_modulus", "youngs_modulus_scale"),
    ("structural_damping", "structural_damping"), ("coulomb_friction", "coulomb_friction"))}
"""Identified value (a field of :class:`PlantConfig`) -> the ``tuning.scenarios`` key of its
levels."""

_PLANT, _TUNING = key_path(Config, "plant"), key_path(Config, "tuning")
_SCENARIOS = key_path(TuningConfig, "scenarios")
"""The YAML keys of the identified values (:mod:`tflm_codegen.schema`)."""


def identified_envelope(result: Identification,
                        present: Collection[str]) -> dict[str, list[float]]:
    """The ``tuning.scenarios`` levels of the identified arm: for each estimate whose
    scenario key (:data:`ENVELOPE_LEVELS`) is in ``present`` (the keys the config's set
    has; an absent key's one level is the plant value, the identified one already), the
    two ends of its 95 % interval (none below 0; one level when the interval is a point).
    Young's modulus as a scale of the identified value (``youngs_modulus_scale``), the
    others in their units.
    """
    envelope = {}
    for e in result.estimates:
        key = ENVELOPE_LEVELS.get(e.name)
        if key is None or key not in present:
            continue
        value, half = (1.0, e.half_width / e.value) if e.name == "youngs_modulus" else (
            e.value, e.half_width)
        ends = [max(0.0, value - half), value + half]
        envelope[key] = ends if ends[0] < ends[1] else [value]
    return envelope


def identified_yaml(text: str, raw: dict[str, Any], result: Identification,
                    comments: Sequence[str],
                    envelope: Mapping[str, list[float]] | None = None) -> str:
    """The config ``text`` (parsed: ``raw``) with every estimate of ``result`` in
    ``plant:`` and the levels ``envelope`` (:func:`identified_envelope`) in
    ``tuning.scenarios`` (which ``raw`` has, when given), after ``comments`` as ``#``
    lines and an empty line.

    Raises
    ------
    RuntimeError
        The spliced text does not read back as the input with those values (a bug, never
        a user error: nothing is written then).
    """
    values = {key_path(PlantConfig, e.name): e.value for e in result.estimates}
    spliced = set_values(text, _PLANT, values)
    expected = {**raw, _PLANT: {**raw[_PLANT], **values}}
    if envelope:
        spliced = set_values(spliced, f"{_TUNING}.{_SCENARIOS}", envelope)
        tuning = raw[_TUNING]
        expected[_TUNING] = {**tuning, _SCENARIOS: {**tuning[_SCENARIOS], **envelope}}
    identified = comment_block(comments) + "\n" + without_block(spliced, HEADER)
    if parse_yaml(identified) != expected:
        raise RuntimeError("the identified config does not read back as the input with the "
                           "identified values")
    return identified

"""The gains file written by ``tflm-codegen tune``: the input config with the tuned gains.

The input document gets, for ``search: K_p``,

* ``observer.K_p``: the tuned values,
* ``observer.K_e``: the K_e the tuning used, explicit, in place of ``observer.riccati``
  (exactly one of the two is allowed, and explicit values reproduce the design exactly),

and for ``search: kalman`` the tuned weights in ``observer.kalman``; and a leading comment
block (its non-printable characters escaped: a line break in a path would otherwise end a
comment and add a live key) followed by an empty line. Floats are written with ``repr``
precision, so loading the file gives bit for bit the same gains.

The values are spliced into the user's text at their places (the YAML node tree gives
them): every comment, the key order, the layout and the spelling of every other number
(``197e9``) stay as the user wrote them, so the tuned file differs from its input only in
the tuned values and the comment block. A comment block of an earlier tune at the top is
replaced, not stacked. :func:`tuned_yaml` reads its result back and requires it to be
:func:`tuned_document`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import fields
from typing import Any

import numpy as np

from tflm_codegen.config.document import Config
from tflm_codegen.config.observer import KalmanConfig, ObserverConfig
from tflm_codegen.config.yaml_loader import parse_yaml
from tflm_codegen.config.yaml_splice import (
    comment_block,
    flow_text,
    line_end,
    node_end,
    replacement,
    section_node,
    without_block,
)
from tflm_codegen.schema import key_path
from tflm_codegen.tuning.tune import TuningResult

__all__ = ["HEADER", "tuned_document", "tuned_yaml"]

_OBSERVER = key_path(Config, "observer")
_K_E, _K_P, _RICCATI, _KALMAN = (key_path(ObserverConfig, name)
                                 for name in ("K_e", "K_p", "riccati", "kalman"))
"""The YAML keys the tuned gains go to (:mod:`tflm_codegen.schema`)."""


def tuned_document(raw: dict[str, Any], result: TuningResult) -> dict[str, Any]:
    """Copy of the parsed config ``raw`` with the tuned gains of ``result``.

    Parameters
    ----------
    raw : dict
        The input YAML document (validated elsewhere).
    result : TuningResult
        ``search: K_p``: K_e and K_p in state order, 1/s per m of measurement;
        ``search: kalman``: the process-noise weights.
    """
    observer: dict[str, Any] = {}
    for key, value in (raw.get(_OBSERVER) or {}).items():
        if key in (_RICCATI, _K_E) and result.K_e is not None:
            observer[_K_E] = _floats(result.K_e)
        elif key == _K_P and result.K_p is not None:
            observer[_K_P] = _floats(result.K_p)
        elif key == _KALMAN and result.kalman is not None:
            observer[_KALMAN] = _kalman(value, result.kalman)
        else:
            observer[key] = value
    if result.K_p is not None:
        observer.setdefault(_K_P, _floats(result.K_p))
    return {key: observer if key == _OBSERVER else value for key, value in raw.items()}


HEADER = "Tuned gains written by tflm-codegen"
"""How the first of the ``comments`` of :func:`tuned_yaml` starts (``tune`` writes it so):
the mark by which a later tune finds and replaces the block."""


def tuned_yaml(text: str, raw: dict[str, Any], result: TuningResult,
               comments: Sequence[str]) -> str:
    """The input config's ``text`` (parsed: ``raw``) with the tuned gains of ``result``,
    preceded by ``comments`` as ``#`` lines and an empty line (module doc).

    Raises
    ------
    RuntimeError
        The spliced text does not read back as :func:`tuned_document` (a bug, never a
        user error: nothing is written then).
    """
    edits = sorted(_edits(text, raw, result), reverse=True)
    body = text
    for start, end, new in edits:
        body = body[:start] + new + body[end:]
    tuned = comment_block(comments) + "\n" + without_block(body, HEADER)
    if parse_yaml(tuned) != tuned_document(raw, result):
        raise RuntimeError("the tuned gains file does not read back as the tuned document")
    return tuned


def _edits(text: str, raw: dict[str, Any], result: TuningResult
           ) -> list[tuple[int, int, str]]:
    """(start, end, new text) of every change in ``text`` (parsed: ``raw``): the tuned
    values' places."""
    observer = section_node(text, _OBSERVER)
    entries = {key.value: (key, value) for key, value in observer.value}
    edits = []
    if result.kalman is not None:
        tuned = _kalman(raw[_OBSERVER][_KALMAN], result.kalman)
        for key, value in entries[_KALMAN][1].value:
            edits.append(replacement(key, value, flow_text(tuned[key.value])))
        return edits
    gains = {_K_E: result.K_e, _K_P: result.K_p}
    for name, (key, value) in entries.items():
        if name == _RICCATI:               # the K_e the tuning used, in riccati's place
            end = node_end(value) if observer.flow_style else line_end(text, node_end(value))
            edits.append((key.start_mark.index, end, f"{_K_E}: {flow_text(result.K_e)}"))
        elif name in gains and gains[name] is not None:
            edits.append(replacement(key, value, flow_text(gains[name])))
    if _K_P not in entries:
        column = observer.value[0][0].start_mark.column
        where = node_end(observer.value[-1][1])
        added = f"{_K_P}: {flow_text(result.K_p)}"
        if observer.flow_style:
            edits.append((where, where, f", {added}"))
        else:                              # a line of its own after the last entry's line
            where = line_end(text, where)
            edits.append((where, where, "\n" + " " * column + added))
    return edits


def _floats(values: Sequence[float] | np.ndarray) -> list[float]:
    return [float(v) for v in values]


def _kalman(raw: dict[str, Any], weights: KalmanConfig) -> dict[str, Any]:
    """The ``observer.kalman`` mapping with the tuned weights (each field at its key),
    key order kept."""
    tuned: dict[str, Any] = {}
    for f in fields(KalmanConfig):
        value = getattr(weights, f.name)
        tuned[key_path(KalmanConfig, f.name)] = (
            None if value is None else _floats(value) if isinstance(value, tuple)
            else float(value))
    return {key: tuned[key] for key in raw}

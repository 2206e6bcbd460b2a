"""The gains file written by ``tflm-codegen tune``: the input config with the tuned gains.

The input document (as parsed, key order kept; YAML comments are not kept) gets, for
``search: K_p``,

* ``observer.K_p``: the tuned values,
* ``observer.K_e``: the K_e the tuning used, explicit, in place of ``observer.riccati``
  (exactly one of the two is allowed, and explicit values reproduce the design exactly),

and for ``search: kalman`` the tuned weights in ``observer.kalman``; and a leading comment
block (its non-printable characters escaped: a line break in a path would otherwise end a
comment and add a live key). Floats are written with ``repr`` precision, so loading the
file gives bit for bit the same gains.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import yaml

from tflm_codegen.errors import one_line
from tflm_codegen.tuning.tune import TuningResult

__all__ = ["tuned_document", "tuned_yaml"]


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
    for key, value in (raw.get("observer") or {}).items():
        if key in ("riccati", "K_e") and result.K_e is not None:
            observer["K_e"] = _floats(result.K_e)
        elif key == "K_p" and result.K_p is not None:
            observer["K_p"] = _floats(result.K_p)
        elif key == "kalman" and result.kalman is not None:
            observer["kalman"] = _kalman(value, result)
        else:
            observer[key] = value
    if result.K_p is not None:
        observer.setdefault("K_p", _floats(result.K_p))
    return {key: observer if key == "observer" else value for key, value in raw.items()}


def tuned_yaml(raw: dict[str, Any], result: TuningResult, comments: Sequence[str]) -> str:
    """YAML text of :func:`tuned_document` preceded by ``comments`` as ``#`` lines."""
    body = yaml.dump(tuned_document(raw, result), Dumper=_Dumper, sort_keys=False,
                     default_flow_style=False, allow_unicode=True, width=100)
    header = "".join(f"# {one_line(line)}".rstrip() + "\n" for line in comments)
    return header + body



class _Dumper(yaml.SafeDumper):
    """Block-style mappings, flow-style lists (``K_p: [-2000.0, 2000.0, ...]``)."""


def _represent_list(dumper: yaml.SafeDumper, data: list[Any]) -> yaml.Node:
    return dumper.represent_sequence("tag:yaml.org,2002:seq", data, flow_style=True)


_Dumper.add_representer(list, _represent_list)


def _floats(values: Sequence[float] | np.ndarray) -> list[float]:
    return [float(v) for v in values]


def _kalman(raw: dict[str, Any], result: TuningResult) -> dict[str, Any]:
    """The ``observer.kalman`` mapping with the tuned weights, key order kept."""
    weights = result.kalman
    tuned = {"force": float(weights.force), "modes": _floats(weights.modes),
             "force_drift": None if weights.force_drift is None else float(weights.force_drift)}
    return {key: tuned[key] for key in raw}

"""The gains file written by ``tflm-codegen tune``: the input config with the tuned gains.

The input document (as parsed, key order kept; YAML comments are not kept) gets

* ``observer.K_p``: the tuned values,
* ``observer.K_e``: the K_e the tuning used, explicit, in place of ``observer.riccati``
  (exactly one of the two is allowed, and explicit values reproduce the design exactly),

and a leading comment block. Floats are written with ``repr`` precision, so loading the
file gives bit for bit the same gains.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import yaml

__all__ = ["tuned_document", "tuned_yaml"]


def tuned_document(raw: dict[str, Any], K_e: np.ndarray, K_p: np.ndarray) -> dict[str, Any]:
    """Copy of the parsed config ``raw`` with explicit ``K_e`` and the tuned ``K_p``.

    Parameters
    ----------
    raw : dict
        The input YAML document (validated elsewhere).
    K_e, K_p : ndarray (nx,)
        Gains in state order, 1/s per m of measurement.
    """
    observer: dict[str, Any] = {}
    for key, value in (raw.get("observer") or {}).items():
        if key in ("riccati", "K_e"):
            observer["K_e"] = _floats(K_e)
        elif key == "K_p":
            observer["K_p"] = _floats(K_p)
        else:
            observer[key] = value
    observer.setdefault("K_p", _floats(K_p))
    return {key: observer if key == "observer" else value for key, value in raw.items()}


def tuned_yaml(raw: dict[str, Any], K_e: np.ndarray, K_p: np.ndarray,
               comments: Sequence[str]) -> str:
    """YAML text of :func:`tuned_document` preceded by ``comments`` as ``#`` lines."""
    body = yaml.dump(tuned_document(raw, K_e, K_p), Dumper=_Dumper, sort_keys=False,
                     default_flow_style=False, allow_unicode=True, width=100)
    header = "".join(f"# {line}".rstrip() + "\n" for line in comments)
    return header + body


class _Dumper(yaml.SafeDumper):
    """Block-style mappings, flow-style lists (``K_p: [-2000.0, 2000.0, ...]``)."""


def _represent_list(dumper: yaml.SafeDumper, data: list[Any]) -> yaml.Node:
    return dumper.represent_sequence("tag:yaml.org,2002:seq", data, flow_style=True)


_Dumper.add_representer(list, _represent_list)


def _floats(values: np.ndarray) -> list[float]:
    return [float(v) for v in values]

"""Reading ``gains.yaml`` into plain Python values: YAML 1.2 floats, no duplicate keys."""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import yaml

from tflm_codegen.errors import ConfigError

__all__ = ["compose_yaml", "load_yaml", "parse_yaml", "read_yaml_text"]


class _StrictLoader(yaml.SafeLoader):
    """SafeLoader with YAML 1.2 floats (``197e9`` is a float) and duplicate-key detection."""


_StrictLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(
        r"""^(?:[-+]?(?:[0-9][0-9_]*)\.[0-9_]*(?:[eE][-+]?[0-9]+)?
        |[-+]?(?:[0-9][0-9_]*)(?:[eE][-+]?[0-9]+)
        |\.[0-9_]+(?:[eE][-+]?[0-9]+)?
        |[-+]?\.(?:inf|Inf|INF)
        |\.(?:nan|NaN|NAN))$""",
        re.X,
    ),
    list("-+0123456789."),
)


def _construct_unique_mapping(loader: _StrictLoader, node: yaml.MappingNode) -> dict[Any, Any]:
    seen: set[Any] = set()
    for key_node, _ in node.value:
        if not isinstance(key_node, yaml.ScalarNode):
            raise yaml.constructor.ConstructorError(
                None, None, "a key is a list or a mapping (keys are names)", key_node.start_mark
            )
        key = loader.construct_object(key_node)
        if key in seen:
            mark = key_node.start_mark
            raise yaml.constructor.ConstructorError(
                None, None, f"duplicate key {key!r}", mark
            )
        seen.add(key)
    return loader.construct_mapping(node)


_StrictLoader.add_constructor(
    yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _construct_unique_mapping
)


def _construct_checked_float(loader: _StrictLoader, node: yaml.ScalarNode) -> float:
    """``!!float`` of a text that is no number (``!!float abc``): an error at its place."""
    try:
        return loader.construct_yaml_float(node)
    except ValueError:
        raise yaml.constructor.ConstructorError(
            None, None, f"{node.value!r} is not a float", node.start_mark
        ) from None


_StrictLoader.add_constructor("tag:yaml.org,2002:float", _construct_checked_float)


def parse_yaml(text: str) -> Any:
    """The plain Python values of a YAML text, read as :func:`load_yaml` reads a file
    (yaml.YAMLError for text that is not valid YAML)."""
    return yaml.load(text, Loader=_StrictLoader)


def compose_yaml(text: str) -> yaml.Node | None:
    """The node tree of a YAML text as :func:`load_yaml` reads it: every node with its
    place in the text (``start_mark.index``, ``end_mark.index``), for an editor that changes
    some values and keeps the rest of the text as it is; None for a text without a document."""
    return yaml.compose(text, Loader=_StrictLoader)


def load_yaml(path: str | Path) -> Any:
    """Read a ``gains.yaml`` file into plain Python values, not yet validated.

    YAML 1.2 floats (``197e9``) and duplicate keys are errors as in
    :func:`tflm_codegen.config.document.load_config`.

    Raises
    ------
    ConfigError
        The file is unreadable or is not valid YAML.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(str(path), f"cannot be read ({exc.__class__.__name__})",
                          "a readable UTF-8 YAML file is allowed") from None
    return read_yaml_text(text, str(path))


def read_yaml_text(text: str, source: str = "<text>") -> Any:
    """The plain Python values of a ``gains.yaml`` text, read as :func:`load_yaml` reads a
    file, with its errors named by ``source`` (the file's path, or ``<text>``).

    Raises
    ------
    ConfigError
        The text is not valid YAML (the message gives line and column) or nests too deeply.
    """
    try:
        return parse_yaml(text)
    except RecursionError:
        raise ConfigError(source, "nests lists or mappings too deeply to be read",
                          "a gains.yaml nested a few levels deep is allowed") from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise ConfigError(source, f"YAML syntax error{where}: {problem}",
                          "well-formed YAML is allowed") from None


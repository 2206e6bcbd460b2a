"""Edits of a YAML config's text that keep everything else as the user wrote it.

The positions come from the node tree of :func:`tflm_codegen.config.yaml_loader.compose_yaml`;
a new value is spliced into its place, so every comment, the key order, the layout and the
spelling of every other number (``197e9``) stay. Used by the writers of ``tune`` and
``identify``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import yaml

from tflm_codegen.config.yaml_loader import compose_yaml
from tflm_codegen.errors import one_line

__all__ = ["comment_block", "flow_text", "line_end", "mapping_value", "node_end",
           "replacement", "section_node", "set_values", "without_block", "without_key"]


def replacement(key: yaml.Node, value: yaml.Node, new: str) -> tuple[int, int, str]:
    """The edit that gives ``key`` the value text ``new``: in the value's place, or for a
    block collection (its items on lines of their own, maybe at the key's indentation) from
    the key's end, so the flow value lands on the key's line."""
    if not isinstance(value, yaml.CollectionNode) or value.flow_style:
        return value.start_mark.index, node_end(value), new
    return key.end_mark.index, node_end(value), f": {new}"


def line_end(text: str, index: int) -> int:
    """The end of the line of ``index`` (before its line break): past a trailing comment."""
    end = text.find("\n", index)
    return len(text) if end < 0 else end


def mapping_value(mapping: yaml.MappingNode, name: str) -> yaml.Node:
    """The value node of the key ``name`` of ``mapping`` (which has it)."""
    return next(value for key, value in mapping.value if key.value == name)


def section_node(text: str, section: str) -> yaml.MappingNode:
    """The mapping node of ``section`` (a top-level key, or a dotted path such as
    ``tuning.scenarios``) in the node tree of ``text``, whose document has it.

    Raises
    ------
    ValueError
        The document or a node on the path is not a mapping.
    """
    node = compose_yaml(text)
    for name in section.split("."):
        node = mapping_value(_mapping(node, section), name)
    return _mapping(node, section)


def _mapping(node: yaml.Node | None, section: str) -> yaml.MappingNode:
    if not isinstance(node, yaml.MappingNode):
        raise ValueError(f"{section}: a node on its path in the YAML text is not a mapping")
    return node


def node_end(node: yaml.Node) -> int:
    """Where ``node``'s own text ends: a block collection's ``end_mark`` lies at the next
    token, past the comments after it, so it ends where its last item does."""
    if not isinstance(node, yaml.CollectionNode) or node.flow_style or not node.value:
        return node.end_mark.index
    last = node.value[-1]
    return node_end(last[1] if isinstance(node, yaml.MappingNode) else last)


def flow_text(value: Any) -> str:
    """A value as YAML text: ``repr`` floats (read back bit for bit), lists in flow style,
    ``null``."""
    if value is None:
        return "null"
    if isinstance(value, (list, tuple, np.ndarray)):
        return "[" + ", ".join(flow_text(v) for v in value) + "]"
    return repr(float(value))


def set_values(text: str, section: str, values: Mapping[str, Any]) -> str:
    """``text`` with the keys ``values`` of the mapping ``section`` (a top-level key, or a
    dotted path such as ``tuning.scenarios``, which the document has) set: in place where
    the key is, else appended after the last entry (on a line of its own at the entries'
    indentation, or inside a flow mapping)."""
    mapping = section_node(text, section)
    entries = {key.value: (key, value) for key, value in mapping.value}
    edits = [replacement(*entries[name], flow_text(v)) for name, v in values.items()
             if name in entries]
    added = [f"{name}: {flow_text(v)}" for name, v in values.items() if name not in entries]
    if added:
        where = node_end(mapping.value[-1][1])
        if mapping.flow_style:
            edits.append((where, where, "".join(f", {a}" for a in added)))
        else:
            column = mapping.value[0][0].start_mark.column
            where = line_end(text, where)
            edits.append((where, where, "".join("\n" + " " * column + a for a in added)))
    for start, end, new in sorted(edits, reverse=True):
        text = text[:start] + new + text[end:]
    return text


def without_key(text: str, section: str, name: str) -> str:
    """``text`` without the key ``name`` of the block mapping ``section`` (which has it):
    its lines from the key's to its value's last, and the comment lines indented deeper
    than the key that follow them."""
    key, value = next((k, v) for k, v in section_node(text, section).value if k.value == name)
    start = text.rfind("\n", 0, key.start_mark.index) + 1
    end = line_end(text, node_end(value)) + 1
    column = key.start_mark.column
    while end < len(text):
        line = text[end:line_end(text, end)]
        stripped = line.lstrip(" ")
        if not stripped.startswith("#") or len(line) - len(stripped) <= column:
            break
        end = line_end(text, end) + 1
    return text[:start] + text[min(end, len(text)):]


def comment_block(lines: Sequence[str]) -> str:
    """``lines`` as ``#`` comment lines, each made one printable line (a line break in a
    path would otherwise end the comment and add a live key)."""
    return "".join(f"# {one_line(line)}".rstrip() + "\n" for line in lines)


def without_block(text: str, header: str) -> str:
    """``text`` without a leading comment block that starts ``# <header>`` (and the empty
    line after it): the block an earlier run of the same writer put there."""
    if not text.startswith(f"# {header}"):
        return text
    lines = text.splitlines(keepends=True)
    end = next((i for i, line in enumerate(lines) if not line.startswith("#")), len(lines))
    if end < len(lines) and not lines[end].strip():
        end += 1
    return "".join(lines[end:])

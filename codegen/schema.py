"""The ``gains.yaml`` schema, in one place: the fields of the config dataclasses.

Every field of a config dataclass (those of :mod:`tflm_codegen.config` and the ``can:``
map's of :mod:`tflm_codegen.can.settings`, a stage below config: hence this module below
both) is declared with :func:`setting`, which puts a :class:`Setting` into the field's
metadata: the field's YAML key, its unit, a one-line doc, how it is read (its kind) and the
range or choices the reader enforces; its default is the dataclass field's default. The
YAML nests as the dataclasses do, with two declared exceptions: a field whose key is a
dotted path groups fields the dataclass keeps flat (``ScenarioConfig.controller_stiffness``
is ``scenario.controller.stiffness``: the field names are part of the config hash), and an
``inline`` field's dataclass has its keys in the parent's mapping (``TuningConfig.mpga``:
``tuning.populations`` …). A ``named`` field is a dict of named entries, each a mapping of
one dataclass (``CanConfig.frames``: ``can.frames.sensor.id`` …). From the settings

* :func:`keys` gives the keys a mapping allows (the readers'
  :class:`~tflm_codegen.config.section.Section` is built with them),
* :meth:`Section.value <tflm_codegen.config.section.Section.value>` reads a field with its
  default and range,
* :func:`key_path` gives a field's YAML key path (the writers of ``tune`` and ``identify``),
* :func:`walk` lists every key path of a dataclass and of those it nests with its setting
  and default (docs/configuration.md lists each one with its unit and default: a test
  checks), and refuses a field declared without a setting.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import MISSING, Field, dataclass, field, fields
from functools import cache
from typing import Any, Literal, NamedTuple

__all__ = ["Key", "Kind", "Setting", "default_of", "key_path", "keys", "setting", "setting_of",
           "walk"]

Kind = Literal["number", "integer", "boolean", "choice", "string", "vector", "pair", "matrix",
               "section", "inline", "sections", "named"]
"""How a value is read: ``number`` … ``vector`` by
:meth:`~tflm_codegen.config.section.Section.read`; ``pair`` (``[low, high]``) and ``matrix``
by their section's own code; ``section`` a mapping of the dataclass(es) ``of`` (one, or one
of several chosen by the key ``tag``), ``inline`` the keys of ``of`` in the parent's
mapping, ``sections`` a list of mappings as ``section``, ``named`` a mapping of the names
``choices`` (each optional) to mappings of the dataclass ``of`` (the field a dict of them,
its default the default of every entry)."""

_METADATA = "tflm_codegen.schema"


@dataclass(frozen=True)
class Setting:
    """What the schema says of one field (module doc).

    Attributes
    ----------
    kind : Kind
        How the value is read.
    doc : str
        One line: what the value is.
    unit : str
        Its SI unit as docs/configuration.md writes it (ASCII powers: ``m^2``); empty for
        counts, choices, switches and mappings.
    key : str or None
        YAML key, relative to the mapping of the field's dataclass (dotted: inside a group
        of keys); None: the field's name.
    minimum, maximum : float or None
        Range of a number (``minimum`` exclusive when ``strict``), of an integer (both
        inclusive) or of a pair's ends.
    strict : bool
        ``minimum`` is exclusive.
    choices : tuple of str
        The allowed strings of a ``choice``; ``what`` names one in an error
        ("a formulation"). The names of a ``named`` field's entries.
    what : str
        See ``choices``.
    of : tuple of type
        The dataclass(es) of a ``section``, ``inline``, ``sections`` or ``named`` field.
    tag : Setting or None
        The key that chooses among several ``of`` (``kind`` of a motion).
    """

    kind: Kind
    doc: str
    unit: str = ""
    key: str | None = None
    minimum: float | None = None
    strict: bool = False
    maximum: float | None = None
    choices: tuple[str, ...] = ()
    what: str = ""
    of: tuple[type, ...] = ()
    tag: Setting | None = None


def setting(kind: Kind, doc: str, unit: str = "", *, default: Any = MISSING,
            default_factory: Any = MISSING, **rest: Any) -> Any:
    """A dataclass field carrying its :class:`Setting` (``rest``: the other attributes);
    ``default`` and ``default_factory`` as :func:`dataclasses.field`'s."""
    return field(default=default, default_factory=default_factory,
                 metadata={_METADATA: Setting(kind, doc, unit, **rest)})


def _setting(owner: type, f: Field[Any]) -> Setting:
    found = f.metadata.get(_METADATA)
    if not isinstance(found, Setting):
        raise TypeError(f"{owner.__name__}.{f.name}: declared without a setting "
                        "(tflm_codegen.schema.setting): its YAML key, unit and doc "
                        "are unknown")
    return found


@cache
def _fields(owner: type) -> dict[str, Field[Any]]:
    return {f.name: f for f in fields(owner)}


def setting_of(owner: type, name: str) -> Setting:
    """The :class:`Setting` of the field ``name`` of the dataclass ``owner``."""
    return _setting(owner, _fields(owner)[name])


def default_of(owner: type, name: str) -> Any:
    """The default of the field ``name`` of ``owner`` (None: it has none, the key is
    required)."""
    default = _fields(owner)[name].default
    return None if default is MISSING else default


def _key(f: Field[Any], s: Setting) -> str:
    return s.key or f.name


def key_path(owner: type, *names: str) -> str:
    """The dotted YAML key path of the field chain ``names`` from ``owner`` (e.g.
    ``key_path(Config, "tuning", "scenarios")`` is ``tuning.scenarios``); an inline
    field adds no key."""
    parts = []
    for name in names:
        f = _fields(owner)[name]
        s = _setting(owner, f)
        if s.kind != "inline":
            parts.append(_key(f, s))
        owner = s.of[0] if s.of else owner
    return ".".join(parts)


@cache
def keys(owner: type, under: str = "") -> frozenset[str]:
    """The keys the mapping of ``owner`` allows (``under``: of its group of that dotted
    key, e.g. ``controller``); an inline field's dataclass gives its keys."""
    found: set[str] = set()
    for f in fields(owner):
        s = _setting(owner, f)
        if s.kind == "inline":
            found |= keys(s.of[0], under)
            continue
        key = _key(f, s)
        if under:
            if not key.startswith(under + "."):
                continue
            key = key[len(under) + 1:]
        found.add(key.split(".")[0])
    return frozenset(found)


class Key(NamedTuple):
    """One key path of the schema, as :func:`walk` lists it."""

    path: str
    """Dotted YAML key path (``<path>[]``: each entry of a list of sections)."""
    setting: Setting
    default: Any
    """The key's default: its field's (a ``default_factory``'s value), the value in the
    default of the enclosing ``named`` entry, or :data:`dataclasses.MISSING`: the schema has
    none (the key is required, or its reader computes its default)."""


def _default(f: Field[Any], instance: Any) -> Any:
    """The default of the field ``f``, or its value in ``instance`` (a ``named`` entry's
    default) when given."""
    if instance is not MISSING:
        return getattr(instance, f.name)
    factory = f.default_factory
    if callable(factory):                               # not MISSING
        return factory()
    return f.default


def walk(owner: type, prefix: str = "", instance: Any = MISSING) -> Iterator[Key]:
    """Every key path of ``owner``'s mapping at ``prefix`` and of the mappings it nests, in
    field order, with its setting and default (:class:`Key`): a ``section`` and its keys,
    the group of a dotted key before it, the tag of a choice of sections, a list of
    sections as ``<path>[]`` keys, each entry of a ``named`` field as a section of its own.
    ``instance``: an object of ``owner`` whose values are the defaults (a ``named``
    entry's).

    Raises
    ------
    TypeError
        A field has no :class:`Setting`.
    """
    seen: set[str] = set()
    for f in fields(owner):
        s = _setting(owner, f)
        default = _default(f, instance)
        if s.kind == "inline":
            yield from walk(s.of[0], prefix, default if instance is not MISSING else MISSING)
            continue
        path = f"{prefix}.{_key(f, s)}" if prefix else _key(f, s)
        group = path.rpartition(".")[0]
        if group != prefix and group not in seen:      # a dotted key: its group first
            seen.add(group)
            yield Key(group, Setting("section", f"the group of {owner.__name__}.{f.name}"),
                      MISSING)
        yield Key(path, s, default)
        if s.kind == "named":
            for name in s.choices:
                yield Key(f"{path}.{name}", Setting("section", f"{s.doc}: {name}", of=s.of),
                          default[name])
                yield from walk(s.of[0], f"{path}.{name}", default[name])
            continue
        inner = f"{path}[]" if s.kind == "sections" else path
        if s.tag is not None:
            yield Key(f"{inner}.{s.tag.key}", s.tag, MISSING)
        for nested in s.of:
            for found in walk(nested, inner):
                if found.path not in seen:
                    seen.add(found.path)
                    yield found

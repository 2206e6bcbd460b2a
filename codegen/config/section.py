"""Typed reading of one mapping of the ``gains.yaml`` document, with its key path.

Every section parser of :mod:`tflm_codegen.config` reads its values through
:class:`Section`, so every error names the full dotted key path, what is
wrong and what is allowed (:class:`~tflm_codegen.errors.ConfigError`).
"""

from __future__ import annotations

import math
from collections.abc import Collection
from dataclasses import replace
from typing import Any, TypeVar

from tflm_codegen.errors import ConfigError
from tflm_codegen.schema import Setting, default_of, keys, setting_of

__all__ = ["Section", "type_name"]

_Choice = TypeVar("_Choice", bound=str)


class Section:
    """A mapping of the YAML document with its key path, read with typed accessors.

    Unknown keys are rejected on construction; each accessor names the full key path in
    its error. A section of the schema (:meth:`of`, :mod:`~tflm_codegen.schema`)
    allows the keys of its dataclass and reads a field with :meth:`value`.
    """

    def __init__(self, raw: Any, prefix: str, allowed: Collection[str],
                 schema: type | None = None, under: str = "", *,
                 entries: type | None = None) -> None:
        where = prefix or "top level"
        if raw is None:
            raw = {}
        if not isinstance(raw, dict):
            raise ConfigError(where, f"is a {type_name(raw)}", "a mapping of keys is allowed")
        for key in raw:
            if key not in allowed:
                raise ConfigError(self._join(prefix, str(key)), "unknown key",
                                  "keys allowed here: " + ", ".join(sorted(allowed)))
        self._raw = raw
        self._prefix = prefix
        self._schema = schema
        self._under = under
        self._entries = entries

    @classmethod
    def of(cls, raw: Any, prefix: str, schema: type, under: str = "") -> Section:
        """The mapping ``raw`` at ``prefix`` of the dataclass ``schema`` (``under``: its
        group of that dotted key): its keys are the schema's (:func:`keys`)."""
        return cls(raw, prefix, keys(schema, under), schema, under)

    def _owner(self) -> type:
        if self._schema is None:
            raise TypeError(f"{self._prefix or 'top level'}: a section without a schema")
        return self._schema

    def part(self, name: str) -> Section:
        """The mapping of the nested dataclass field ``name``: a ``section`` of one
        dataclass, or a ``named`` field's mapping of its names (each entry read by
        :meth:`entry`)."""
        s = setting_of(self._owner(), name)
        key = s.key or name
        if s.kind == "named":
            return Section(self._raw.get(key), self.path(key), s.choices, entries=s.of[0])
        return Section.of(self._raw.get(key), self.path(key), s.of[0])

    def entry(self, name: str) -> Section:
        """The entry ``name`` of a ``named`` field's mapping (:meth:`part`): a section of
        the field's dataclass."""
        if self._entries is None:
            raise TypeError(f"{self._prefix or 'top level'}: not the mapping of a named field")
        return Section.of(self._raw.get(name), self.path(name), self._entries)

    def inline(self, name: str) -> Section:
        """The fields of the ``inline`` field ``name``'s dataclass, read from this
        section's own mapping (whose keys this section checked)."""
        return Section(self._raw, self._prefix, set(self._raw),
                       setting_of(self._owner(), name).of[0])

    def group(self, key: str) -> Section:
        """The group ``key`` of this section's keys (``scenario.controller``): the fields
        of this dataclass whose dotted keys start with it."""
        under = f"{self._under}.{key}" if self._under else key
        return Section.of(self._raw.get(key), self.path(key), self._owner(), under)

    def value(self, name: str, default: Any = None, length: int | None = None,
              maximum: float | None = None) -> Any:
        """The field ``name`` of this section's dataclass, read as its setting says
        (:meth:`read`); ``default`` (None: the field's default, and without one the key
        is required), ``length`` (of a vector) and ``maximum`` (of a number) where the
        reader knows better."""
        owner = self._owner()
        s = setting_of(owner, name)
        if maximum is not None:
            s = replace(s, maximum=maximum)
        key = s.key or name
        if self._under:
            key = key[len(self._under) + 1:]
        if "." in key:
            return self.group(key.split(".")[0]).value(name, default, length, maximum)
        return self.read(s, key, default_of(owner, name) if default is None else default,
                         length)

    def read(self, s: Setting, key: str, default: Any, length: int | None = None) -> Any:
        """The value of ``key`` as the setting ``s`` says: its kind, range or choices;
        ``default`` None: required."""
        if s.kind == "number":
            return self.number(key, default, minimum=s.minimum, strict=s.strict,
                               maximum=s.maximum)
        if s.kind == "integer" and s.minimum is not None and s.maximum is not None:
            return self.integer(key, default, int(s.minimum), int(s.maximum))
        if s.kind == "boolean":
            return self.boolean(key, default)
        if s.kind == "choice":
            return self.choice(key, default, s.choices, s.what)
        if s.kind == "string":
            return self.string(key, default)
        if s.kind == "vector":
            return self.vector(key, default, length)
        raise TypeError(f"{self.path(key)}: a {s.kind} setting is read by its section's code")

    @staticmethod
    def _join(prefix: str, key: str) -> str:
        return f"{prefix}.{key}" if prefix else key

    def path(self, key: str) -> str:
        """Dotted key path of ``key`` in this section."""
        return self._join(self._prefix, key)

    def has(self, key: str) -> bool:
        return key in self._raw

    def require(self, key: str) -> Any:
        if key not in self._raw:
            raise ConfigError(self.path(key), "is missing", "a value is required here")
        return self._raw[key]

    def section(self, key: str, allowed: Collection[str]) -> Section:
        return Section(self._raw.get(key), self.path(key), allowed)

    def string(self, key: str, default: str | None) -> str:
        value = self._raw.get(key, default) if default is not None else self.require(key)
        if not isinstance(value, str):
            raise ConfigError(self.path(key), f"is a {type_name(value)}", "a string is allowed")
        return value

    def choice(self, key: str, default: _Choice | None, allowed: tuple[_Choice, ...],
               what: str) -> _Choice:
        """A string from ``allowed`` (typed as its members, e.g. a ``Literal``); ``what``
        names it in the error ("a formulation")."""
        value = self.string(key, default)
        if value not in allowed:
            raise ConfigError(self.path(key), f"{value!r} is not {what}",
                              " or ".join(allowed) + " is allowed")
        return allowed[allowed.index(value)]

    def boolean(self, key: str, default: bool) -> bool:
        value = self._raw.get(key, default)
        if not isinstance(value, bool):
            raise ConfigError(self.path(key), f"is a {type_name(value)}",
                              "true or false is allowed")
        return value

    def number(self, key: str, default: float | None, *, minimum: float | None = None,
               strict: bool = False, maximum: float | None = None) -> float:
        """A finite real; ``minimum`` is exclusive when ``strict``, else inclusive."""
        value = self._raw.get(key, default) if default is not None else self.require(key)
        return Section.as_number(value, self.path(key), minimum=minimum, strict=strict,
                                  maximum=maximum)

    def integer(self, key: str, default: int, lo: int, hi: int) -> int:
        value = self._raw.get(key, default)
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(self.path(key), f"is a {type_name(value)}",
                              f"an integer {lo}..{hi} is allowed")
        if not lo <= value <= hi:
            raise ConfigError(self.path(key), f"{_integer_text(value)} is out of range",
                              f"an integer {lo}..{hi} is allowed")
        return value

    def vector(self, key: str, default: tuple[float, ...] | None,
               length: int | None = None) -> tuple[float, ...]:
        if default is not None and key not in self._raw:
            return default
        return Section.as_vector(self.require(key), self.path(key), length)

    @staticmethod
    def as_number(value: Any, path: str, *, minimum: float | None = None,
                  strict: bool = False, maximum: float | None = None) -> float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ConfigError(path, f"is a {type_name(value)}", "a number is allowed")
        try:
            value = float(value)
        except OverflowError:                           # an integer of hundreds of digits
            raise ConfigError(path, "is too large for a float", "a finite number is "
                              "allowed") from None
        if not math.isfinite(value):
            raise ConfigError(path, f"{value} is not finite", "a finite number is allowed")
        if minimum is not None and (value <= minimum if strict else value < minimum):
            bound = f"> {minimum:g}" if strict else f">= {minimum:g}"
            raise ConfigError(path, f"{value:g} is out of range", f"a number {bound} is allowed")
        if maximum is not None and value > maximum:
            raise ConfigError(path, f"{value:g} is out of range",
                              f"a number <= {maximum:g} is allowed")
        return value

    @staticmethod
    def as_vector(value: Any, path: str, length: int | None) -> tuple[float, ...]:
        expected = f"a list of {length} numbers" if length else "a list of numbers"
        if not isinstance(value, list):
            raise ConfigError(path, f"is a {type_name(value)}", f"{expected} is allowed")
        if length is not None and len(value) != length:
            raise ConfigError(path, f"has {len(value)} values", f"{expected} "
                              "(2*modes+2, state order [Z, q_1..q_n, dZ, dq_1..dq_n]) is allowed")
        return tuple(Section.as_number(v, f"{path}[{i}]") for i, v in enumerate(value))


def type_name(value: Any) -> str:
    """YAML name of the type of ``value`` (``mapping``, ``list``, ``string``, ...)."""
    return {dict: "mapping", list: "list", str: "string", bool: "boolean",
            type(None): "null"}.get(type(value), type(value).__name__)


def _integer_text(value: int) -> str:
    """``value`` as a message shows it: in full up to 15 digits, else by its size (a YAML
    integer may have hundreds of digits)."""
    if -10**15 < value < 10**15:
        return str(value)
    digits = math.floor(abs(value).bit_length() * math.log10(2)) + 1
    return f"{'a negative' if value < 0 else 'an'} integer of about {digits} digits"

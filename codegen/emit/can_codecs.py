"""The CAN codecs in C: cantools' generator run as a library, held to the embedded rules.

They are generated from the DBC as parsed back (:func:`tflm_codegen.can.dbc.load_dbc`),
never from the config, so the C cannot drift from the ``<name>.dbc`` that CAN tools load.

:func:`codec_sources` runs ``cantools.database.can.c_source.generate`` as a library (float
signals, rounding, packers for the frames the ``Observer`` node sends, unpackers for the
ones it receives) and then applies these fixes, each checked to have matched so that a
change in cantools' output fails the generator instead of passing through:

1. the generation date in the file comments is removed (byte-identical output);
2. only what the application calls is kept (every other function, prototype and macro
   of cantools' output is left out; the full API is ``cantools generate_c_source`` of the
   same DBC): ``<prefix>_<frame>_pack``/``_unpack`` keep external linkage in
   ``<name>_can.c``; the signal functions it calls (``_decode``, ``_is_in_range``,
   ``_encode``) become ``static inline`` in ``<name>_can.h``, so the external identifiers
   stay few and short (MISRA C:2012 Rule 5.1) and each application object carries only
   the conversions it uses;
3. ``#include <math.h>`` goes, and ``roundf`` becomes ``<name>_can_roundf``, an exact
   round-half-away-from-zero without libm; ``#include <string.h>`` goes: the ``memset``
   that clears the frame buffer in every ``*_pack`` becomes one store per byte;
4. every ``_encode`` is replaced by a saturating, NaN-safe one: the raw value is clamped
   into the signal's DBC range (NaN gives the raw value of 0 clamped into that range), so
   no input overflows the integer conversion;
5. the shift helpers compute in ``uint32_t`` (no shift of a promoted ``int``, no cast of a
   composite expression to a wider type), ``(1u << n)`` becomes a hex constant (no shift
   wider than a 16-bit ``int``), and cantools' ``EINVAL`` (a reserved macro name) becomes
   ``<PREFIX>_EINVAL``; no ``double`` is left.
"""

from __future__ import annotations

import re
from collections.abc import Callable, Iterable
from dataclasses import dataclass

from cantools.database.can import Database, Signal
from cantools.database.can.c_source import CodeGenSignal, camel_to_snake_case, generate

from tflm_codegen.can.layout import NODE_OBSERVER
from tflm_codegen.emit.c_literals import format_float32

__all__ = ["CantoolsOutputError", "codec_sources", "used_codec_identifiers"]


class CantoolsOutputError(RuntimeError):
    """cantools' C no longer has the shape the fixes of :func:`codec_sources` expect."""


def _sub(pattern: str, replacement: str | Callable[[re.Match[str]], str], text: str, what: str,
         flags: int = 0) -> str:
    """``re.subn`` that fails when nothing matched (cantools' output changed)."""
    new, count = re.subn(pattern, replacement, text, flags=flags)
    if count == 0:
        raise CantoolsOutputError(f"cantools output changed: no {what} found")
    return new


_ROUNDF = """\
/* tflm-codegen: replaces roundf (no libm). Rounds half away from zero, exactly: the
 * truncation is exact below 2^23, and every float from 2^23 on is already whole. */
static inline float {prefix}_roundf(float value)
{{
    float whole = value;
    if ((value > -8388608.0f) && (value < 8388608.0f)) {{
        whole = (float)(int32_t)value;
        if ((value - whole) >= 0.5f) {{
            whole += 1.0f;
        }} else if ((whole - value) >= 0.5f) {{
            whole -= 1.0f;
        }} else {{
            /* already the nearest whole number */
        }}
    }}
    return whole;
}}

"""

_SHIFT_BODIES = {
    ("pack", "left"): "(uint8_t)(((uint32_t)value << shift) & (uint32_t)mask)",
    ("pack", "right"): "(uint8_t)(((uint32_t)value >> shift) & (uint32_t)mask)",
    ("unpack", "left"): "(uint{bits}_t)(((uint32_t)value & (uint32_t)mask) << shift)",
    ("unpack", "right"): "(uint{bits}_t)(((uint32_t)value & (uint32_t)mask) >> shift)",
}
"""MISRA-clean bodies of cantools' ``(un)pack_(left|right)_shift_u<bits>`` helpers."""

_FUNCTION = re.compile(r"^(?P<head>(?:static inline )?[a-z][\w ]*?\b(?P<name>\w+)\((?:[^{;])*?\))"
                       r"\n\{\n(?P<body>.*?)^\}\n", re.MULTILINE | re.DOTALL)
"""A function definition of cantools' source (braces at column 0)."""

_PROTOTYPE = re.compile(r"^/\*\*\n(?: \*[^\n]*\n)*? \*/\n(?P<decl>[a-z][\w ]*?\b(?P<name>\w+)"
                        r"\((?:[^;{])*?\);)\n\n", re.MULTILINE)
"""A documented prototype of cantools' header."""

_IDENTIFIER = re.compile(r"\b[A-Za-z_]\w*\b")


@dataclass(frozen=True)
class _Encoder:
    """A saturating, NaN-safe ``_encode`` for one signal."""

    c_name: str
    signal: Signal

    def text(self) -> str:
        s = self.signal
        type_name = CodeGenSignal(s).type_name
        minimum, maximum = s.minimum, s.maximum
        if minimum is None or maximum is None:
            raise CantoolsOutputError(f"{s.name}: no DBC range to saturate into")
        lo, hi = _raw(s, minimum), _raw(s, maximum)
        zero = min(max(_raw(s, 0.0), lo), hi)
        if max(abs(lo), abs(hi)) >= 1 << 24:
            raise CantoolsOutputError(f"{s.name}: raw range beyond 2^24 is not exact in float")
        scaled = "value" if s.offset == 0 else f"(value - {format_float32(s.offset)})"
        raw = scaled if s.scale == 1 else f"{scaled} / {format_float32(s.scale)}"
        return (f"/* {s.name}: physical value to raw, saturating into the DBC range "
                f"[{_number(minimum)}, {_number(maximum)}]; NaN gives {zero}. */\n"
                f"static inline {type_name} {self.c_name}(float value)\n{{\n"
                f"    float raw = {raw};\n"
                f"    {type_name} result = {_int(zero, type_name)};\n"
                f"    if ((raw > {_float(lo)}) && (raw < {_float(hi)})) {{\n"
                f"        result = ({type_name})ROUNDF(raw);\n"
                f"    }} else if (raw >= {_float(hi)}) {{\n"
                f"        result = {_int(hi, type_name)};\n"
                f"    }} else if (raw <= {_float(lo)}) {{\n"
                f"        result = {_int(lo, type_name)};\n"
                f"    }} else {{\n"
                f"        /* NaN */\n"
                f"    }}\n"
                f"    return result;\n}}\n")


def _raw(signal: Signal, value: float) -> int:
    return round((value - signal.offset) / signal.scale)


def _number(value: float) -> str:
    return f"{value:g}"


def _float(raw: int) -> str:
    return f"{raw}.0f"


def _int(raw: int, type_name: str) -> str:
    if type_name.startswith("uint"):
        return f"{raw}u"
    return f"({raw})" if raw < 0 else str(raw)


def used_codec_identifiers(prefix: str, sources: Iterable[str]) -> set[str]:
    """The ``<prefix>_*`` identifiers the given C texts mention (functions, types, macros)."""
    upper = prefix.upper()
    return {word for text in sources for word in _IDENTIFIER.findall(text)
            if word.startswith((f"{prefix}_", f"{upper}_"))}


def codec_sources(db: Database, name: str, used: set[str]) -> tuple[str, str]:
    """``<name>_can.h`` and ``<name>_can.c`` from the DBC, generated by cantools.

    Parameters
    ----------
    db : Database
        The parsed ``<name>.dbc``.
    name : str
        Config name; the codec prefix is ``<name>_can``.
    used : set of str
        The codec identifiers the application calls or names
        (:func:`used_codec_identifiers` of ``<name>_app.c``); everything else is left out.

    Returns
    -------
    tuple of str
        Header and source text, after the fixes listed in the module docstring.

    Raises
    ------
    CantoolsOutputError
        If a fix does not find what it replaces (cantools' output changed), or the
        application uses a function cantools did not generate.
    """
    prefix = f"{name}_can"
    if any(signal.length > 32 for message in db.messages for signal in message.signals):
        raise CantoolsOutputError("a signal is wider than 32 bits")
    header, source, _, _ = generate(db, prefix, f"{prefix}.h", f"{prefix}.c",
                                    f"{prefix}_fuzzer.c", floating_point_numbers=True,
                                    use_float=True, node_name=NODE_OBSERVER, use_round=True)
    stamp = r"(generated by cantools version [0-9.]+)[^\n]*\."
    note = (rf"\1 from {name}.dbc, with the embedded-rule fixes of tflm-codegen"
            " (codegen/emit/can_codecs.py): only the functions the application calls.")
    header = _sub(stamp, note, header, "generation date")
    source = _sub(stamp, note, source, "generation date")
    source = _sub(r"#include <math.h>\n", "", source, "math.h include")
    source = _sub(r"#include <string.h>\n", "", source, "string.h include")
    source = _sub(r"( *)memset\(&dst_p\[0\], 0, (\d+)\);\n",
                  lambda m: "".join(f"{m.group(1)}dst_p[{i}] = 0u;\n"
                                    for i in range(int(m.group(2)))), source, "pack memset")
    source = _sub(r"\(1u << (\d+)\)", lambda m: f"0x{1 << int(m.group(1)):X}u", source,
                  "sign bit shift")
    error = f"{prefix.upper()}_EINVAL"
    source = _sub(r"\bEINVAL\b", error, source, "EINVAL")
    header = _sub(r"#ifndef EINVAL\n#    define EINVAL 22\n#endif\n",
                  f"/* Error code of a too short buffer (returned negated). */\n"
                  f"#define {error} 22\n", header, "EINVAL definition")
    functions = {m.group("name"): m for m in _FUNCTION.finditer(source)}
    missing = sorted(n for n in used if n.startswith(f"{prefix}_") and n.endswith(
        ("_pack", "_unpack", "_decode", "_encode", "_is_in_range")) and n not in functions)
    if missing:
        raise CantoolsOutputError(f"cantools generated no {', '.join(missing)}")
    frame_level = {n for n in used if n in functions and n.endswith(("_pack", "_unpack"))}
    inline = sorted(n for n in used if n in functions and n not in frame_level)
    source = _keep_source(source, functions, frame_level)
    header = _keep_header(header, frame_level, _inline_block(db, prefix, functions, inline))
    header = _drop_unused_macros(header, used | used_codec_identifiers(prefix, [source]))
    if re.search(r"\bmemset\b|\bdouble\b|\buint64_t\b", source + header):
        raise CantoolsOutputError("memset, double or uint64_t left in the codecs")
    return header, source


def _keep_source(source: str, functions: dict[str, re.Match[str]], keep: set[str]) -> str:
    """Drop the functions not in ``keep`` and the shift helpers they do not call; the kept
    helpers get MISRA-clean bodies."""
    kept_text = "".join(functions[n].group(0) for n in keep)
    pieces, position = [], 0
    for name, match in functions.items():
        pieces.append(source[position:match.start()])
        position = match.end()
        helper = re.fullmatch(r"(pack|unpack)_(left|right)_shift_u(8|16|32)", name)
        if helper and re.search(rf"\b{name}\(", kept_text):
            body = _SHIFT_BODIES[helper.group(1), helper.group(2)].format(bits=helper.group(3))
            pieces.append(f"{match.group('head')}\n{{\n    return {body};\n}}\n")
        elif name in keep:
            pieces.append(match.group(0))
        else:
            pieces.append("\0")
    pieces.append(source[position:])
    text = "".join(pieces)
    text = re.sub(r"\0\n?", "", text)
    return re.sub(r"\n{3,}", "\n\n", text)


def _inline_block(db: Database, prefix: str, functions: dict[str, re.Match[str]],
                  inline: list[str]) -> str:
    """The signal functions the application calls, as ``static inline`` definitions."""
    encoders = {}
    for message in db.messages:
        for signal in message.signals:
            c_name = (f"{prefix}_{camel_to_snake_case(message.name)}_"
                      f"{camel_to_snake_case(signal.name)}_encode")
            encoders[c_name] = _Encoder(c_name, signal)
    parts = []
    for name in inline:
        if name.endswith("_encode"):
            parts.append(encoders[name].text().replace("ROUNDF(", f"{prefix}_roundf("))
        else:
            match = functions[name]
            parts.append(f"static inline {match.group('head')}\n{{\n{match.group('body')}}}\n")
    rounding = _ROUNDF.format(prefix=prefix) if any(n.endswith("_encode") for n in inline) else ""
    return ("/* The signal conversions the application calls (static inline: internal linkage,\n"
            " * compiled only where used). */\n\n" + rounding + "\n".join(parts))


def _keep_header(header: str, keep: set[str], inline_block: str) -> str:
    """Keep the prototypes in ``keep``; the inline definitions go after the last one."""
    def replace(match: re.Match[str]) -> str:
        return match.group(0) if match.group("name") in keep else ""

    header = _PROTOTYPE.sub(replace, header)
    marker = "\n#ifdef __cplusplus\n}\n#endif\n"
    if marker not in header:
        raise CantoolsOutputError("cantools output changed: no closing extern \"C\" found")
    head, tail = header.rsplit(marker, 1)
    return head.rstrip("\n") + "\n\n" + inline_block + marker + tail


def _drop_unused_macros(header: str, used: set[str]) -> str:
    """Drop ``#define`` lines of macros nothing uses, and section comments left empty."""
    guard = re.search(r"#ifndef (\w+)\n#define \1\n", header)
    keep = used | ({guard.group(1)} if guard else set())
    lines = []
    for line in header.splitlines(keepends=True):
        macro = re.match(r"#define (\w+)", line)
        if macro and macro.group(1) not in keep:
            continue
        lines.append(line)
    text = "".join(lines)
    text = re.sub(r"/\* [^\n]*\. \*/\n(?=\n)", "", text)
    return re.sub(r"\n{3,}", "\n\n", text)

"""The ``name:`` key: the prefix of every generated file, C identifier, macro and target.

``name: tflm`` gives ``tflm.h``, ``tflm_step``, ``TFLM_APP_TIMEOUT_US``, the CMake target
``tflm`` and the CasADi functions ``tflm_casadi_step`` …; so a name must make every one of
them valid, portable and MISRA-clean (:func:`check_name`):

* ``[a-z]``, then lowercase letters, digits and single underscores, not ending in one
  (CasADi refuses a function name with ``__``; C++ reserves it);
* at most :data:`NAME_MAX` characters: the generated external identifiers
  (``<name>_can_estimate1_pack``, ``<name>_can_estimate2_pack`` …) then differ within
  their first 31 characters (MISRA C:2012 Rule 5.1; C99's significant length);
* not the name of a standard C (C11), POSIX or C library header (``<name>.h`` in the
  output folder would shadow it through ``-I OUT``), nor a C keyword, nor a target CMake
  reserves;
* not in a name space the C standard reserves to its library (C99 7.26): functions
  ``is``, ``to``, ``str``, ``mem``, ``wcs`` + a lowercase letter; macros ``E`` + a digit or
  an uppercase letter, ``SIG`` + an uppercase letter or ``_``, ``LC_`` + an uppercase
  letter, ``FE_`` + an uppercase letter, ``PRI``/``SCN`` + ``X`` or a lowercase letter
  (the macros are ``<NAME>_…``, so ``lc`` gives ``LC_APP_…``).
"""

from __future__ import annotations

import re

from tflm_codegen.errors import ConfigError

__all__ = ["NAME_MAX", "RESERVED_HEADERS", "check_name"]

NAME_MAX = 17
"""Longest name: ``tests/toolchain`` checks the external identifiers' 31-character rule."""

_PATTERN = re.compile(r"[a-z](?:_?[a-z0-9])*")

RESERVED_HEADERS = frozenset(("assert", "complex", "ctype", "errno", "fenv", "float", "inttypes",
                              "iso646", "limits", "locale", "math", "setjmp", "signal", "stdalign",
                              "stdarg", "stdatomic", "stdbool", "stddef", "stdint", "stdio",
                              "stdlib", "stdnoreturn", "string", "tgmath", "threads", "time",
                              "uchar", "wchar", "wctype", "aio", "cpio", "dirent", "dlfcn", "fcntl",
                              "fmtmsg", "fnmatch", "ftw", "glob", "grp", "iconv", "langinfo",
                              "libgen", "monetary", "mqueue", "ndbm", "netdb", "nl_types", "poll",
                              "pthread", "pwd", "regex", "sched", "search", "semaphore", "spawn",
                              "strings", "stropts", "syslog", "tar", "termios", "trace", "ulimit",
                              "unistd", "utime", "utmpx", "wordexp", "alloca", "endian", "features",
                              "malloc", "memory", "getopt", "err", "error", "paths", "ieeefp",
                              "newlib", "reent"))
"""Header names ``<x.h>`` a name may not take: C11, POSIX.1-2017 and those that glibc's
and newlib's own headers include without a folder (``features.h``, ``endian.h`` …)."""

_KEYWORDS = frozenset(("auto", "break", "case", "char", "const", "continue", "default", "do",
                       "double", "else", "enum", "extern", "float", "for", "goto", "if", "inline",
                       "int", "long", "register", "restrict", "return", "short", "signed", "sizeof",
                       "static", "struct", "switch", "typedef", "union", "unsigned", "void",
                       "volatile", "while"))

_CMAKE_TARGETS = frozenset(("all", "clean", "depend", "edit_cache", "help", "install",
                            "list_install_components", "package", "package_source", "preinstall",
                            "rebuild_cache", "test"))

_RESERVED_PREFIX = re.compile(r"(?:is|to|str|mem|wcs)[a-z]|e[a-z0-9]|sig|(?:lc|fe)(?:_|$)|"
                              r"prix|scnx")
"""Names whose functions (``<name>_…``) or macros (``<NAME>_…``) C99 7.26 reserves."""


def check_name(name: str) -> None:
    """Raise :class:`ConfigError` on ``name`` when it would break the generated output."""
    allowed = (f"[a-z] then lowercase letters, digits and single underscores, at most "
               f"{NAME_MAX} characters, no standard header, C keyword, CMake target or "
               "name space the C library reserves, is allowed")
    if not _PATTERN.fullmatch(name):
        raise ConfigError("name", f"{name!r} is not a C identifier prefix", allowed)
    if len(name) > NAME_MAX:
        raise ConfigError("name", f"{name!r} has {len(name)} characters: the generated "
                          "external identifiers would not differ within 31 (MISRA C "
                          "Rule 5.1)", allowed)
    for names, what in ((RESERVED_HEADERS, f"a standard header (<{name}.h> would be "
                         "shadowed)"), (_KEYWORDS, "a C keyword"),
                        (_CMAKE_TARGETS, "a target CMake reserves")):
        if name in names:
            raise ConfigError("name", f"{name!r} is {what}", allowed)
    if _RESERVED_PREFIX.match(name):
        raise ConfigError("name", f"{name!r} starts a name space the C standard reserves "
                          f"to its library ({name}_… or {name.upper()}_…, C99 7.26)", allowed)

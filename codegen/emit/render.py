"""Rendering of the templates of ``templates/`` with Jinja2.

One :class:`jinja2.Environment` loads every template from the package data
(:func:`tflm_codegen.emit.resources.template_dir`). Its settings keep C and Make text as
written: ``${{ value }}`` inserts a value (not Jinja's default ``{{ }}``, which a C
initializer ``= {{{ x }}}`` would break), ``{% for %}``/``{% if %}`` on a line of their own
leave no line behind (``trim_blocks``, ``lstrip_blocks``), the last newline of a file is
kept, nothing is escaped, and ``$(VAR)`` or ``${VAR}`` of Make and CMake are plain text.
A name the context does not hold fails the rendering (:class:`jinja2.StrictUndefined`).
"""

from __future__ import annotations

from collections.abc import Mapping
from functools import cache
from typing import Any

import jinja2

from tflm_codegen.emit.resources import template_dir
from tflm_codegen.errors import TflmError

__all__ = ["VARIABLE_END", "VARIABLE_START", "TemplateError", "environment", "render"]

VARIABLE_START = "${{"
"""Start of a value in a template; no C, Make or CMake text holds it."""

VARIABLE_END = "}}"
"""End of a value in a template."""


class TemplateError(TflmError, LookupError):
    """A template names a value its context does not hold, or does not parse."""


@cache
def environment() -> jinja2.Environment:
    """The Jinja2 environment of the package's templates (one per process)."""
    return jinja2.Environment(
        loader=jinja2.FileSystemLoader(template_dir(), encoding="utf-8"),
        variable_start_string=VARIABLE_START,
        variable_end_string=VARIABLE_END,
        undefined=jinja2.StrictUndefined,
        keep_trailing_newline=True,
        trim_blocks=True,
        lstrip_blocks=True,
        autoescape=False,
        auto_reload=False,
    )


def render(template: str, context: Mapping[str, Any]) -> str:
    """Text of ``template`` (a path relative to ``templates/``) rendered with ``context``.

    Parameters
    ----------
    template : str
        E.g. ``"app.in.c"`` or ``"ports/host/replay.in.c"``.
    context : mapping of str to object
        The values the template names: strings, and the view-model objects it loops over.

    Returns
    -------
    str
        The rendered text, newlines as in the template.

    Raises
    ------
    TemplateError
        ``template`` uses a name (or attribute) that ``context`` lacks, or is not valid
        Jinja2; the message names the template, its line and the missing name.
    """
    try:
        compiled = environment().get_template(template)
    except jinja2.TemplateSyntaxError as error:
        raise TemplateError(f"template {template}, line {error.lineno}: "
                            f"{error.message}") from error
    try:
        return compiled.render(context)
    except jinja2.UndefinedError as error:
        line = _template_line(error, compiled.filename)
        raise TemplateError(f"template {template}{line}: {error.message}") from error


def _template_line(error: BaseException, filename: str | None) -> str:
    """``", line N"`` of the innermost traceback entry in the template file, or ``""``.

    Jinja2 rewrites a rendering error's traceback so that the template's entries carry
    its file name and line.
    """
    traceback = error.__traceback__
    line = ""
    while traceback is not None:
        if filename is not None and traceback.tb_frame.f_code.co_filename == filename:
            line = f", line {traceback.tb_lineno}"
        traceback = traceback.tb_next
    return line

"""Where the C templates live: package data when installed, ``templates/`` in a checkout."""

from __future__ import annotations

from pathlib import Path

__all__ = ["template_dir"]


def template_dir() -> Path:
    """Folder of the C templates and ports.

    A wheel installs ``templates/`` as the package data ``tflm_codegen/templates``; in an
    editable install from a source checkout it is the top-level ``templates/`` beside the
    ``codegen/`` folder of the package.
    """
    package = Path(__file__).resolve().parents[1]
    for folder in (package / "templates", package.parent / "templates"):
        if folder.is_dir():
            return folder
    raise FileNotFoundError(f"no templates folder beside {package}")

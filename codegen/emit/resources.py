"""Where the package data lives: installed beside the modules, top-level folders in a checkout.

A wheel installs ``templates/`` as ``tflm_codegen/templates`` and ``examples/`` as
``tflm_codegen/examples``; in an editable install from a source checkout they are the
top-level ``templates/`` and ``examples/`` beside the ``codegen/`` folder of the package.
"""

from __future__ import annotations

from pathlib import Path

__all__ = ["STARTING_CONFIG", "example_dir", "template_dir"]

STARTING_CONFIG = "paper_table1.yaml"
"""The shipped example that ``tflm-codegen init`` writes: the recommended starting point."""


def _data_dir(name: str) -> Path:
    package = Path(__file__).resolve().parents[1]
    for folder in (package / name, package.parent / name):
        if folder.is_dir():
            return folder
    raise FileNotFoundError(f"no {name} folder beside {package}")


def template_dir() -> Path:
    """Folder of the C templates and ports."""
    return _data_dir("templates")


def example_dir() -> Path:
    """Folder of the shipped example configs (``examples/`` of the checkout)."""
    return _data_dir("examples")

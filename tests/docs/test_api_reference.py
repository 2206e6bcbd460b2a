"""docs/api.md's reference is the rendering of tflm_codegen.api's docstrings
(docs/render_api.py), and every public name of the API is documented there."""

from __future__ import annotations

import importlib.util
import inspect
import subprocess
import sys
from pathlib import Path
from types import ModuleType

import pytest

from tflm_codegen import api

ROOT = Path(__file__).resolve().parents[2]
DOC = ROOT / "docs" / "api.md"


def _renderer() -> ModuleType:
    spec = importlib.util.spec_from_file_location("render_api", ROOT / "docs" / "render_api.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_reference_is_the_rendering_of_the_docstrings() -> None:
    render = _renderer()
    current = DOC.read_text(encoding="utf-8")
    assert current == render.rendered_document(current, api), \
        "docs/api.md is out of date: run python3 docs/render_api.py"


def test_a_changed_docstring_makes_the_reference_stale(monkeypatch: pytest.MonkeyPatch) -> None:
    render = _renderer()
    current = DOC.read_text(encoding="utf-8")
    monkeypatch.setattr(api.check, "__doc__", "Another summary.\n")
    rendered = render.rendered_document(current, api)
    assert rendered != current and "Another summary." in rendered


def test_the_check_mode_fails_on_a_stale_file(tmp_path: Path) -> None:
    """``render_api.py --check`` exits 1 on a reference that differs (the copy's rendering
    part is emptied), 0 on the committed file."""
    copy = tmp_path / "docs"
    copy.mkdir()
    script = copy / "render_api.py"
    script.write_text((ROOT / "docs" / "render_api.py").read_text(encoding="utf-8"))
    render = _renderer()
    text = DOC.read_text(encoding="utf-8")
    start, end = text.index(render.START), text.index(render.END)
    (copy / "api.md").write_text(text[:start] + render.START + "\n" + text[end:],
                                 encoding="utf-8")
    stale = subprocess.run([sys.executable, str(script), "--check"], capture_output=True,
                           text=True, check=False)
    assert stale.returncode == 1 and "differs from the docstrings" in stale.stderr
    fresh = subprocess.run([sys.executable, str(ROOT / "docs" / "render_api.py"), "--check"],
                           capture_output=True, text=True, check=False)
    assert fresh.returncode == 0, fresh.stderr


@pytest.mark.parametrize("name", api.__all__)
def test_every_public_name_is_documented(name: str) -> None:
    """A heading per name, and every parameter of a function in its Parameters section."""
    text = DOC.read_text(encoding="utf-8")
    obj = getattr(api, name)
    assert f"### `{name}`" in text or f"### class `{name}`" in text
    if inspect.isfunction(obj):
        doc = inspect.getdoc(obj) or ""
        for parameter in inspect.signature(obj).parameters:
            assert f"\n{parameter} :" in doc, f"{name}: parameter {parameter} undocumented"

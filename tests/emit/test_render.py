"""The templates' engine (tflm_codegen.emit.render): strict names, text kept as written."""

from __future__ import annotations

from pathlib import Path

import pytest

from tflm_codegen.config.document import Config
from tflm_codegen.design.observer import ObserverDesign
from tflm_codegen.emit import pipeline
from tflm_codegen.emit.render import TemplateError, environment, render
from tflm_codegen.emit.resources import template_dir
from tflm_codegen.errors import TflmError

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / "examples" / "paper_table1.yaml"


def test_a_name_missing_from_the_context_fails_generation_and_writes_nothing(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    full = pipeline.render_context

    def without_nx(config: Config, design: ObserverDesign) -> dict[str, object]:
        context = full(config, design)
        del context["nx"]
        return context

    monkeypatch.setattr(pipeline, "render_context", without_nx)
    out = tmp_path / "tflm"
    with pytest.raises(TflmError, match=r"^template observer\.in\.h, line \d+: 'nx' is "
                                        r"undefined$"):
        pipeline.generate(EXAMPLE, out)
    assert not out.exists()


def test_a_missing_attribute_of_a_view_model_object_is_an_error() -> None:
    with pytest.raises(TemplateError, match=r"^template ports/fuzz/rx_fuzzer\.in\.c, line "
                                            r"\d+: .*has no attribute 'id_hex'$"):
        render("ports/fuzz/rx_fuzzer.in.c",
               {"name": "x", "NAME": "X", "generator": "g", "rx_frames": [object()]})


def test_make_and_cmake_variables_are_plain_text() -> None:
    context = {"name": "obs", "NAME": "OBS", "generator": "g"}
    make = render("build.in.mk", context)
    cmake = render("CMakeLists.in.txt", context)
    assert "OBS_SRCS := $(OBS_DIR)/obs.c $(OBS_DIR)/obs_casadi.c\n" in make
    assert "$$" not in make
    assert "${CMAKE_CURRENT_SOURCE_DIR}" in cmake and "${OBS_BM_RUNTIME}" in cmake


def test_every_template_parses_and_keeps_its_last_newline() -> None:
    templates = sorted(p.relative_to(template_dir()).as_posix()
                       for p in template_dir().rglob("*.in.*"))
    assert {t for t, _ in pipeline.TEMPLATES} == set(templates)
    for name in templates:
        environment().get_template(name)      # raises TemplateSyntaxError otherwise
    rendered = render("ports/host/replay.in.c", {"name": "x", "NAME": "X", "generator": "g"})
    assert rendered.endswith("}\n") and not rendered.endswith("\n\n")

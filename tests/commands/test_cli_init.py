"""``tflm-codegen init``: the shipped example as a starting config, never over a user's file."""

from __future__ import annotations

from pathlib import Path

import pytest

from tflm_codegen.cli import main
from tflm_codegen.config.document import load_config
from tflm_codegen.emit.output import MANIFEST

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "paper_table1.yaml"


def test_init_writes_the_shipped_example_verbatim(tmp_path: Path,
                                                  monkeypatch: pytest.MonkeyPatch,
                                                  capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.chdir(tmp_path)
    assert main(["init"]) == 0
    assert (tmp_path / "gains.yaml").read_bytes() == EXAMPLE.read_bytes()
    assert capsys.readouterr().out.startswith("wrote gains.yaml (the arm of the paper's Table 1")
    assert load_config(tmp_path / "gains.yaml").plant.length == load_config(EXAMPLE).plant.length
    assert main(["init", "arms/axis2.yaml"]) == 0
    assert (tmp_path / "arms" / "axis2.yaml").read_bytes() == EXAMPLE.read_bytes()
    assert sorted(p.name for p in tmp_path.rglob("*")) == ["arms", "axis2.yaml", "gains.yaml"]
    assert not list(tmp_path.rglob(MANIFEST)), "the config is the user's, not a generated file"


@pytest.mark.parametrize(("setup", "expected"), [
    ("file", "error: PATH: {path} exists; a new file path is allowed (or --force to overwrite it)"),
    ("folder", "error: PATH: {path} is a folder; a file path is allowed"),
])
def test_init_refuses_an_existing_path(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                       setup: str, expected: str) -> None:
    path = tmp_path / "gains.yaml"
    if setup == "file":
        path.write_text("my arm\n")
    else:
        path.mkdir()
    assert main(["init", str(path)]) == 2
    captured = capsys.readouterr()
    assert captured.err == expected.replace("{path}", str(path)) + "\n" and captured.out == ""
    assert (path.read_text() == "my arm\n") if setup == "file" else path.is_dir()


def test_init_force_overwrites(tmp_path: Path) -> None:
    path = tmp_path / "gains.yaml"
    path.write_text("my arm\n")
    assert main(["init", str(path), "--force"]) == 0
    assert path.read_bytes() == EXAMPLE.read_bytes()

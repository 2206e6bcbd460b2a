"""Generating with an untested CasADi or cantools release stops at the start, with one line."""

from __future__ import annotations

from pathlib import Path

import pytest

from tflm_codegen.cli import main
from tflm_codegen.emit import versions

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "paper_table1.yaml"


@pytest.mark.parametrize(("distribution", "release"), [
    ("casadi", "3.9.0"), ("casadi", "3.9.0rc1"), ("casadi", "3.6.7"), ("cantools", "46.0.0"),
    ("cantools", "44.1.0")])
@pytest.mark.parametrize("command", [["generate"], ["hil", "--lane", "inproc"]])
def test_an_untested_release_is_refused_before_generating(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str],
        distribution: str, release: str, command: list[str]) -> None:
    monkeypatch.setattr(versions, "version", lambda name: release if name == distribution
                        else versions.SUPPORTED[name][0])  # the other one: a tested release
    monkeypatch.delenv(versions.OVERRIDE_ENV, raising=False)
    out = tmp_path / "out"
    assert main([*command, str(EXAMPLE), "-o", str(out)]) == 2
    captured = capsys.readouterr()
    wanted = versions.requirement(distribution)
    assert captured.err == (f"error: {distribution} {release}: untested release (the emitter "
                            f"parses the C it generates); {wanted} is allowed: pip install "
                            f"'{wanted}', or TFLM_CODEGEN_UNTESTED_GENERATORS=1 to try it\n")
    assert captured.out == "" and not out.exists()
    monkeypatch.setenv(versions.OVERRIDE_ENV, "1")
    versions.check_generator_versions()


def test_the_installed_releases_are_supported() -> None:
    versions.check_generator_versions()

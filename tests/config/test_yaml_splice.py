"""Text edits of a config that keep everything else as written (tflm_codegen.config.yaml_splice)."""

from __future__ import annotations

from pathlib import Path

from tflm_codegen.config.document import parse_config
from tflm_codegen.config.yaml_loader import load_yaml
from tflm_codegen.config.yaml_splice import without_key

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "paper_table1.yaml"


def test_without_key_drops_the_block_and_its_comments_and_keeps_the_rest(tmp_path: Path) -> None:
    text = EXAMPLE.read_text(encoding="utf-8")
    cut = without_key(text, "observer", "schedule")
    removed = [line for line in text.splitlines() if line not in cut.splitlines()]
    assert removed[0].startswith("  schedule:") and removed[-1].lstrip().startswith("#")
    assert all(line.startswith("    ") or line.startswith("  schedule:") for line in removed)
    (tmp_path / "cut.yaml").write_text(cut, encoding="utf-8")
    before, after = load_yaml(EXAMPLE), load_yaml(tmp_path / "cut.yaml")
    del before["observer"]["schedule"]
    assert after == before                                  # nothing else changed
    assert parse_config(after).observer.schedule is None
    assert "197e9" in cut and cut.startswith(text[:200])   # spellings and comments kept
    flow = "observer: {a: 1}\nplant:\n  x: 1\n  y:      # the y\n    - 2\n  # about z\n  z: 3\n"
    assert without_key(flow, "plant", "y") == ("observer: {a: 1}\nplant:\n  x: 1\n"
                                               "  # about z\n  z: 3\n")

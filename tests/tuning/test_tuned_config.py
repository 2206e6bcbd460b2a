"""The tuned gains file keeps the user's config: only the tuned values and one comment block
change (tflm_codegen.tuning.tuned_config)."""

from __future__ import annotations

import difflib
from pathlib import Path
from types import SimpleNamespace

import pytest

from tflm_codegen.config.document import parse_config
from tflm_codegen.config.observer import KalmanConfig
from tflm_codegen.config.yaml_loader import parse_yaml
from tflm_codegen.tuning.tuned_config import tuned_document, tuned_yaml

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / "examples" / "paper_table1.yaml"
PAPER = ROOT / "examples" / "paper_section4.yaml"
KALMAN = SimpleNamespace(K_e=None, K_p=None,
                         kalman=KalmanConfig(force=1.5e-3, modes=(0.5, 0.0213),
                                             force_drift=3.25))
GAINS = SimpleNamespace(K_e=[1.5, -2.25, 3.0, 4e-7], K_p=[-1999.5, 2000.25, 1e3, 0.5],
                        kalman=None)
COMMENTS = ["Tuned gains written by tflm-codegen 0.1.0:", "  J = 0.35 (a test)"]


def _tuned(text: str, result: SimpleNamespace, comments: list[str] = COMMENTS) -> str:
    return tuned_yaml(text, parse_yaml(text), result, comments)


def _changes(before: str, after: str) -> tuple[list[str], list[str]]:
    """Lines removed from and added to ``before``."""
    diff = list(difflib.ndiff(before.splitlines(), after.splitlines()))
    return ([line[2:] for line in diff if line.startswith("- ")],
            [line[2:] for line in diff if line.startswith("+ ")])


def test_the_shipped_example_changes_only_in_the_weights_and_the_comment_block() -> None:
    text = EXAMPLE.read_text()
    tuned = _tuned(text, KALMAN)
    removed, added = _changes(text, tuned)
    assert [line.split(":")[0].strip() for line in removed] == ["force", "modes",
                                                                "force_drift"]
    assert added == ["# Tuned gains written by tflm-codegen 0.1.0:", "#   J = 0.35 (a test)",
                     "",
                     "    force: 0.0015                    # white force on the slider, "
                     "N/sqrt(Hz)",
                     "    modes: [0.5, 0.0213]  # white tip accel. per mode, m/s^2/sqrt(Hz)",
                     "    force_drift: 3.25                 # random walk of d, N/s/sqrt(Hz)"]
    assert "youngs_modulus: 197e9" in tuned              # the user's spelling stays
    config = parse_config(parse_yaml(tuned))
    assert config.observer.kalman == KALMAN.kalman       # bit for bit
    assert config.config_hash != parse_config(parse_yaml(text)).config_hash


def test_the_paper_route_gets_k_e_in_riccatis_place_and_the_tuned_k_p() -> None:
    text = PAPER.read_text()
    tuned = _tuned(text, GAINS)
    removed, added = _changes(text, tuned)
    assert removed[0].strip() == "riccati:" and removed[-1].startswith("  K_p: ")
    assert added[3:] == ["  K_e: [1.5, -2.25, 3.0, 4e-07]",
                         "  K_p: [-1999.5, 2000.25, 1000.0, 0.5]"]
    observer = parse_yaml(tuned)["observer"]
    assert "riccati" not in observer
    assert observer["K_e"] == GAINS.K_e and observer["K_p"] == GAINS.K_p


@pytest.mark.parametrize("observer", [
    # block style, K_p missing: a line of its own after the last entry (past its comment)
    "observer:\n  sample_time: 0.001   # s\n  points: [0.4]\n  K_e: [1, 2, 3, 4]  # mine\n",
    # flow style
    "observer: {sample_time: 0.001, points: [0.4], K_e: [1, 2, 3, 4]}\n",
])
def test_a_missing_k_p_is_added_in_the_users_style(observer: str) -> None:
    text = "name: arm\n" + observer + "tuning: {search: K_p}  # last\n"
    tuned = _tuned(text, GAINS)
    assert parse_yaml(tuned) == tuned_document(parse_yaml(text), GAINS)
    assert "# mine" in tuned or "{" in observer
    assert tuned.endswith("tuning: {search: K_p}  # last\n")


def test_a_retune_replaces_the_earlier_comment_block() -> None:
    text = EXAMPLE.read_text()
    once = _tuned(text, KALMAN)
    twice = _tuned(once, KALMAN, ["Tuned gains written by tflm-codegen 0.1.0:", "  J = 0.3"])
    removed, added = _changes(once, twice)
    assert (removed, added) == (["#   J = 0.35 (a test)"], ["#   J = 0.3"])


def test_a_line_break_in_a_comment_cannot_add_a_key() -> None:
    tuned = _tuned(EXAMPLE.read_text(), KALMAN,
                   ["Tuned gains written by tflm-codegen 0.1.0:", "path a\ncan: {timeout_ms: 1}"])
    assert "can" not in parse_yaml(tuned)

"""The command line reads its subcommands from the entry-point group, in help order."""

from __future__ import annotations

from importlib.metadata import EntryPoint

import pytest

from tflm_codegen import cli
from tflm_codegen.cli import main

ORDER = ["init", "generate", "check", "tune", "report", "hil", "replay"]


def test_every_subcommand_is_registered_in_help_order() -> None:
    assert [ep.name for ep in cli._commands()] == ORDER


def test_missing_entry_points_are_a_one_line_error(monkeypatch: pytest.MonkeyPatch,
                                                   capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.setattr(cli, "entry_points", lambda group: [])
    assert cli.main(["check", "x.yaml"]) == 2
    err = capsys.readouterr().err
    assert err == ("error: no subcommands registered (entry-point group tflm_codegen.commands "
                   "is empty); reinstall tflm-codegen\n")


def test_an_unloadable_subcommand_is_a_one_line_error(monkeypatch: pytest.MonkeyPatch,
                                                      capsys: pytest.CaptureFixture[str]) -> None:
    broken = EntryPoint("check", "tflm_codegen.commands.no_such_module", cli.ENTRY_POINT_GROUP)
    monkeypatch.setattr(cli, "entry_points", lambda group: [broken])
    assert cli.main(["--help"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: subcommand check cannot be loaded "
                          "(tflm_codegen.commands.no_such_module: ")
    assert err.endswith("); reinstall tflm-codegen\n") and err.count("\n") == 1


@pytest.mark.parametrize(("argv", "expected"), [
    (["check"], "error: tflm-codegen check: the following arguments are required: config; "
                "see tflm-codegen check --help"),
    (["hil"], "error: tflm-codegen hil: the following arguments are required: config; "
              "see tflm-codegen hil --help"),
    (["check", "a.yaml", "b.yaml"], "error: tflm-codegen: unrecognized arguments: b.yaml; "
                                    "see tflm-codegen --help"),
    ([], "error: a COMMAND is required; one of init, generate, check, tune, report, hil, "
         "replay (see tflm-codegen --help)"),
])
def test_usage_errors_are_one_line(capsys: pytest.CaptureFixture[str], argv: list[str],
                                   expected: str) -> None:
    """argparse printed the usage and an error line (up to 11 lines for hil) before."""
    try:
        status = main(argv)
    except SystemExit as stop:              # argparse's own exit
        status = stop.code
    captured = capsys.readouterr()
    assert status == 2 and captured.out == ""
    assert captured.err.splitlines() == [expected]

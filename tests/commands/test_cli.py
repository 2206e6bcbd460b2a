"""The command line reads its subcommands from the entry-point group, in help order."""

from __future__ import annotations

from importlib.metadata import EntryPoint

import pytest

from tflm_codegen import cli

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

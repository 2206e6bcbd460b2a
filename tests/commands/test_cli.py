"""The command line reads its subcommands from the entry-point group, in help order."""

from __future__ import annotations

from importlib.metadata import EntryPoint

import pytest

from tflm_codegen import cli
from tflm_codegen.cli import main

ORDER = ["init", "generate", "check", "tune", "report", "hil", "replay", "identify", "frame"]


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
         "replay, identify, frame (see tflm-codegen --help)"),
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


HEAVY = ("numpy", "scipy", "casadi", "matplotlib", "dask", "cantools", "tqdm")
"""Packages whose import costs tenths of a second each (casadi, scipy: most of a second)."""

_PROBE = """
import contextlib, io, sys
from tflm_codegen.cli import main
with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
    try:
        status = main(sys.argv[1:])
    except SystemExit as exc:
        status = exc.code
print(status, ' '.join(sorted({m.split('.')[0] for m in sys.modules} & set(%r))))
"""


def _imports(tmp_path, *argv: str) -> tuple[int, set[str]]:
    """Exit status and the heavy packages imported by ``tflm-codegen ARGV``, in a fresh
    interpreter of this environment (the console script's)."""
    import subprocess
    import sys

    proc = subprocess.run([sys.executable, "-c", _PROBE % (HEAVY,), *argv], cwd=tmp_path,
                          capture_output=True, text=True, check=True)
    status, *loaded = proc.stdout.split()
    return int(status), set(loaded)


def test_help_and_version_import_no_heavy_package(tmp_path) -> None:
    """The subcommands import their machinery when they run, not to register (issue 17)."""
    for argv in (["--version"], ["--help"], ["check", "--help"], ["hil", "--help"]):
        assert _imports(tmp_path, *argv) == (0, set()), argv


@pytest.mark.parametrize("command", [["generate"], ["check"], ["tune"], ["report"], ["hil"],
                                     ["identify", "bad.yaml", "run.log"]], ids=lambda c: c[0])
def test_a_refused_config_costs_no_design_machinery(tmp_path, command: list[str]) -> None:
    """A config that does not parse is refused after the config reader (NumPy, YAML) alone:
    no SciPy, CasADi, Matplotlib, Dask or cantools."""
    (tmp_path / "bad.yaml").write_text("plant: [\n")
    status, loaded = _imports(tmp_path, *command[:1], "bad.yaml", *command[2:])
    assert status == 2
    assert loaded <= {"numpy"}, loaded

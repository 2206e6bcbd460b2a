"""The uml lane (tflm_codegen.firmware_sim.hil.uml): User-Mode Linux with kernel SocketCAN, set up
by the project.

Runs the vcan-marked suite inside UML through the command line and requires that it really
ran (a minimum number passed, none failed, errored or skipped), then checks the runner
itself: exit status, environment, working folder and output capture, set-up failures,
timeouts, and the installer's idempotence and error messages. Not vcan-marked: it runs on
any Debian host with apt-get (CI installs kmod and iproute2; the UML package is downloaded
into the cache by ``ensure_uml``).
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tflm_codegen.firmware_sim.hil import uml

ROOT = Path(__file__).resolve().parents[2]
needs_uml = pytest.mark.toolchain
"""Tests that boot User-Mode Linux (downloaded with apt-get, or a filled cache)."""
MIN_VCAN_PASSED = 6
"""Tests in tests/vcan that must pass inside UML (all of them: none may skip there)."""

_SUMMARY = re.compile(r"^=*\s*(\d+ \w+.*) in [\d.]+s", re.MULTILINE)


@pytest.fixture(scope="module")
def install() -> uml.UmlInstall:
    return uml.ensure_uml()


def _counts(output: str) -> dict[str, int]:
    """``{"passed": 6, "failed": 0, ...}`` from pytest's closing summary line."""
    found = _SUMMARY.findall(output)
    assert found, f"no pytest summary line in:\n{output}"
    counts = {word.rstrip("s") if word.startswith("error") else word: int(n)
              for n, word in re.findall(r"(\d+) (\w+)", found[-1])}
    return counts


def _cli(*args: str, cwd: Path = ROOT, timeout: float = 300) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "tflm_codegen.firmware_sim.hil.uml", *args],
                          cwd=cwd, capture_output=True, text=True, timeout=timeout, check=False)


@needs_uml
def test_vcan_suite_runs_inside_uml(install: uml.UmlInstall, tmp_path: Path) -> None:
    proc = _cli("--", sys.executable, "-m", "pytest", "-q", "-m", "vcan", "tests/vcan",
                "-p", "no:cacheprovider", f"--basetemp={tmp_path / 'inner'}")
    report = f"stdout:\n{proc.stdout}\nstderr:\n{proc.stderr}"
    assert proc.returncode == 0, report
    counts = _counts(proc.stdout)
    assert counts.get("passed", 0) >= MIN_VCAN_PASSED, report
    for bad in ("failed", "error", "skipped", "xfailed", "xpassed", "deselected"):
        assert counts.get(bad, 0) == 0, f"{bad} in the inner run:\n{report}"
    assert "vcan measurements" in proc.stdout, report
    print(proc.stdout[proc.stdout.find("vcan measurements"):])


@needs_uml
def test_cli_exit_status_propagates(install: uml.UmlInstall) -> None:
    proc = _cli("--", "sh", "-c", "exit 3")
    assert proc.returncode == 3, proc.stderr


@needs_uml
def test_environment_cwd_and_output(install: uml.UmlInstall, tmp_path: Path) -> None:
    value = "a b 'c' $d \"e\"\nsecond line"
    script = ('printf "%s\\n" "$TFLM_UML_PROBE"; pwd; echo to-stderr >&2; '
              'test -d /sys/class/net/vcan0 && echo vcan0-present')
    result = uml.run_in_uml(["sh", "-c", script], cwd=tmp_path, install=install,
                            env={**os.environ, "TFLM_UML_PROBE": value}, timeout=120)
    assert result.returncode == 0, result
    assert result.stdout == f"{value}\n{tmp_path}\nvcan0-present\n"
    assert result.stderr == "to-stderr\n"
    assert "Linux version" in result.console  # the kernel log is kept apart
    assert result.wall_time < 60


@needs_uml
def test_missing_working_folder_is_a_setup_error(install: uml.UmlInstall,
                                                 tmp_path: Path) -> None:
    with pytest.raises(uml.UmlError, match="setup step failed: cd "):
        uml.run_in_uml(["true"], cwd=tmp_path / "missing", install=install, timeout=120)


@needs_uml
def test_timeout_kills_the_guest(install: uml.UmlInstall) -> None:
    start = time.monotonic()
    with pytest.raises(uml.UmlError, match="did not finish within 4"):
        uml.run_in_uml(["sleep", "60"], install=install, timeout=4)
    assert time.monotonic() - start < 20


@needs_uml
def test_ensure_uml_is_idempotent(install: uml.UmlInstall,
                                  monkeypatch: pytest.MonkeyPatch) -> None:
    def no_subprocess(*args: object, **kwargs: object) -> None:
        raise AssertionError("ensure_uml ran a command on a filled cache")

    monkeypatch.setattr(subprocess, "run", no_subprocess)
    assert uml.ensure_uml(install.cache_dir) == install


def test_ensure_uml_names_the_missing_tool(tmp_path: Path,
                                           monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("PATH", str(tmp_path))  # no apt-get; modprobe, ip stay in /usr/sbin
    with pytest.raises(uml.UmlSetupError, match=r"apt-get not found.*Debian"):
        uml.ensure_uml(tmp_path / "cache")


def _fake_cache(cache: Path) -> Path:
    """A complete-looking install (kernel, a vcan module, a manifest) without apt."""
    root = cache / "root"
    modules = root / "usr/lib/uml/modules/6.1.0"
    (modules / "kernel").mkdir(parents=True)
    (modules / "modules.dep").write_text("")
    (modules / "kernel" / "vcan.ko").write_bytes(b"module")
    kernel = root / "usr/bin/linux.uml"
    kernel.parent.mkdir(parents=True)
    kernel.write_text("#!/bin/sh\n")
    kernel.chmod(0o755)
    record = {"sha256": uml.PACKAGE_SHA256, "files": uml._tree_hashes(root)}
    (root / uml._MARKER).write_text(json.dumps(record))
    return root


def test_a_changed_cache_file_is_refused(tmp_path: Path) -> None:
    """The cache is checked against its manifest on every use, not trusted by a marker."""
    root = _fake_cache(tmp_path / "cache")
    assert uml.ensure_uml(tmp_path / "cache").release == "6.1.0"
    (root / "usr/bin/linux.uml").write_text("#!/bin/sh\necho owned\n")
    with pytest.raises(uml.UmlSetupError, match=r"no longer matches the manifest.*linux\.uml"):
        uml.ensure_uml(tmp_path / "cache")


def test_a_cache_folder_others_can_write_is_refused(tmp_path: Path) -> None:
    _fake_cache(tmp_path / "cache")
    (tmp_path / "cache").chmod(0o777)
    with pytest.raises(uml.UmlSetupError, match="writable by other users"):
        uml.ensure_uml(tmp_path / "cache")


def test_a_package_of_another_checksum_is_refused(tmp_path: Path,
                                                  monkeypatch: pytest.MonkeyPatch) -> None:
    """The download is pinned by version, and the .deb it gives must have the pinned SHA-256
    before anything of it is unpacked."""
    commands = []

    def fake_run(cmd: list[str], **kwargs: object) -> subprocess.CompletedProcess[str]:
        commands.append(cmd)
        if cmd[:2] == ["apt-get", "download"]:
            Path(kwargs["cwd"], f"{uml.PACKAGE}_6.1um4+b13_amd64.deb").write_bytes(b"tampered")
        return subprocess.CompletedProcess(cmd, 0, "", "")

    monkeypatch.setattr(subprocess, "run", fake_run)
    with pytest.raises(uml.UmlSetupError, match=f"not the pinned {uml.PACKAGE_SHA256}"):
        uml.ensure_uml(tmp_path / "cache")
    assert commands == [["apt-get", "download", "-q",
                         f"{uml.PACKAGE}={uml.PACKAGE_VERSION}"]]
    assert not (tmp_path / "cache" / "root").exists()


def test_cache_under_dev_is_refused(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(uml.CACHE_ENV, "/dev/shm/tflm-uml")
    with pytest.raises(uml.UmlSetupError, match="UML mounts afresh"):
        uml.ensure_uml()


@needs_uml
def test_lane_choice_inside_uml_and_here(install: uml.UmlInstall) -> None:
    probe = "from tflm_codegen.firmware_sim.hil.uml import choose_lane; print(choose_lane())"
    result = uml.run_in_uml([sys.executable, "-c", probe], cwd=ROOT, install=install,
                            timeout=120)
    assert (result.returncode, result.stdout) == (0, "vcan\n"), result.stderr
    if not Path("/sys/class/net/vcan0").exists():
        assert not uml.kernel_has_vcan()
        assert uml.choose_lane() == "uml"
    assert not uml.kernel_has_vcan("tflm-no-such-if")


@needs_uml
def test_hil_uml_lane_from_the_installed_command_in_another_folder(
        install: uml.UmlInstall, tmp_path: Path) -> None:
    """``tflm-codegen hil --lane uml`` as a user runs it: the environment's console script,
    started from a folder that is not the checkout, with the config given by path."""
    command = Path(sys.executable).parent / "tflm-codegen"
    assert command.is_file(), f"no console script beside {sys.executable}"
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
    proc = subprocess.run([str(command), "hil", str(ROOT / "examples" / "paper_table1.yaml"),
                           "--lane", "uml", "--steps", "300", "-o", "hil"], cwd=tmp_path,
                          env=env, capture_output=True, text=True, timeout=600, check=False)
    report = f"stdout:\n{proc.stdout}\nstderr:\n{proc.stderr}"
    assert proc.returncode == 0, report
    notice = proc.stderr.splitlines()[0]
    assert notice.startswith("hil: the run goes inside User-Mode Linux"), report
    assert "--lane inproc (no kernel CAN) choose another lane" in notice
    summary = json.loads((tmp_path / "hil" / "summary.json").read_text())
    assert summary["lane"] == "uml" and summary["steps"] == 300, summary
    assert (tmp_path / "hil" / "firmware" / "tflm.h").is_file()
    assert (tmp_path / "hil" / "bus.log").stat().st_size > 0

"""The generator owns only the files it wrote (the ``.tflm-codegen-manifest`` of a folder).

Generating into a firmware project keeps the project's files, twice over; regeneration
replaces and removes exactly its own unchanged files; a file in the way is refused with
one ``error:`` line and nothing written.
"""

from __future__ import annotations

import subprocess
from pathlib import Path

import pytest

from tflm_codegen.cli import main
from tflm_codegen.emit import output
from tflm_codegen.emit.output import MANIFEST, read_manifest, write_files, write_folder
from tflm_codegen.errors import ConfigError

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / "examples" / "paper_table1.yaml"


def _tree(folder: Path) -> dict[str, bytes]:
    return {p.relative_to(folder).as_posix(): p.read_bytes()
            for p in sorted(folder.rglob("*")) if p.is_file()}


def _refused(capsys: pytest.CaptureFixture[str], argv: list[str]) -> str:
    assert main(argv) == 2
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), captured.err
    return lines[0]


def _project(folder: Path) -> dict[str, bytes]:
    """A firmware project's own files."""
    (folder / "src").mkdir(parents=True)
    (folder / "src" / "main.c").write_text("int main(void) { return 0; }\n")
    (folder / "notes.txt").write_text("my notes\n")
    return _tree(folder)


def test_a_firmware_project_folder_survives_generating_into_it_twice(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "fw"
    mine = _project(out)
    assert main([str(EXAMPLE), "-o", str(out)]) == 0
    first = _tree(out)
    assert main([str(EXAMPLE), "-o", str(out)]) == 0
    assert _tree(out) == first
    assert {k: first[k] for k in mine} == mine
    generated = set(first) - set(mine) - {MANIFEST}
    assert "tflm.h" in generated and "ports/host/tflm_replay.c" in generated
    assert set(read_manifest(out)) == generated
    check = subprocess.run(["sha256sum", "--quiet", "-c", MANIFEST], cwd=out,
                           capture_output=True, text=True, check=False)
    assert check.returncode == 0, check.stdout + check.stderr
    assert "wrote" in capsys.readouterr().out


def test_regeneration_removes_its_stale_files_only(tmp_path: Path) -> None:
    out = tmp_path / "fw"
    mine = _project(out)
    assert main([str(EXAMPLE), "-o", str(out)]) == 0
    renamed = tmp_path / "axis2.yaml"
    renamed.write_text(EXAMPLE.read_text().replace("name: tflm", "name: axis2"))
    assert main([str(renamed), "-o", str(out)]) == 0
    names = set(_tree(out))
    assert "axis2.h" in names and "ports/host/axis2_replay.c" in names
    assert not [n for n in names if "tflm" in n.replace(MANIFEST, "")]
    assert set(mine) <= names


def test_a_changed_generated_file_is_kept_and_refuses_its_regeneration(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "fw"
    assert main([str(EXAMPLE), "-o", str(out)]) == 0
    (out / "tflm_port.h").write_text("/* my port */\n")
    before = _tree(out)
    line = _refused(capsys, [str(EXAMPLE), "-o", str(out)])
    assert line.startswith(f"error: -o: {out / 'tflm_port.h'} is a file that tflm-codegen did "
                           "not write (or changed since;"), line
    assert line.endswith("(move that one away, or choose another folder)")
    assert _tree(out) == before
    (out / "tflm_port.h").unlink()
    assert main([str(EXAMPLE), "-o", str(out)]) == 0
    assert "tflm_port.h" in read_manifest(out)


def test_a_changed_stale_file_is_left_to_the_user(tmp_path: Path) -> None:
    out = tmp_path / "o"
    write_folder(out, {"a.txt": b"a", "sub/b.txt": b"b", "sub/c.txt": b"c"})
    (out / "sub" / "b.txt").write_text("edited")
    write_folder(out, {"a.txt": b"A"})
    assert _tree(out) == {"a.txt": b"A", "sub/b.txt": b"edited", MANIFEST: _tree(out)[MANIFEST]}
    assert set(read_manifest(out)) == {"a.txt"}
    write_folder(out, {"a.txt": b"A", "d/e.txt": b"e"})
    write_folder(out, {"a.txt": b"A"})
    assert not (out / "d").exists(), "a folder emptied of stale files is removed"


@pytest.mark.parametrize("taken", ["CMakeLists.txt", "ports", "tflm.h/x"])
def test_a_foreign_file_in_the_way_is_refused(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                              taken: str) -> None:
    out = tmp_path / "fw"
    path = out / taken
    path.parent.mkdir(parents=True)
    path.write_text("the project's own\n")
    before = _tree(out)
    line = _refused(capsys, [str(EXAMPLE), "-o", str(out)])
    assert f"{out / taken.split('/')[0]} is a f" in line
    assert "that tflm-codegen did not write" in line
    assert _tree(out) == before and sorted(p.name for p in tmp_path.iterdir()) == ["fw"]


def test_an_unreadable_manifest_is_refused(tmp_path: Path,
                                           capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "fw"
    out.mkdir()
    (out / MANIFEST).write_text(f"{'0' * 64}  ../../etc/passwd\n")
    line = _refused(capsys, [str(EXAMPLE), "-o", str(out)])
    assert line == (f"error: -o: {out / MANIFEST} line 1 is not '<SHA-256>  <relative path>'; "
                    f"a manifest as tflm-codegen writes it, or none (delete {out / MANIFEST}) "
                    "is allowed")
    assert sorted(p.name for p in out.iterdir()) == [MANIFEST]


def test_single_files_join_the_folder_manifest(tmp_path: Path) -> None:
    write_files({tmp_path / "a.tuned.yaml": b"1", tmp_path / "a.png": b"p"})
    (tmp_path / "gains.yaml").write_text("mine")
    write_files({tmp_path / "b.tuned.yaml": b"2"})
    write_files({tmp_path / "a.tuned.yaml": b"1b"})
    assert set(read_manifest(tmp_path)) == {"a.tuned.yaml", "a.png", "b.tuned.yaml"}
    assert (tmp_path / "a.tuned.yaml").read_bytes() == b"1b"
    with pytest.raises(ConfigError, match=r"gains\.yaml is a file that tflm-codegen did not write"):
        write_files({tmp_path / "gains.yaml": b"x"})
    write_files({tmp_path / "gains.yaml": b"x"}, record=False)
    assert (tmp_path / "gains.yaml").read_bytes() == b"x"
    assert "gains.yaml" not in read_manifest(tmp_path)


@pytest.mark.parametrize("name", ["x\n0000  y.yaml", "x\r.yaml", "x\u2028.yaml", " x.yaml"])
def test_a_name_no_manifest_line_can_hold_is_refused(tmp_path: Path, name: str) -> None:
    """A line break would add a line to the manifest (an entry naming any file); leading
    white space would not read back."""
    write_files({tmp_path / "a.yaml": b"1"})
    before = _tree(tmp_path)
    for refuse in (lambda: write_files({tmp_path / name: b"2"}),
                   lambda: output.check_output(tmp_path, [name])):
        with pytest.raises(ConfigError, match="has a line break, a control character"):
            refuse()
    assert _tree(tmp_path) == before


def test_a_new_folder_appears_whole(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    def full(*_: object) -> None:
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(output.os, "rename", full)
    with pytest.raises(Exception, match="cannot be written"):
        write_folder(tmp_path / "new", {"a.txt": b"a"})
    assert list(tmp_path.iterdir()) == []


OLD = {"a.txt": b"old a", "stale.txt": b"old stale", "sub/b.txt": b"old b"}
NEW = {"a.txt": b"new a", "sub/b.txt": b"new b", "deep/er/c.txt": b"new c"}

_KILL_AFTER = """
import os, signal, sys
from pathlib import Path
from tflm_codegen.emit import output

limit, count = int(sys.argv[2]), [0]
rename = os.rename

def rename_then_die(source, target):
    if count[0] == limit:
        os.kill(os.getpid(), signal.SIGKILL)
    rename(source, target)
    count[0] += 1

output.os.rename = rename_then_die
output.write_folder(Path(sys.argv[1]), {"a.txt": b"new a", "sub/b.txt": b"new b",
                                        "deep/er/c.txt": b"new c"})
"""


def _staging(folder: Path) -> list[Path]:
    return [p for p in folder.glob(".tflm-codegen-*") if p.is_dir()]


def _owned_tree(folder: Path) -> dict[str, bytes]:
    return {k: v for k, v in _tree(folder).items() if k not in (MANIFEST, "mine.txt")}


def test_a_commit_killed_at_any_rename_recovers_old_or_new(tmp_path: Path) -> None:
    """SIGKILL before each rename of a commit (9 here: the journal into place, the stale
    file aside, the replaced ones aside, the new ones in, the manifest last) and none:
    the next write finds the old or the new output, never a mix, the user's file
    untouched."""
    import signal
    import sys

    outcomes = []
    for limit in range(10):
        out = tmp_path / f"out{limit}"
        write_folder(out, OLD)
        (out / "mine.txt").write_text("the user's")
        child = subprocess.run([sys.executable, "-c", _KILL_AFTER, str(out), str(limit)],
                               capture_output=True, text=True)
        outcomes.append(child.returncode)
        output.settle_folder(out, "-o")            # what a reader does first
        seen = _owned_tree(out)
        assert seen in (OLD, NEW), (limit, seen)
        assert (out / "mine.txt").read_text() == "the user's"
        assert set(read_manifest(out)) == set(seen)
        assert not _staging(out), limit
        write_folder(out, NEW)
        assert _owned_tree(out) == NEW and (out / "mine.txt").read_text() == "the user's"
    assert outcomes[:9] == [-signal.SIGKILL] * 9 and outcomes[9] == 0, outcomes


_KILL_REPORT = _KILL_AFTER.replace(
    '{"a.txt": b"new a", "sub/b.txt": b"new b",\n                                        '
    '"deep/er/c.txt": b"new c"}', """{"report.json": b'{"name": "arm"}'}""")


def test_replay_reads_the_old_or_the_new_firmware_folder_of_a_killed_generate(
        tmp_path: Path) -> None:
    """A generate killed at each rename of its commit (report.json moved aside, the new one
    in, the manifest): ``replay``'s firmware check settles the folder first and finds a
    report.json, the old one or the new one."""
    import sys

    from tflm_codegen.firmware_sim.commands.replay import _check_firmware
    from tflm_codegen.firmware_sim.toolchain.programs import folder_name

    assert "report.json" in _KILL_REPORT
    for limit in range(4):
        out = tmp_path / f"fw{limit}"
        write_folder(out, {"report.json": b'{"name": "tflm"}'})
        subprocess.run([sys.executable, "-c", _KILL_REPORT, str(out), str(limit)],
                       capture_output=True, check=False)
        _check_firmware(out)
        assert folder_name(out) in ("tflm", "arm") and not _staging(out), limit


def test_a_kill_leaves_nothing_the_next_run_refuses(tmp_path: Path) -> None:
    """The half-committed folder of a killed generate is recovered by the next generate."""
    import sys

    out = tmp_path / "out"
    write_folder(out, OLD)
    subprocess.run([sys.executable, "-c", _KILL_AFTER, str(out), "4"], capture_output=True)
    assert _staging(out)                                 # the killed run's staging folder
    write_folder(out, {"x.txt": b"x"})
    assert _owned_tree(out) == {"x.txt": b"x"} and not _staging(out)


def test_links_inside_the_folder_are_never_followed(tmp_path: Path) -> None:
    elsewhere, victim = tmp_path / "elsewhere", tmp_path / "victim"
    elsewhere.mkdir()
    victim.mkdir()
    (victim / "secret.txt").write_bytes(b"secret")
    out = tmp_path / "out"
    out.mkdir()
    (out / "sub").symlink_to(elsewhere)
    with pytest.raises(ConfigError, match=r"out/sub is a symbolic link where the output needs"):
        write_folder(out, OLD)
    with pytest.raises(ConfigError, match="is a symbolic link"):
        output.check_output(out, list(OLD))
    assert list(elsewhere.iterdir()) == []
    # a manifest entry behind a link (with the right hash) is not the folder's own file
    (out / "sub").unlink()
    write_folder(out, {"a.txt": b"a"})
    (out / "v").symlink_to(victim)
    digest = output._digest(b"secret")
    manifest = (out / MANIFEST).read_text() + f"{digest}  v/secret.txt\n"
    (out / MANIFEST).write_text(manifest)
    write_folder(out, {"a.txt": b"a2"})
    assert (victim / "secret.txt").read_bytes() == b"secret"


def test_a_second_writer_is_refused_while_one_writes(tmp_path: Path,
                                                     monkeypatch: pytest.MonkeyPatch) -> None:
    import fcntl
    import os

    out = tmp_path / "out"
    write_folder(out, OLD)
    fd = os.open(out, os.O_RDONLY)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)            # what a run writing out holds
        for attempt in (lambda: write_folder(out, NEW),
                        lambda: write_files({out / "t.yaml": b"t"})):
            with pytest.raises(ConfigError, match=r"out is being written by another "
                                                  r"tflm-codegen run; one run at a time"):
                attempt()
    finally:
        os.close(fd)
    assert _owned_tree(out) == OLD
    # two runs creating one new folder: the one whose rename comes second is refused
    rename, fresh, raced = os.rename, tmp_path / "fresh", []

    def another_run_first(source: object, target: object) -> None:
        if Path(target) == fresh and not raced:
            raced.append(True)
            write_folder(fresh, {"theirs.txt": b"theirs"})
        rename(source, target)

    monkeypatch.setattr(output.os, "rename", another_run_first)
    with pytest.raises(ConfigError, match=r"fresh was created by another tflm-codegen run "
                                          r"meanwhile; one run at a time"):
        write_folder(fresh, OLD)
    assert _owned_tree(fresh) == {"theirs.txt": b"theirs"}
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []


def test_the_umask_is_honoured(tmp_path: Path) -> None:
    import os
    import stat

    previous = os.umask(0o077)
    try:
        write_folder(tmp_path / "out", OLD)
        write_folder(tmp_path / "out", NEW)
    finally:
        os.umask(previous)
    out = tmp_path / "out"
    for path in [out, *out.rglob("*")]:
        mode = stat.S_IMODE(path.stat().st_mode)
        assert mode == (0o700 if path.is_dir() else 0o600), (path, oct(mode))


def test_staging_folders_of_killed_runs_are_cleaned_and_others_kept(tmp_path: Path) -> None:
    import fcntl
    import os

    out = tmp_path / "out"
    write_folder(out, OLD)
    ours, not_ours = out / ".tflm-codegen-k1ll3d", out / ".tflm-codegen-notes"
    ours.mkdir()
    (ours / "new0").write_bytes(b"half written")
    not_ours.mkdir()
    (not_ours / "todo.txt").write_text("mine")
    sibling = tmp_path / ".out2.tflm-codegen-new-k1ll3d"
    live = tmp_path / ".out2.tflm-codegen-new-l1ve"
    for staging in (sibling, live):
        staging.mkdir()
        (staging / "a.txt").write_bytes(b"half")
    fd = os.open(live, os.O_RDONLY)
    fcntl.flock(fd, fcntl.LOCK_EX)                  # a run still building its new folder
    try:
        write_folder(out, NEW)
        write_folder(tmp_path / "out2", NEW)
    finally:
        os.close(fd)
    assert not ours.exists() and not sibling.exists() and live.exists()
    assert (not_ours / "todo.txt").read_text() == "mine"

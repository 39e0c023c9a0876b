"""Output folders (orchestration.outdir): refused at once when unusable, locked, never mixed with earlier runs."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from orchestration.errors import ScenarioError
from orchestration.outdir import LOCK_NAME, OutputFolderError, check_file_name, claim, open_folder


def test_a_path_that_is_a_file_is_refused(tmp_path: Path) -> None:
    f = tmp_path / "results"
    f.write_text("x")
    with pytest.raises(OutputFolderError, match="is an existing file"):
        open_folder(f)
    assert f.read_text() == "x"


def test_a_device_or_a_pipe_is_refused_as_what_it_is(tmp_path: Path) -> None:
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    for path in (Path("/dev/null"), fifo):
        with pytest.raises(OutputFolderError, match=r"is not a folder \(a device, a pipe or a socket\)"):
            open_folder(path)
    assert Path("/dev/null").is_char_device() and fifo.is_fifo()


def test_a_path_under_a_file_is_refused_and_names_the_file(tmp_path: Path) -> None:
    f = tmp_path / "notes.txt"
    f.write_text("x")
    with pytest.raises(OutputFolderError, match=f"{f} is a file"):
        open_folder(f / "a" / "b")


def test_a_folder_on_a_read_only_mount_is_refused(tmp_path: Path) -> None:
    # /proc is read-only for everyone, root included
    with pytest.raises(OutputFolderError, match=r"cannot be created|not writable"):
        open_folder(Path("/proc/uuv-cosim-out"))


def test_the_folder_is_created_with_its_parents_and_the_lock_is_released(tmp_path: Path) -> None:
    target = tmp_path / "a" / "b" / "c"
    with claim(target) as out:
        assert out.path == target and target.is_dir()
        assert (target / LOCK_NAME).read_text().strip() == str(os.getpid())
    assert not (target / LOCK_NAME).exists()


def test_a_second_run_into_a_locked_folder_is_refused(tmp_path: Path) -> None:
    # the lock is held by another process, as a concurrent run would
    holder = subprocess.Popen([sys.executable, "-c",
                               "import sys, time; from orchestration.outdir import open_folder; "
                               f"open_folder({str(tmp_path / 'out')!r}); print('locked', flush=True); time.sleep(60)"],
                              stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "locked"
        with pytest.raises(OutputFolderError, match=f"in use by another run \\(process {holder.pid}\\)"):
            open_folder(tmp_path / "out")
    finally:
        holder.kill()
        holder.wait()
    # the lock died with its process
    with claim(tmp_path / "out"):
        pass


def _earlier_run(folder: Path, extra: list[str]) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    for name in ["signals.csv", "signals.units.json", "metrics.json", *extra]:
        (folder / name).parent.mkdir(parents=True, exist_ok=True)
        (folder / name).write_text("old")
    files = ["signals.csv", "signals.units.json", "metrics.json", *extra, "manifest.json"]
    (folder / "manifest.json").write_text(json.dumps({"status": "ok", "files": files}))


def test_a_folder_with_an_earlier_run_is_refused_without_overwrite(tmp_path: Path) -> None:
    _earlier_run(tmp_path / "out", ["figure3.png"])
    with pytest.raises(OutputFolderError, match=r"already holds files.*--overwrite"):
        open_folder(tmp_path / "out")
    assert (tmp_path / "out" / "signals.csv").read_text() == "old"
    assert not (tmp_path / "out" / LOCK_NAME).exists()


def test_overwrite_removes_only_what_the_project_wrote(tmp_path: Path) -> None:
    out = tmp_path / "out"
    _earlier_run(out, ["figure3.png", "plots/xy.png"])
    (out / "my_notes.txt").write_text("mine")
    (out / "signals.csv.bak").write_text("mine too")
    with claim(out, overwrite=True) as folder:
        left = sorted(str(p.relative_to(out)) for p in out.rglob("*") if p.is_file())
        assert left == [LOCK_NAME, "my_notes.txt", "signals.csv.bak"]
        assert {p.name for p in folder.removed} == {"signals.csv", "signals.units.json", "metrics.json",
                                                     "figure3.png", "xy.png", "manifest.json"}
        assert [p.name for p in folder.kept] == ["my_notes.txt", "signals.csv.bak"]


def test_overwrite_without_a_manifest_removes_the_files_every_run_writes(tmp_path: Path) -> None:
    # a run killed before its manifest: its signals.csv is still the project's
    out = tmp_path / "out"
    out.mkdir()
    (out / "signals.csv").write_text("old")
    (out / "figure.png").write_text("unknown origin")
    with claim(out, overwrite=True):
        assert not (out / "signals.csv").exists()
        assert (out / "figure.png").exists()


def test_a_manifest_naming_files_outside_the_folder_removes_none_of_them(tmp_path: Path) -> None:
    out = tmp_path / "out"
    victim = tmp_path / "victim.txt"
    victim.write_text("keep")
    out.mkdir()
    (out / "manifest.json").write_text(json.dumps({"files": ["../victim.txt", str(victim), "manifest.json"]}))
    with claim(out, overwrite=True):
        pass
    assert victim.read_text() == "keep"
    assert not (out / "manifest.json").exists()


def test_resume_keeps_the_folder_as_it_is(tmp_path: Path) -> None:
    out = tmp_path / "sweep"
    out.mkdir()
    (out / "runs.jsonl").write_text("{}\n")
    with claim(out, resume=True):
        assert (out / "runs.jsonl").read_text() == "{}\n"


@pytest.mark.parametrize("name", ["../x.png", "/tmp/x.png", "a/../../x.png", "~/x.png", "", "..\\x.png"])
def test_file_names_that_leave_the_folder_are_refused(name: str) -> None:
    with pytest.raises(ScenarioError, match="relative path inside the output folder"):
        check_file_name(name, what="plot file", file="s.toml")


def test_a_file_name_through_a_symbolic_link_out_of_the_folder_is_refused(tmp_path: Path) -> None:
    (tmp_path / "elsewhere").mkdir()
    with claim(tmp_path / "out") as out:
        (out.path / "link").symlink_to(tmp_path / "elsewhere")
        assert out.file("plots/a.png") == out.path / "plots" / "a.png"
        with pytest.raises(ScenarioError, match="resolves outside"):
            out.file("link/a.png")


def test_a_run_refused_after_the_claim_leaves_no_empty_folder(tmp_path: Path) -> None:
    target = tmp_path / "a" / "b"
    with pytest.raises(ScenarioError, match="bad scenario"), claim(target):
        raise ScenarioError("bad scenario")
    assert not (tmp_path / "a").exists()
    # a folder that existed before, or that got files, stays
    (tmp_path / "kept").mkdir()
    with pytest.raises(RuntimeError), claim(tmp_path / "kept" / "out") as out:
        (out.path / "signals.csv").write_text("partial")
        raise RuntimeError("fault")
    assert (tmp_path / "kept" / "out" / "signals.csv").is_file()

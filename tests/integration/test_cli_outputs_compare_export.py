"""``compare`` and ``export-ssp`` treat their outputs as ``run`` does, through the command line.

- compare: a used output folder is refused (exit 2, one line naming it and ``--overwrite``) before
  any FMU is loaded; ``--overwrite`` clears only what the project wrote there (an earlier study's
  ``<variant>/`` folders and overlays), never a user's file; a file given as the folder is refused in
  one line; warnings are ``warning: ...`` lines; an SSP (archive, folder) is compared as run runs it.
- export-ssp: an existing ``.ssp`` (or ``--osp`` XML) is refused unless ``--overwrite``; both
  destinations are checked before anything is written; a place that cannot be written is one line;
  an SSP (archive, ``.ssd``, folder) is accepted as run accepts it.

The system is the compiled Reference-FMU Dahlquist (FMI 2.0, ``tests/c_fmus.py``): each command
takes about a second.
"""

from __future__ import annotations

import zipfile
from pathlib import Path

import pytest
from c_fmus import reference_fmus
from helpers import error_lines, run_cli

pytestmark = pytest.mark.integration

STUDY = """
[simulation]
stop = 1.0
step = 0.1

[components.m]
fmu = "{fmu}"

[[metrics]]
name = "{metric}"
kind = "final"
expr = "m.x"

[[metrics]]
name = "late_{metric}"
kind = "max"
expr = "m.x"
window = [5.0, 10.0]
{variants}
"""

VARIANTS = """
[variants.fast]
start_values = { m = { k = 2.0 } }

[variants.slow]
start_values = { m = { k = 0.5 } }
"""


@pytest.fixture(scope="module")
def dahlquist(request) -> Path:
    return reference_fmus(Path(request.config.cache.mkdir("reference-fmus")), versions="2")[("Dahlquist", "2")]


def scenario(path: Path, fmu: Path, metric: str = "final_x", variants: str = VARIANTS) -> Path:
    path.write_text(STUDY.format(fmu=fmu, metric=metric, variants=variants))
    return path


def tree(folder: Path) -> dict[str, bytes]:
    """Every file under ``folder`` (relative name -> content)."""
    return {p.relative_to(folder).as_posix(): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def only_error(err: str) -> str:
    lines = error_lines(err)
    assert len(lines) == 1, err
    assert "Traceback" not in err, err
    return lines[0]


# --------------------------------------------------------------------------- compare


def test_compare_refuses_a_used_folder_and_overwrite_clears_only_the_earlier_study(tmp_path: Path,
                                                                                  dahlquist: Path) -> None:
    first = scenario(tmp_path / "first.toml", dahlquist)
    out = tmp_path / "study"
    done = run_cli(["compare", str(first), "--out", str(out)])
    assert done.returncode == 0, done.stderr
    assert {"fast/signals.csv", "slow/signals.csv", "overlay_final_x.png", "report.md", "manifest.json"} \
        <= set(tree(out))
    (out / "notes.txt").write_text("mine")

    # another scenario (no variants: its one run is 'base'), FMU broken: the folder is refused before it is loaded
    broken = tmp_path / "broken.fmu"
    broken.write_text("not an FMU")
    second = scenario(tmp_path / "second.toml", broken, metric="end_x", variants="")
    before = tree(out)
    refused = run_cli(["compare", str(second), "--out", str(out)])
    assert refused.returncode == 2
    line = only_error(refused.stderr)
    assert str(out) in line and "--overwrite" in line and "already holds files" in line
    assert tree(out) == before

    # --overwrite: the FMU is loaded now (and refused), the earlier study's files removed first
    refused = run_cli(["compare", str(second), "--out", str(out), "--overwrite"])
    assert refused.returncode == 2 and str(broken) in only_error(refused.stderr)

    second = scenario(tmp_path / "second.toml", dahlquist, metric="end_x", variants="")
    done = run_cli(["compare", str(second), "--out", str(out), "--overwrite"])
    assert done.returncode == 0, done.stderr
    files = set(tree(out))
    assert {"base/signals.csv", "overlay_end_x.png", "report.md", "report.html", "notes.txt"} <= files
    assert not any(f.startswith(("fast/", "slow/")) or f == "overlay_final_x.png" for f in files), files
    assert not (out / "fast").exists() and not (out / "slow").exists()
    assert (out / "notes.txt").read_text() == "mine"
    assert "first.toml" not in (out / "report.md").read_text()


def test_compare_into_an_existing_file_is_one_line(tmp_path: Path, dahlquist: Path) -> None:
    path = scenario(tmp_path / "s.toml", dahlquist)
    target = tmp_path / "existing_file.txt"
    target.write_text("keep")
    done = run_cli(["compare", str(path), "--variants", "fast", "--out", str(target)])
    assert done.returncode == 2
    line = only_error(done.stderr)
    assert str(target) in line and "existing file" in line
    assert target.read_text() == "keep"
    under = run_cli(["compare", str(path), "--variants", "fast", "--out", str(target / "sub")])
    assert under.returncode == 2 and f"{target} is a file" in only_error(under.stderr)


def test_compare_prints_warnings_as_run_does(tmp_path: Path, dahlquist: Path) -> None:
    path = scenario(tmp_path / "s.toml", dahlquist)
    done = run_cli(["compare", str(path), "--out", str(tmp_path / "c")])
    assert done.returncode == 0, done.stderr
    warnings = [line for line in done.stderr.splitlines() if line.startswith("warning:")]
    assert warnings and all("late_final_x" in w and "lies outside the run" in w for w in warnings), done.stderr
    assert "ScenarioWarning" not in done.stderr and ".py:" not in done.stderr
    assert all(line.startswith("warning:") for line in done.stderr.splitlines() if line.strip()), done.stderr


def test_compare_takes_an_ssp_as_run_does(tmp_path: Path, dahlquist: Path) -> None:
    path = scenario(tmp_path / "s.toml", dahlquist)
    ssp = tmp_path / "s.ssp"
    assert run_cli(["export-ssp", str(path), "--variant", "fast", "--out", str(ssp)]).returncode == 0
    folder = tmp_path / "unpacked"
    with zipfile.ZipFile(ssp) as z:
        z.extractall(folder)
    for source in (ssp, folder, folder / "SystemStructure.ssd"):
        out = tmp_path / f"c_{source.name}"
        done = run_cli(["compare", str(source), "--out", str(out)])
        assert done.returncode == 0, done.stderr
        assert (out / "base" / "signals.csv").is_file() and (out / "report.md").is_file()
    done = run_cli(["compare", str(ssp), "--variants", "fast", "--out", str(tmp_path / "v")])
    assert done.returncode == 2 and "has no variants" in only_error(done.stderr)
    assert not (tmp_path / "v").exists()


# --------------------------------------------------------------------------- export-ssp


def test_export_refuses_an_existing_archive_unless_overwrite(tmp_path: Path, dahlquist: Path) -> None:
    path = scenario(tmp_path / "s.toml", dahlquist)
    ssp = tmp_path / "existing.ssp"
    ssp.write_bytes(b"earlier")
    done = run_cli(["export-ssp", str(path), "--out", str(ssp)])
    assert done.returncode == 2
    line = only_error(done.stderr)
    assert str(ssp) in line and "already exists" in line and "--overwrite" in line
    assert ssp.read_bytes() == b"earlier" and sorted(p.name for p in tmp_path.iterdir()) == ["existing.ssp", "s.toml"]
    done = run_cli(["export-ssp", str(path), "--out", str(ssp), "--overwrite"])
    assert done.returncode == 0, done.stderr
    assert zipfile.is_zipfile(ssp)


def test_export_refuses_an_existing_osp_structure_unless_overwrite(tmp_path: Path, dahlquist: Path) -> None:
    path = scenario(tmp_path / "s.toml", dahlquist)
    osp = tmp_path / "osp"
    assert run_cli(["export-ssp", str(path), "--out", str(tmp_path / "a.ssp"), "--osp", str(osp)]).returncode == 0
    xml = osp / "OspSystemStructure.xml"
    before = tree(osp)
    done = run_cli(["export-ssp", str(path), "--variant", "fast", "--out", str(tmp_path / "b.ssp"), "--osp", str(osp)])
    assert done.returncode == 2
    line = only_error(done.stderr)
    assert str(xml) in line and "already exists" in line and "--overwrite" in line
    assert tree(osp) == before and not (tmp_path / "b.ssp").exists()  # nothing written on refusal
    done = run_cli(["export-ssp", str(path), "--variant", "fast", "--out", str(tmp_path / "b.ssp"), "--osp", str(osp),
                    "--overwrite"])
    assert done.returncode == 0, done.stderr
    assert (tmp_path / "b.ssp").is_file() and xml.read_bytes() != before["OspSystemStructure.xml"]


def test_export_checks_both_destinations_before_writing(tmp_path: Path, dahlquist: Path) -> None:
    path = scenario(tmp_path / "s.toml", dahlquist)
    existing = tmp_path / "existing_file.txt"
    existing.write_text("keep")
    done = run_cli(["export-ssp", str(path), "--out", str(tmp_path / "ok.ssp"), "--osp", str(existing)])
    assert done.returncode == 2
    line = only_error(done.stderr)
    assert str(existing) in line and "--osp" in line and "expected a folder" in line
    assert not (tmp_path / "ok.ssp").exists() and existing.read_text() == "keep"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["existing_file.txt", "s.toml"]

    done = run_cli(["export-ssp", str(path), "--out", str(existing / "x.ssp")])
    assert done.returncode == 2 and f"{existing} is a file" in only_error(done.stderr)
    (tmp_path / "folder.ssp").mkdir()
    done = run_cli(["export-ssp", str(path), "--out", str(tmp_path / "folder.ssp")])
    assert done.returncode == 2 and "existing folder" in only_error(done.stderr)


@pytest.mark.skipif(not Path("/proc/self").is_dir(), reason="needs /proc (a place no file can be created)")
def test_export_to_a_place_that_cannot_be_written_is_one_line(tmp_path: Path, dahlquist: Path) -> None:
    path = scenario(tmp_path / "s.toml", dahlquist)
    done = run_cli(["export-ssp", str(path), "--out", "/proc/x.ssp", "--osp", str(tmp_path / "osp")])
    assert done.returncode == 2
    line = only_error(done.stderr)
    assert "/proc/x.ssp" in line and "cannot be written" in line
    assert not (tmp_path / "osp").exists()
    done = run_cli(["export-ssp", str(path), "--out", str(tmp_path / "ok.ssp"), "--osp", "/proc/osp"])
    assert done.returncode == 2 and "/proc" in only_error(done.stderr)
    assert not (tmp_path / "ok.ssp").exists()


def test_export_takes_an_ssp_as_run_does(tmp_path: Path, dahlquist: Path) -> None:
    path = scenario(tmp_path / "s.toml", dahlquist)
    ssp = tmp_path / "s.ssp"
    assert run_cli(["export-ssp", str(path), "--variant", "slow", "--out", str(ssp)]).returncode == 0
    folder = tmp_path / "unpacked"
    with zipfile.ZipFile(ssp) as z:
        z.extractall(folder)
    for n, source in enumerate((ssp, folder, folder / "SystemStructure.ssd")):
        done = run_cli(["export-ssp", str(source), "--out", str(tmp_path / f"again{n}.ssp")])
        assert done.returncode == 0, done.stderr
        with zipfile.ZipFile(tmp_path / f"again{n}.ssp") as z:
            assert 'name="k"' in z.read("SystemStructure.ssd").decode()
    done = run_cli(["export-ssp", str(ssp), "--variant", "slow", "--out", str(tmp_path / "v.ssp")])
    assert done.returncode == 2 and "has no variants" in only_error(done.stderr)
    assert not (tmp_path / "v.ssp").exists()

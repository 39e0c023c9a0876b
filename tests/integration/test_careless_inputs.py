"""Careless and hostile inputs a second battery found ending in no message, a lost run or a wrapped value.

Each is now one line naming the file, component and variable, exit status 2, before any FMU is loaded (or,
for what only the run can find, a fault with the results on disk, exit status 1). The FMUs are the Modelica
Reference-FMUs (Feedthrough: every FMI 3.0 type; Dahlquist), compiled from their BSD sources.
"""

from __future__ import annotations

import json
import os
import resource
import signal
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest
from helpers import error_lines, read_signals, run_cli
from helpers import write_file as write

from orchestration import cli

pytestmark = pytest.mark.integration

def feedthrough(tmp_path: Path, fmus, extra: str = "", start: str = "") -> Path:
    """An FMI 3.0 Feedthrough ``f`` alone for 1 s at 0.1 s, with ``start`` values and ``extra`` tables."""
    values = f"start_values = {{ {start} }}\n" if start else ""
    fmu = fmus[("Feedthrough", "3")]
    return write(tmp_path, f'[simulation]\nstop = 1.0\nstep = 0.1\n[components.f]\nfmu = "{fmu}"\n{values}{extra}')


def refused(path: Path, tmp_path: Path, *args: str) -> str:
    """The one error line of ``uuv-cosim run PATH ARGS``, which must exit 2 without writing results."""
    done = run_cli(["run", str(path), "--out", str(tmp_path / "out"), *args])
    assert done.returncode == 2, done.stderr
    assert "Traceback" not in done.stderr
    (line,) = error_lines(done.stderr)
    assert not (tmp_path / "out" / "signals.csv").exists()
    return line


def test_an_internal_error_is_one_line_and_status_1(monkeypatch, capsys):
    def broken(argv=None):
        raise RuntimeError("something\nthe command did not expect")

    monkeypatch.setattr(cli, "main", broken)
    assert cli._main_status() == cli.EXIT_FAULT
    (line,) = capsys.readouterr().err.splitlines()
    assert line.startswith("error: internal error, RuntimeError: something the command did not expect")
    assert "UUV_COSIM_TRACEBACK=1" in line


def test_a_run_with_its_standard_output_closed_writes_its_results(tmp_path, fmus):
    path = feedthrough(tmp_path, fmus)
    done = subprocess.run([sys.executable, "-m", "orchestration.cli", "run", str(path), "--out", str(tmp_path / "o")],
                          stdin=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, timeout=120,
                          preexec_fn=lambda: os.close(1))
    assert done.returncode == 0, done.stderr
    assert "Traceback" not in done.stderr
    assert json.loads((tmp_path / "o" / "manifest.json").read_text())["status"] == "ok"


@pytest.mark.parametrize(("table", "said"), [
    # a component named with a newline: the message split over two lines, and the results' header with it
    ('[components."a\\nb"]\nfmu = "{fmu}"\n',
     "component 'a\\nb': a component name must not hold invisible or control characters (U+000A control character)"),
    # a terminal escape (clear the screen) in a variable name: echoed raw, it drove the user's terminal
    ('[components.d]\nfmu = "{fmu}"\nstart_values = {{ "k\\u001b[2J" = 1.0 }}\n',
     "component 'd', variable 'k\\x1b[2J': start_values: component 'd' (Dahlquist) has no variable 'k\\x1b[2J'"),
])
def test_control_characters_in_names_are_escaped_in_the_one_line(tmp_path, fmus, table, said):
    path = write(tmp_path, "[simulation]\nstop = 1.0\nstep = 0.1\n" + table.format(fmu=fmus[("Dahlquist", "2")]))
    line = refused(path, tmp_path)
    assert said in line, line
    assert "\x1b" not in line


def test_an_fmus_text_cannot_drive_the_terminal(tmp_path, fmus):
    """XML allows the bidirectional override U+202E (and newlines) in a modelDescription's names and descriptions:
    what the command line prints of them is escaped, newlines apart (inspect's table keeps its layout)."""
    hostile = tmp_path / "Hostile.fmu"
    with zipfile.ZipFile(fmus[("Dahlquist", "2")]) as src, zipfile.ZipFile(hostile, "w") as dst:
        for item in src.infolist():
            data = src.read(item)
            if item.filename == "modelDescription.xml":
                data = data.replace(b'name="k"', 'name="k\u202eevil"'.encode())
            dst.writestr(item, data)
    done = run_cli(["inspect", str(hostile)])
    assert done.returncode == 0, done.stderr
    assert "k\\u202eevil" in done.stdout and "\u202e" not in done.stdout
    path = write(tmp_path, f'[simulation]\nstop = 1.0\nstep = 0.1\n[components.d]\nfmu = "{hostile}"\n'
                           'start_values = { kevil = 1.0 }\n')
    line = refused(path, tmp_path)
    assert "did you mean 'k\\u202eevil'" in line and "\u202e" not in line


@pytest.mark.parametrize(("env", "said"), [
    # inf made the guard's timer raise in its signal handler: the run died silently at the first Ctrl-C
    ({"UUV_COSIM_INTERRUPT_GRACE": "inf"}, "variable 'UUV_COSIM_INTERRUPT_GRACE': environment variable set to 'inf'"),
    ({"UUV_COSIM_INTERRUPT_GRACE": "-1"}, "expected a number of seconds > 0"),  # silently the default, before
    ({"UUV_COSIM_GUARD": "maybe"}, "variable 'UUV_COSIM_GUARD': environment variable set to 'maybe'"),
])
def test_a_bad_switch_in_the_environment_is_refused_before_anything(tmp_path, fmus, env, said):
    done = run_cli(["run", str(feedthrough(tmp_path, fmus)), "--out", str(tmp_path / "o")], env=env)
    assert done.returncode == 2, done.stderr
    (line,) = error_lines(done.stderr)
    assert said in line, line
    assert not (tmp_path / "o").exists()


def test_a_deleted_current_directory_is_named(tmp_path, fmus):
    """fmpy needs the current directory: every FMU failed to load, naming no file (and a relative --out was an
    internal error)."""
    gone = tmp_path / "gone"
    gone.mkdir()
    path = feedthrough(tmp_path, fmus)

    def leave_it_deleted() -> None:
        os.chdir(gone)
        os.rmdir(gone)

    done = run_cli(["run", str(path), "--out", str(tmp_path / "o")], preexec_fn=leave_it_deleted)
    assert done.returncode == 2, done.stderr
    (line,) = error_lines(done.stderr)
    assert line.startswith("error: the current directory cannot be used") and "change to another" in line


@pytest.mark.parametrize("env", [{"PYTHONUTF8": "0", "LC_ALL": "C"}, {"PYTHONIOENCODING": "ascii"},
                                 {"LC_ALL": "POSIX"}], ids=["no UTF-8 mode", "ASCII terminal", "POSIX"])
def test_non_ascii_names_under_a_locale_that_is_not_utf8(tmp_path, fmus, env):
    """A locale that is not UTF-8 (and Python's UTF-8 mode off): the CSV's header was an internal error with no
    manifest, ``--set véhicule.k=2`` was refused ("did you mean 'véhicule'?"), and an ASCII terminal turned the
    summary of a finished run into an internal error."""
    path = write(tmp_path, f'name = "essai"\n[simulation]\nstop = 1.0\nstep = 0.1\n[components."véhicule"]\n'
                           f'fmu = "{fmus[("Dahlquist", "2")]}"\n')
    out = tmp_path / "sortie ö"
    done = run_cli(["run", str(path), "--out", str(out), "--no-plots", "--set", "véhicule.k=2"], env=env)
    assert done.returncode == 0, done.stderr
    assert "error" not in done.stderr
    header = (out / "signals.csv").read_text(encoding="utf-8").splitlines()[0]
    assert "véhicule.x" in header
    manifest = json.loads((out / "manifest.json").read_text(encoding="utf-8"))
    assert manifest["status"] == "ok"
    assert manifest["components"]["véhicule"]["start_values"]["k"] == 2.0


@pytest.mark.parametrize("kind", ["folder", "fifo", "device"])
def test_a_scenario_that_is_not_a_regular_file_is_named_for_what_it_is(tmp_path, kind):
    """It was "scenario file not found" for a folder, a FIFO, /dev/null, a pipe as /dev/stdin, all there."""
    if kind == "folder":
        path, said = tmp_path / "d", "is a folder, not a scenario file"
        path.mkdir()
    elif kind == "fifo":
        path, said = tmp_path / "f.toml", "is not a regular file (a pipe, a device, standard input)"
        os.mkfifo(path)
    else:
        path, said = Path(os.devnull), "is not a regular file (a pipe, a device, standard input)"
    assert f"error: {path}: {said}" in refused(path, tmp_path)


@pytest.mark.parametrize(("out", "said"), [
    ("f" * 300, "output folder name too long: "),  # ENAMETOOLONG: an internal error
    ("/".join(["d" * 200] * 25), "output folder name too long: "),
    ("loop/x", "loop is a symbolic link that leads nowhere (a loop, or a missing target)"),  # "is a file"
    ("loop", "output folder is a symbolic link that leads nowhere"),  # "cannot be created: File exists"
])
def test_output_folders_that_cannot_be_are_refused_in_one_line(tmp_path, fmus, out, said):
    (tmp_path / "loop").symlink_to(tmp_path / "loop2")
    (tmp_path / "loop2").symlink_to(tmp_path / "loop")
    done = run_cli(["run", str(feedthrough(tmp_path, fmus)), "--out", str(tmp_path / out)])
    assert done.returncode == 2, done.stderr
    (line,) = error_lines(done.stderr)
    assert said in line, line


def test_a_home_that_does_not_exist_is_never_created_and_matplotlib_stays_quiet(tmp_path, s1_file, monkeypatch):
    """HOME missing (a container, a CI job): the design and FMU caches created it, matplotlib printed two lines
    without ``warning:`` and rebuilt its font cache on every run (+0.9 s)."""
    for var in ("UUV_COSIM_FMU_CACHE", "UUV_COSIM_DESIGN_CACHE"):   # the suite's own (conftest): the user's default
        monkeypatch.delenv(var, raising=False)
    home, tmp = tmp_path / "no-home", tmp_path / "tmp"
    tmp.mkdir()
    env = {"HOME": str(home), "XDG_CACHE_HOME": "", "XDG_CONFIG_HOME": "", "MPLCONFIGDIR": ""}
    for _ in range(2):  # the second run finds the first's font cache
        done = run_cli(["run", str(s1_file), "--stop", "2", "--out", str(tmp_path / "o"), "--overwrite"], tmp,
                       env=env)
        assert done.returncode == 0, done.stderr
        assert [x for x in done.stderr.splitlines() if not x.startswith("warning: ")] == [], done.stderr
    assert not home.exists()
    assert (tmp_path / "o" / "figure3.png").stat().st_size > 0
    assert any(p.name.startswith("fontlist") for p in (tmp / f"uuv-cosim-matplotlib-{os.getuid()}").iterdir())


@pytest.mark.parametrize("streams", ["stdout", "stdout and stderr"])
def test_a_run_whose_reader_left_completes_with_its_own_status(tmp_path, fmus, streams):
    """``uuv-cosim run ... | head -1``: the reader of the summary has gone (every write finds the pipe closed:
    its read end is closed here before the command starts). The run completes and exits with its own status,
    not as an internal error (it was exit 1 after a finished run, with a manifest saying "ok")."""
    read_end, write_end = os.pipe()
    os.close(read_end)
    err = write_end if streams == "stdout and stderr" else subprocess.PIPE
    try:
        ok = subprocess.run([sys.executable, "-m", "orchestration.cli", "run", str(feedthrough(tmp_path, fmus)),
                             "--out", str(tmp_path / "o")], stdin=subprocess.DEVNULL, stdout=write_end, stderr=err,
                            text=True, timeout=120)
        bad = subprocess.run([sys.executable, "-m", "orchestration.cli", "run", str(tmp_path / "missing.toml")],
                             stdin=subprocess.DEVNULL, stdout=write_end, stderr=err, text=True, timeout=120)
    finally:
        os.close(write_end)
    assert ok.returncode == 0, ok.stderr
    assert bad.returncode == 2, bad.stderr
    if streams == "stdout":
        assert "error" not in ok.stderr, ok.stderr
        (line,) = error_lines(bad.stderr)
        assert "missing.toml" in line
    manifest = json.loads((tmp_path / "o" / "manifest.json").read_text())
    assert manifest["status"] == "ok"
    rows = (tmp_path / "o" / "signals.csv").read_text().splitlines()[1:]
    assert [float(r.split(",")[0]) for r in rows] == pytest.approx([k / 10 for k in range(11)])  # 1 s at 0.1 s


@pytest.mark.parametrize("table", ['[[metrics]]\nname = "a"\nexpr = "f.String_output"\nkind = "final"\n',
                                   '[[plots]]\nfile = "a.png"\nsignals = ["f.String_output"]\n',
                                   '[[plots]]\nfile = "a.png"\nsignals = ["2 * f.Binary_output"]\n'])
def test_a_metric_or_figure_of_a_text_variable_is_refused_at_load(tmp_path, fmus, table):
    line = refused(feedthrough(tmp_path, fmus, table), tmp_path)
    assert "component 'f'" in line and "metrics and figures take numbers" in line


def test_a_figure_of_a_pattern_leaves_its_text_variables_out(tmp_path, fmus):
    path = feedthrough(tmp_path, fmus, '[[plots]]\nfile = "a.png"\nsignals = ["f.*_output"]\n')
    done = run_cli(["run", str(path), "--out", str(tmp_path / "o")])
    assert done.returncode == 0, done.stderr
    assert (tmp_path / "o" / "a.png").stat().st_size > 0


@pytest.mark.parametrize(("args", "said"), [
    (["--step", "5e-324"], "is not a whole number of steps"),
    (["--real-time", "1e-300"], "the real-time factor must be a number >= 1e-06"),
])
def test_absurd_time_options_are_refused(tmp_path, fmus, args, said):
    done = run_cli(["run", str(feedthrough(tmp_path, fmus)), "--out", str(tmp_path / "o"), *args])
    assert done.returncode == 2 and said in done.stderr and "Traceback" not in done.stderr


@pytest.mark.parametrize(("expr", "said"), [("-" * 100_000 + "f.Float64_continuous_output", "at most 10000"),
                                            ("-" * 400 + "f.Float64_continuous_output", "nested too deeply")])
def test_a_monstrous_metric_expression_is_refused_at_load(tmp_path, fmus, expr, said):
    line = refused(feedthrough(tmp_path, fmus, f'[[metrics]]\nname = "a"\nexpr = "{expr}"\nkind = "final"\n'),
                   tmp_path)
    assert "metric 'a'" in line and said in line


@pytest.mark.parametrize(("variable", "value", "said"), [
    ("Int32_input", 3_000_000_000, "outside the range of the Int32 variable"),
    ("UInt8_input", -1, "outside the range of the UInt8 variable"),
    ("Enumeration_input", 7, "outside the range the FMU declares for it: [1, 2]"),
    ("Float32_continuous_input", 1e300, "outside the range"),
])
def test_an_event_value_the_variable_cannot_hold_is_refused_at_load(tmp_path, fmus, variable, value, said):
    event = f'[[events]]\ntime = 0.5\nvariable = "f.{variable}"\nvalue = {value!r}\n'
    line = refused(feedthrough(tmp_path, fmus, event), tmp_path)
    assert f"component 'f', variable '{variable}': [[events]] value at t = 0.5 s:" in line and said in line


@pytest.mark.parametrize(("start", "said"), [("Enumeration_input = 99", "[1, 2]"),
                                             ("Float32_continuous_input = 1e300", "3.4028234663852886e+38")])
def test_a_start_value_beyond_an_enumeration_or_float32_is_refused_at_load(tmp_path, fmus, start, said):
    line = refused(feedthrough(tmp_path, fmus, start=start), tmp_path)
    assert "component 'f'" in line and said in line


def test_a_float32_start_value_at_its_largest_runs(tmp_path, fmus):
    path = feedthrough(tmp_path, fmus, start="Float32_continuous_input = 3.4028234663852886e38")
    done = run_cli(["run", str(path), "--out", str(tmp_path / "o"), "--no-plots"])
    assert done.returncode == 0, done.stderr


def without_binaries(fmu: Path, out: Path) -> Path:
    with zipfile.ZipFile(fmu) as src, zipfile.ZipFile(out, "w") as dst:
        for item in src.infolist():
            if not item.filename.startswith("binaries/"):
                dst.writestr(item, src.read(item))
    return out


def test_an_fmu_without_a_binary_for_this_machine_is_refused_at_load(tmp_path, fmus):
    bare = without_binaries(fmus[("Dahlquist", "2")], tmp_path / "Bare.fmu")
    path = write(tmp_path, f'[simulation]\nstop = 1.0\nstep = 0.1\n[components.d]\nfmu = "{bare}"\n')
    line = refused(path, tmp_path)
    assert "component 'd', variable 'fmu': the FMU cannot run on this machine: no binary for this platform" in line


@pytest.mark.parametrize("name", ["a/b", "../evil", "x" * 300])
def test_an_isolated_component_may_have_any_name_a_scenario_allows(tmp_path, fmus, name):
    path = write(tmp_path, f'[simulation]\nstop = 1.0\nstep = 0.1\n[components."{name}"]\n'
                           f'fmu = "{fmus[("Dahlquist", "2")]}"\n')
    inproc = run_cli(["run", str(path), "--out", str(tmp_path / "i"), "--no-plots"])
    isolated = run_cli(["run", str(path), "--out", str(tmp_path / "p"), "--no-plots", "--isolate", "all"])
    assert inproc.returncode == isolated.returncode == 0, isolated.stderr
    assert read_signals(tmp_path / "p" / "signals.csv").keys() == read_signals(tmp_path / "i" / "signals.csv").keys()
    assert (tmp_path / "p" / "signals.csv").read_bytes() == (tmp_path / "i" / "signals.csv").read_bytes()


def test_a_figure_name_too_long_for_the_file_system_is_refused_at_load(tmp_path, fmus):
    plot = f'[[plots]]\nfile = "{"a" * 300}.png"\nsignals = ["f.Float64_continuous_output"]\n'
    line = refused(feedthrough(tmp_path, fmus, plot), tmp_path)
    assert "has a part of 304 bytes; file systems take at most 255" in line


def test_a_report_that_cannot_be_written_is_one_line_and_the_rest_is_kept(tmp_path, s1_file):
    """A file size limit (what a full disk does to the last, largest file: report.html, over 1 MB for S1)."""
    def limited() -> None:
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # a write beyond the limit fails with EFBIG instead
        resource.setrlimit(resource.RLIMIT_FSIZE, (800_000, 800_000))

    out = tmp_path / "o"
    done = subprocess.run([sys.executable, "-m", "orchestration.cli", "run", str(s1_file), "--stop", "2", "--out",
                           str(out)], capture_output=True, text=True, timeout=300, preexec_fn=limited)
    assert done.returncode == 1, done.stderr
    (line,) = error_lines(done.stderr)
    assert line == f"error: {out / 'report.html'}: cannot write the report: File too large"
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["status"] == "ok" and manifest["report_error"] == line.removeprefix("error: ")
    assert "report.html" not in manifest["files"] and not (out / "report.html").exists()
    assert {"signals.csv", "metrics.json", "figure3.png"} <= {p.name for p in out.iterdir()}
    assert read_signals(out / "signals.csv")["time"][-1] == 2.0


@pytest.mark.parametrize("limit", [51_200, 4_096])
def test_results_cut_by_a_file_size_limit_are_never_recorded_as_complete(tmp_path, s1_file, limit):
    """What a full disk does to the results: signals.csv cut mid-row with a manifest saying 'ok' (a 50 kB limit),
    or an internal error and manifest.json itself cut into invalid JSON (4 kB). Now one line, exit status 1, and
    a manifest that is whole JSON saying 'write_error' whenever it can be written at all."""
    def limited() -> None:
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # a write beyond the limit fails with EFBIG instead
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

    out = tmp_path / "o"
    done = subprocess.run([sys.executable, "-m", "orchestration.cli", "run", str(s1_file), "--stop", "2",
                           "--no-plots", "--out", str(out)], capture_output=True, text=True, timeout=300,
                          preexec_fn=limited)
    assert done.returncode == 1, done.stderr
    (line,) = error_lines(done.stderr)
    assert "File too large" in line and "internal error" not in line, line
    if limit > 10_000:  # room for the manifest
        manifest = json.loads((out / "manifest.json").read_text())
        assert manifest["status"] == "write_error" and "File too large" in manifest["fault"]
    else:
        assert not (out / "manifest.json").exists() or json.loads((out / "manifest.json").read_text())
    assert not [p for p in out.iterdir() if p.name.endswith(".part")]


@pytest.mark.parametrize("files", [7])
def test_too_few_file_descriptors_is_named_as_the_limit_it_is(tmp_path, s1_file, files):
    """``ulimit -n 7``: an internal error ("a defect of uuv-cosim") with no manifest; now the limit is named."""
    def limited() -> None:
        resource.setrlimit(resource.RLIMIT_NOFILE, (files, files))

    done = subprocess.run([sys.executable, "-m", "orchestration.cli", "run", str(s1_file), "--stop", "2",
                           "--no-plots", "--out", str(tmp_path / "o")], capture_output=True, text=True,
                          timeout=300, preexec_fn=limited)
    assert done.returncode == 1, done.stderr
    (line,) = error_lines(done.stderr)
    assert "Too many open files" in line and "a limit of this machine or account was reached (open files: ulimit -n)" \
        in line and "internal error" not in line, line


def test_too_few_file_descriptors_for_isolated_fmus_is_named_as_the_limit_it_is(tmp_path, s1_file):
    """``ulimit -n`` too small for the workers' sockets, pipes and shared buffers (``--isolate all``): when the
    master's pipes were refused, the FMU was said to have crashed its process (the master's own SIGKILL, after 10 s);
    when the worker could not be started, the line did not name the limit. Limits 10-40 reach both places."""
    seen = set()
    for files in range(10, 41, 3):
        tmp = tmp_path / f"tmp{files}"
        tmp.mkdir()
        done = subprocess.run([sys.executable, "-m", "orchestration.cli", "run", str(s1_file), "--stop", "0.5",
                               "--no-plots", "--isolate", "all", "--out", str(tmp_path / f"o{files}")],
                              capture_output=True, text=True, timeout=300, env={**os.environ, "TMPDIR": str(tmp)},
                              preexec_fn=lambda n=files: resource.setrlimit(resource.RLIMIT_NOFILE, (n, n)))
        if done.returncode == 0:
            continue
        assert done.returncode == 1, done.stderr
        (line,) = error_lines(done.stderr)
        assert line.endswith("Too many open files: a limit of this machine or account was reached "
                             "(open files: ulimit -n)"), (files, line)
        assert "crashed" not in line and "SIGKILL" not in line
        seen.add("bind" if "cannot connect to the process hosting the FMU" in line else "load")
        assert list(tmp.iterdir()) == []  # no worker's folder left
    assert seen == {"load", "bind"}


def test_a_run_killed_at_its_cpu_time_limit_is_named_so(tmp_path, s1_file):
    """``ulimit -t 1``: the guard blamed the controller FMU, in whose call the SIGKILL landed, and told the user to
    isolate it; the manifest stayed 'running'."""
    def limited() -> None:
        resource.setrlimit(resource.RLIMIT_CPU, (1, 1))

    out = tmp_path / "o"
    done = subprocess.run([sys.executable, "-m", "orchestration.cli", "run", str(s1_file), "--stop", "400",
                           "--no-plots", "--out", str(out)], capture_output=True, text=True, timeout=300,
                          preexec_fn=limited)
    assert done.returncode == 128 + signal.SIGKILL, done.stderr
    (line,) = error_lines(done.stderr)
    assert line.startswith("error: the run's process was killed at its CPU-time limit (ulimit -t: 1 s;"), line
    assert "--isolate" not in line
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["status"] == "crashed" and manifest["fault"] == line.removeprefix("error: ")
    assert (out / "signals.csv").read_text().startswith("time,")  # the rows streamed before the kill, if any


def test_an_output_folder_removed_during_the_run_is_a_write_error_and_not_recreated(tmp_path, s1_file):
    """It was exit 0 with a manifest saying 'ok' in a folder the figure and report recreated, signals.csv gone
    (with --no-plots an internal error)."""
    import time

    out = tmp_path / "o"
    proc = subprocess.Popen([sys.executable, "-m", "orchestration.cli", "run", str(s1_file), "--stop", "6",
                             "--real-time", "2", "--out", str(out)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and not (
            (out / "manifest.json").is_file() and '"running"' in (out / "manifest.json").read_text()):
        time.sleep(0.05)
    import shutil

    shutil.rmtree(out)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 1, err
    (line,) = error_lines(err)
    assert line == f"error: {out}: cannot write the results: the output folder was removed during the run"
    assert not out.exists()


def test_files_of_the_wrong_kind_are_named_for_what_they_are(tmp_path, fmus):
    not_zip = tmp_path / "empty.ssp"
    not_zip.write_text("")
    assert "not an SSP archive: an .ssp file is a zip archive" in refused(not_zip, tmp_path)
    line = refused(fmus[("Dahlquist", "2")], tmp_path)
    assert "an FMU is not a scenario" in line and "'uuv-cosim inspect' or 'validate' describe an FMU" in line


def test_a_scenario_with_a_utf8_byte_order_mark_runs(tmp_path, fmus):
    path = tmp_path / "bom.toml"
    path.write_bytes(b"\xef\xbb\xbf" + feedthrough(tmp_path, fmus).read_bytes())
    done = run_cli(["run", str(path), "--out", str(tmp_path / "o"), "--no-plots"])
    assert done.returncode == 0, done.stderr


def test_an_ssp_archive_that_expands_beyond_its_limit_is_refused_before_extraction(tmp_path, monkeypatch):
    from orchestration import ssp_import
    from orchestration.errors import ScenarioError

    bomb = tmp_path / "bomb.ssp"
    with zipfile.ZipFile(bomb, "w", compression=zipfile.ZIP_DEFLATED) as z:
        z.writestr("SystemStructure.ssd", "<x/>")
        z.writestr("resources/zeros.bin", bytes(20 * 2**20))
    assert bomb.stat().st_size < 2**20
    monkeypatch.setattr(ssp_import, "MAX_ARCHIVE_BYTES", 10 * 2**20)
    monkeypatch.setattr(ssp_import, "temporary_folder", lambda prefix: pytest.fail("extracted"))
    with pytest.raises(ScenarioError, match="the archive expands to 20 MiB, more than the 10 MiB"):
        ssp_import.import_ssp(bomb, stop=1.0)


def test_two_figures_into_one_file_and_a_malformed_set_are_refused_naming_the_file(tmp_path, fmus):
    plot = '[[plots]]\nfile = "{}"\nsignals = ["f.Float64_continuous_output"]\n'
    path = feedthrough(tmp_path, fmus, plot.format("a.png") + plot.format("./a.png"))
    assert "[[plots]] #2 writes './a.png', as [[plots]] #1 does" in refused(path, tmp_path)
    line = refused(feedthrough(tmp_path, fmus), tmp_path, "--set", "f.Int32_input")
    assert line.startswith(f"error: {tmp_path / 's.toml'}, variable '--set': --set: expected component.variable=value")


@pytest.mark.parametrize(("top", "extra", "said"), [
    ("name = 5\n", "", "the scenario: name must be a string, got int 5"),
    ('description = ["a"]\n', "", "the scenario: description must be a string"),
    ("", '[[plots]]\nfile = "a.png"\ntitle = { a = 1 }\nsignals = ["f.Float64_continuous_output"]\n',
     "[[plots]] #1: title must be a string"),
])
def test_text_entries_of_other_types_are_refused(tmp_path, fmus, top, extra, said):
    path = feedthrough(tmp_path, fmus, extra)
    path.write_text(top + path.read_text())
    assert said in refused(path, tmp_path)


@pytest.mark.parametrize("value", ["[" * 100_000 + "]" * 100_000, "{b=" * 5000 + "1" + "}" * 5000])
def test_a_scenario_or_sweep_nested_too_deeply_for_the_parser_is_refused(tmp_path, fmus, value):
    """Arrays or inline tables within each other thousands deep: Python's recursive TOML parser raised
    RecursionError, an internal error (exit 1), in a scenario, a sweep file and a --set value."""
    path = feedthrough(tmp_path, fmus, f"extra = {value}\n")
    assert refused(path, tmp_path).endswith("not valid TOML: arrays or inline tables nested too deeply")
    line = refused(feedthrough(tmp_path, fmus), tmp_path, "--set", f"f.Float64_continuous_input={value[:9000]}")
    assert "component 'f', variable 'Float64_continuous_input'" in line and "internal error" not in line
    sweep = write(tmp_path, f'scenario = "{path}"\nextra = {value}\n', "deep.sweep.toml")
    done = run_cli(["sweep", str(sweep), "--out", str(tmp_path / "sw")])
    assert done.returncode == 2, done.stderr
    (line,) = error_lines(done.stderr)
    assert line == f"error: {sweep}: not valid TOML: arrays or inline tables nested too deeply"


def test_a_sweep_file_that_is_not_utf8_is_refused(tmp_path):
    sweep = tmp_path / "s.sweep.toml"
    sweep.write_bytes(b'scenario = "s.toml"\n# caf\xe9\n')
    done = run_cli(["sweep", str(sweep), "--out", str(tmp_path / "sw")])
    assert done.returncode == 2, done.stderr
    (line,) = error_lines(done.stderr)
    assert line.startswith(f"error: {sweep}: not valid TOML: 'utf-8' codec can't decode byte 0xe9")


def test_an_extends_chain_longer_than_its_limit_is_refused(tmp_path, fmus):
    """1200 files each extending the next: RecursionError, an internal error; now a limit of 100, named."""
    from orchestration.scenario import MAX_EXTENDS_DEPTH

    last = feedthrough(tmp_path, fmus)
    for i in reversed(range(MAX_EXTENDS_DEPTH + 1)):
        nxt = last.name if i == MAX_EXTENDS_DEPTH else f"c{i + 1}.toml"
        write(tmp_path, f'extends = "{nxt}"\nname = "c{i}"\n', f"c{i}.toml")
    line = refused(tmp_path / "c0.toml", tmp_path)
    assert line == (f"error: {tmp_path / f'c{MAX_EXTENDS_DEPTH}.toml'}, variable 'extends': 'extends' chains more than "
                    f"{MAX_EXTENDS_DEPTH} files, from {tmp_path / 'c0.toml'}")
    done = run_cli(["run", str(tmp_path / "c2.toml"), "--out", str(tmp_path / "o1"), "--no-plots"])
    assert done.returncode == 0, done.stderr  # c2 ... c100 and the Feedthrough's file: 100 files, within the limit


@pytest.mark.parametrize(("old", "new", "said"), [
    ('from = "controller.omega[1:4]"\nto = "plant.omega[1:4]"',
     'from = "controller.omega[1:1000000000]"\nto = "plant.omega[1:1000000000]"',
     "'controller.omega[1:1000000000]' names omega[5], omega[6], omega[7], omega[8] ..., which the FMU does not "
     "have (it has omega[1:4])"),
    ('max_step = 0.001 }', 'max_step = 0.001, "x0[1:1000000000]" = 0.0 }',
     "'plant.x0[1:1000000000]' names x0[13], x0[14], x0[15], x0[16] ..., which the FMU does not have "
     "(it has x0[1:12])"),
])
def test_a_range_far_beyond_the_fmus_variables_is_refused_at_once(tmp_path, s1_file, old, new, said):
    """A typo such as [1:1000000000] in a connection or a start value: the master built the billion names before it
    compared them with the FMU's (8.6 GB and more than a minute); now the first missing names at once."""
    text = s1_file.read_text()
    assert old in text
    path = write(tmp_path, text.replace(old, new, 1).replace('"../fmus/', f'"{s1_file.parent.parent}/fmus/'))
    assert said in refused(path, tmp_path)


@pytest.mark.parametrize(("given", "said"), [
    ("folder", "is a folder, not an FMU file (an FMU is a zip archive, usually named *.fmu)"),
    ("/dev/null", "is not a regular file (a pipe, a device, standard input): give the FMU file itself"),
    ("missing.fmu", "FMU file not found"),
])
def test_an_fmu_path_that_is_not_a_regular_file_is_named_for_what_it_is(tmp_path, given, said):
    """``inspect``, and a component's ``fmu``, on a folder or a device said "FMU file not found" though it was there."""
    path = Path(given) if given.startswith("/") else tmp_path / given
    if given == "folder":
        path.mkdir()
    done = run_cli(["inspect", str(path)])
    assert done.returncode == 2 and error_lines(done.stderr) == [f"error: {path}: {said}"], done.stderr
    scenario = write(tmp_path, f'[simulation]\nstop = 1.0\nstep = 0.1\n[components.d]\nfmu = "{path}"\n')
    assert refused(scenario, tmp_path) == f"error: {scenario}, component 'd', variable 'fmu': {said} ({path})"


_ENTITY_BOMB = ('<!DOCTYPE d [\n<!ENTITY a "aaaaaaaaaa">\n'
                + "".join(f'<!ENTITY {chr(98 + i)} "{("&" + chr(97 + i) + ";") * 10}">\n' for i in range(9)) + "]>\n")
"""An XML document type whose entity ``&j;`` expands to 10^10 characters (a "billion laughs")."""


def test_an_fmu_whose_model_description_expands_its_entities_without_end_is_refused(tmp_path, fmus):
    """A modelDescription.xml with a billion laughs (fmpy reads it with lxml): refused in one line, exit 2, at once,
    by run and validate (the parsers' amplification limits: libxml2's, expat's), never expanded into memory."""
    bomb = tmp_path / "Bomb.fmu"
    with zipfile.ZipFile(fmus[("Dahlquist", "2")]) as src, zipfile.ZipFile(bomb, "w") as dst:
        for item in src.infolist():
            data = src.read(item)
            if item.filename == "modelDescription.xml":
                text = data.decode("utf-8").replace("<fmiModelDescription", _ENTITY_BOMB + "<fmiModelDescription", 1)
                data = text.replace('description="', 'description="&j;', 1).encode("utf-8")
            dst.writestr(item, data)
    path = write(tmp_path, f'[simulation]\nstop = 1.0\nstep = 0.1\n[components.d]\nfmu = "{bomb}"\n')
    line = refused(path, tmp_path)
    assert "component 'd', variable 'fmu': cannot read the model description" in line and "amplification" in line
    done = run_cli(["validate", str(bomb)])
    assert done.returncode == 2 and "Traceback" not in done.stderr
    (line,) = error_lines(done.stderr)
    assert "modelDescription.xml is not valid XML" in line and "amplification" in line


@pytest.mark.parametrize("kind", ["ssp", "osp"])
def test_a_system_file_whose_entities_expand_without_end_is_refused(tmp_path, kind):
    """The same in the system files of other tools: an SSP's SystemStructure.ssd, an OSP configuration."""
    if kind == "ssp":
        path = tmp_path / "bomb.ssp"
        ssd = ('<ssd:SystemStructureDescription xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription" '
               'version="1.0" name="&j;"><ssd:System name="s"/></ssd:SystemStructureDescription>')
        with zipfile.ZipFile(path, "w") as z:
            z.writestr("SystemStructure.ssd", '<?xml version="1.0"?>\n' + _ENTITY_BOMB + ssd)
    else:
        path = tmp_path / "OspSystemStructure.xml"
        path.write_text('<?xml version="1.0"?>\n' + _ENTITY_BOMB + '<OspSystemStructure '
                        'xmlns="http://opensimulationplatform.com/MSMI/OSPSystemStructure" version="0.1"><Simulators>'
                        '<Simulator name="&j;" source="x.fmu"/></Simulators></OspSystemStructure>')
    line = refused(path, tmp_path, "--stop", "1")
    assert "not valid XML" in line and "amplification" in line and str(path) in line


@pytest.mark.parametrize("member", ["/tmp/uuv-cosim-slip", "../../slip.txt", "resources/../../slip.txt"])
def test_an_fmu_with_a_member_outside_its_archive_is_refused_by_validate_and_run(tmp_path, fmus, member):
    slip = tmp_path / "Slip.fmu"
    with zipfile.ZipFile(fmus[("Dahlquist", "2")]) as src, zipfile.ZipFile(slip, "w") as dst:
        for item in src.infolist():
            dst.writestr(item, src.read(item))
        dst.writestr(member, "outside")
    done = run_cli(["validate", str(slip)])
    assert done.returncode == 2 and f"archive member '{member}' points outside the archive" in done.stderr
    path = write(tmp_path, f'[simulation]\nstop = 1.0\nstep = 0.1\n[components.d]\nfmu = "{slip}"\n')
    line = refused(path, tmp_path)
    assert "component 'd', variable 'fmu'" in line and f"member '{member}' points outside" in line
    assert not Path("/tmp/uuv-cosim-slip").exists()

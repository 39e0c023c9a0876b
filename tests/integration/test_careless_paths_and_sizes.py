"""Careless inputs of stop 26's battery: paths that cannot be looked up, sizes without a bound, options given
empty. Each was an internal error, minutes of work or a silent surprise; each is now one line, exit status 2.

The FMUs are the Modelica Reference-FMUs (Feedthrough, FMI 2.0), compiled from their BSD sources.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest
from helpers import error_lines, run_cli
from helpers import refused_in_one_line as one_line
from helpers import write_file as write

pytestmark = pytest.mark.integration

LONG = "L" * 300  # a file name over NAME_MAX (255 bytes)


def scenario(tmp_path: Path, fmus, body: str = "", name: str = "s.toml") -> Path:
    fmu = fmus[("Feedthrough", "2")]
    path = tmp_path / name
    path.write_text(f'[simulation]\nstop = 1.0\nstep = 0.1\n[components.a]\nfmu = "{fmu}"\n{body}')
    return path


@pytest.fixture
def link_loop(tmp_path: Path) -> Path:
    (tmp_path / "loop2.toml").symlink_to("loop1.toml")
    (tmp_path / "loop1.toml").symlink_to("loop2.toml")
    return tmp_path / "loop1.toml"


def test_a_file_name_too_long_is_named_in_every_command(tmp_path: Path, fmus) -> None:
    """``OSError: [Errno 36] File name too long`` was an internal error for every input path but ``--out``."""
    s = scenario(tmp_path, fmus)
    cases = [["run", str(tmp_path / f"{LONG}.toml"), "--out", str(tmp_path / "o")],
             ["inspect", str(tmp_path / f"{LONG}.fmu")],
             ["validate", str(tmp_path / f"{LONG}.fmu")],
             ["run", str(tmp_path / f"{LONG}.ssp"), "--out", str(tmp_path / "o")],
             ["sweep", str(tmp_path / f"{LONG}.toml"), "--out", str(tmp_path / "o")],
             ["run", str(s), "--replace", f"a={tmp_path / LONG}.fmu", "--out", str(tmp_path / "o")]]
    for args in cases:
        line = one_line(args, tmp_path)
        assert "file name too long" in line and "a name of 30" in line and "at most 255 bytes a name" in line, line
    assert not (tmp_path / "o").exists()


def test_long_names_inside_a_scenario_name_the_scenario_and_its_key(tmp_path: Path, fmus) -> None:
    extends = tmp_path / "e.toml"
    extends.write_text(f'extends = "{LONG}.toml"\n')
    line = one_line(["validate", str(extends)], tmp_path)
    assert line.startswith(f"error: {extends}, variable 'extends'") and "file name too long" in line
    component = scenario(tmp_path, fmus, name="c.toml").read_text().replace('fmu = "', f'fmu = "{LONG}', 1)
    (tmp_path / "c.toml").write_text(component)
    assert "file name too long" in one_line(["validate", str(tmp_path / "c.toml")], tmp_path)


def test_a_loop_of_symbolic_links_is_named_as_such(tmp_path: Path, fmus, link_loop: Path) -> None:
    """``RuntimeError: Symlink loop from ...`` (pathlib) was an internal error; a loop given to ``run`` was
    "scenario file not found"."""
    s = scenario(tmp_path, fmus)
    assert "a loop of symbolic links" in one_line(["inspect", str(link_loop)], tmp_path)
    line = one_line(["run", str(link_loop), "--out", str(tmp_path / "o")], tmp_path)
    assert "is a symbolic link that leads nowhere (a loop, or a missing target)" in line
    line = one_line(["run", str(s), "--replace", f"a={link_loop}", "--out", str(tmp_path / "o")], tmp_path)
    assert "component 'a', variable 'fmu'" in line and "a loop of symbolic links" in line
    e = write(tmp_path, 'extends = "loop1.toml"\n', "e.toml")
    line = one_line(["validate", str(e)], tmp_path)
    assert "variable 'extends'" in line and "a loop of symbolic links" in line


@pytest.mark.parametrize(("target", "words"), [
    ("/tmp", "is a folder, not a scenario file"),
    ("/dev/zero", "is not a regular file (a pipe, a device, standard input)"),
    ("fifo", "is not a regular file (a pipe, a device, standard input)"),
    ("nothere.toml", "scenario file 'nothere.toml' not found"),
])
def test_extends_names_what_its_target_is(tmp_path: Path, target: str, words: str) -> None:
    """A folder, a device or a pipe named by ``extends`` was "scenario file ... not found"."""
    os.mkfifo(tmp_path / "fifo")
    e = write(tmp_path, f'extends = "{target}"\n', "e.toml")
    line = one_line(["validate", str(e)], tmp_path)
    assert "variable 'extends'" in line and words in line, line


def test_a_fleet_count_with_extra_zeros_is_refused_at_once(tmp_path: Path, fmus) -> None:
    """``count = 100000000`` took 1.9 GB and was still expanding after 120 s."""
    s = scenario(tmp_path, fmus, '[fleet]\ntemplate = ["a"]\ncount = 100000000\n')
    line = one_line(["validate", str(s)], tmp_path)
    assert "variable 'count'" in line and "would make 100000000 components; at most 10000" in line, line


def test_a_fleet_at_the_limit_validates(tmp_path: Path, fmus) -> None:
    """10000 components: the stepping order was cubic in the components (1000 took 5 s, 10000 did not end)."""
    s = scenario(tmp_path, fmus, '[fleet]\ntemplate = ["a"]\ncount = 10000\n')
    done = run_cli(["validate", str(s)], timeout=240)
    assert done.returncode == 0, done.stderr[-2000:]
    assert "a_10000" in done.stdout  # its report lists every vehicle built


def test_inheriting_variants_suggests_only_sections_that_can_be_inherited(tmp_path: Path, fmus) -> None:
    scenario(tmp_path, fmus, name="base.toml")
    e = write(tmp_path, 'extends = { file = "base.toml", sections = ["variants"] }\n', "e.toml")
    line = one_line(["validate", str(e)], tmp_path)
    assert "'variants' is not a section a scenario can inherit" in line
    assert "did you mean 'variants'" not in line and "'variants' or" not in line, line


def test_compare_with_an_empty_variants_option_is_refused(tmp_path: Path, fmus) -> None:
    """``--variants ''`` ran every variant of the file (``--variants ','`` was refused)."""
    s = scenario(tmp_path, fmus, '[variants.v]\nstart_values = { a = { Float64_fixed_parameter = 2.0 } }\n')
    line = one_line(["compare", str(s), "--variants", "", "--out", str(tmp_path / "c")], tmp_path)
    assert "variable '--variants'" in line and "has an empty name" in line
    assert not (tmp_path / "c").exists()


def test_a_sweep_file_or_its_scenario_that_is_a_pipe_or_a_folder_is_named_so(tmp_path: Path) -> None:
    """Both were "... file not found"."""
    os.mkfifo(tmp_path / "fifo.toml")
    line = one_line(["sweep", str(tmp_path / "fifo.toml"), "--out", str(tmp_path / "o")], tmp_path)
    assert "is not a regular file (a pipe, a device, standard input)" in line, line
    sweep = write(tmp_path, '[sweep]\nscenario = "/tmp"\n[[parameters]]\nname = "a.x"\nkind = "list"\n'
                            'values = [1.0]\n', "sw.toml")
    line = one_line(["sweep", str(sweep), "--out", str(tmp_path / "o")], tmp_path)
    assert "variable 'scenario'" in line and "/tmp is a folder, not a scenario file" in line, line


PLOT = '[[plots]]\nfile = "p.png"\nsignals = ["a.Int32_output", "a.Float64_continuous_output"]\n'


@pytest.mark.parametrize(("extra", "key"), [('title = "$\\\\frac{1}{$"\n', "title"), ('ylabel = "$x^$"\n', "ylabel"),
                                            ('labels = ["$\\\\undefinedcmd$", "y"]\n', "labels")])
def test_a_label_matplotlib_cannot_draw_is_refused_before_the_run(tmp_path: Path, fmus, extra: str,
                                                                    key: str) -> None:
    """Bad mathtext was found when the figure was drawn, after the run: manifest "ok", then exit status 1."""
    s = scenario(tmp_path, fmus, PLOT + extra)
    line = one_line(["run", str(s), "--out", str(tmp_path / "o")], tmp_path)
    assert f"variable '{key}'" in line and "is not valid mathtext" in line, line
    assert not (tmp_path / "o" / "signals.csv").exists()


def test_one_axis_with_named_lines_and_a_literal_dollar_is_drawn(tmp_path: Path, fmus) -> None:
    """``labels`` beside ``signals`` (one axis) was refused as an unknown key although the docs describe it; a
    single dollar is no mathtext (matplotlib's rule) and passes."""
    s = scenario(tmp_path, fmus, PLOT + 'labels = ["$x_1$", "y"]\nylabel = "cost in $"\ntitle = "one axis"\n')
    done = run_cli(["run", str(s), "--out", str(tmp_path / "o"), "--no-progress"])
    assert done.returncode == 0, done.stderr
    png = tmp_path / "o" / "p.png"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    from orchestration.scenario import load_scenario

    (plot,) = load_scenario(s).plots
    assert [p.labels for p in plot.panels] == [["$x_1$", "y"]] and plot.panels[0].ylabel == "cost in $"
    assert plot.title == "one axis" and plot.signals == ["a.Int32_output", "a.Float64_continuous_output"]


def test_too_many_panels_or_figures_are_refused(tmp_path: Path, fmus) -> None:
    """300 panels took 36 s and 490 MB to draw after the run (2000 did not end)."""
    panels = '[[plots.panels]]\nsignals = ["a.Int32_output"]\n' * 41
    s = scenario(tmp_path, fmus, '[[plots]]\nfile = "p.png"\n' + panels)
    line = one_line(["validate", str(s)], tmp_path)
    assert "variable 'panels'" in line and "41 panels; a figure has at most 40" in line, line
    figures = "".join(f'[[plots]]\nfile = "p{i}.png"\nsignals = ["a.Int32_output"]\n' for i in range(1001))
    s = scenario(tmp_path, fmus, figures, name="f.toml")
    assert "1001 [[plots]]; a scenario draws at most 1000 figures" in one_line(["validate", str(s)], tmp_path)


@pytest.mark.parametrize(("body", "words"), [
    ('[components."a\\u200b"]\nfmu = "FMU"\n', "component 'a\\u200b'"),  # looks like 'a' in every message
    ('[[metrics]]\nname = "a\\nb"\nkind = "final"\nexpr = "a.Int32_output"\n', "[[metrics]] #1: the name 'a\\nb'"),
    ('[[plots]]\nfile = "a\\u001b[31m.png"\nsignals = ["a.Int32_output"]\n', "plot file name 'a\\x1b[31m.png'"),
    ('[[plots]]\nfile = "b\\ufeff.png"\nsignals = ["a.Int32_output"]\n', "U+FEFF ZERO WIDTH NO-BREAK SPACE"),
])
def test_invisible_characters_in_names_are_refused(tmp_path: Path, fmus, body: str, words: str) -> None:
    """A zero-width space made a second component look like 'a'; a newline in a metric's name split the printed
    line; a terminal escape in a plot's file name made a file named so."""
    s = scenario(tmp_path, fmus, body.replace("FMU", str(fmus[("Feedthrough", "2")])))
    line = one_line(["run", str(s), "--out", str(tmp_path / "o")], tmp_path)
    assert "invisible or control characters" in line and words in line, line
    assert "\x1b" not in line and not (tmp_path / "o" / "signals.csv").exists()


def test_a_plot_file_with_no_name_before_its_suffix_is_refused(tmp_path: Path, fmus) -> None:
    """``file = ".png"`` wrote ``.png.png``."""
    s = scenario(tmp_path, fmus, '[[plots]]\nfile = ".png"\nsignals = ["a.Int32_output"]\n')
    assert "has no name before its suffix" in one_line(["validate", str(s)], tmp_path)


@pytest.mark.parametrize(("variant", "words"), [
    ('simulation = { stop = "x" }', "variant 'v': simulation.stop must be a number"),
    ('start_values = { zz = { k = 1 } }', "variant 'v': [variants.v].start_values: unknown component 'zz'"),
    ('start_values = { a = 1 }', "variant 'v': [variants.v].start_values.a must be a table"),
    ('start_values = { a = { Float64_fixed_paramter = 2.0 } }', "variant 'v'"),
])
def test_validate_checks_every_variant(tmp_path: Path, fmus, variant: str, words: str) -> None:
    """``validate`` without ``--variant`` checked the base scenario only: a variant that does not load passed, and
    failed at ``run --variant`` or ``compare``. Nothing is reported OK before the error."""
    s = scenario(tmp_path, fmus, f"[variants.good]\n[variants.v]\n{variant}\n")
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    done = run_cli(["validate", str(s)], tmp)
    assert done.returncode == 2 and words in done.stderr and "OK" not in done.stdout, (done.stdout, done.stderr)
    assert len(error_lines(done.stderr)) == 1


def test_validate_reports_the_variants_it_checked(tmp_path: Path, fmus) -> None:
    s = scenario(tmp_path, fmus,
                 "[variants.good]\n[variants.v]\nstart_values = { a = { Float64_fixed_parameter = 2.0 } }\n")
    done = run_cli(["validate", str(s)])
    assert done.returncode == 0 and "variants checked: good, v" in done.stdout, done.stderr


@pytest.mark.parametrize(("body", "where"), [
    ('[[events]]\ntime = 9{}\nvariable = "a.Float64_continuous_input"\nvalue = 1.0\n', "events[0].time"),
    ('[[metrics]]\nname = "m"\nkind = "final"\nexpr = "a.Int32_output"\nwindow = [0, 9{}]\n', "metrics[0].window[1]"),
])
def test_an_integer_of_hundreds_of_digits_is_refused_naming_its_key(tmp_path: Path, fmus, body: str,
                                                                    where: str) -> None:
    """tomllib reads integers of any size: a 400-digit event time was ``OverflowError`` (an internal error)."""
    s = scenario(tmp_path, fmus, body.format("9" * 399))
    line = one_line(["validate", str(s)], tmp_path)
    assert f"the integer of 400 digits at '{where}' is beyond the range of 64-bit integers" in line, line


def test_a_nul_in_a_string_start_value_is_refused(tmp_path: Path, fmus) -> None:
    """FMI's strings end at their first NUL: 'a\\u0000b' was given to the FMU as 'a', without a word."""
    s = scenario(tmp_path, fmus, 'start_values = { String_input = "a\\u0000b" }\n')
    line = one_line(["run", str(s), "--out", str(tmp_path / "o")], tmp_path)
    assert "variable 'String_input'" in line and "holds a NUL character" in line and "'a\\x00b'" in line, line


def test_a_metric_that_is_not_a_number_is_warned_of(tmp_path: Path, fmus) -> None:
    """``expr = "x / 0"`` and a window between two samples gave null in metrics.json without a word."""
    metrics = ('[[metrics]]\nname = "ratio"\nkind = "final"\nexpr = "a.Float64_continuous_output / 0"\n'
               '[[metrics]]\nname = "between"\nkind = "mean"\nexpr = "a.Int32_output"\nwindow = [0.55, 0.55]\n'
               '[[metrics]]\nname = "fine"\nkind = "final"\nexpr = "a.Int32_output"\n')
    s = scenario(tmp_path, fmus, metrics)
    done = run_cli(["run", str(s), "--out", str(tmp_path / "o"), "--no-plots", "--no-progress"])
    assert done.returncode == 0, done.stderr
    warned = [line for line in done.stderr.splitlines() if line.startswith("warning: metric")]
    assert [w.split("'")[1] for w in warned] == ["ratio", "between"], done.stderr
    assert all("(written as null)" in w for w in warned)


def test_an_event_value_of_the_wrong_type_is_called_an_event_value(tmp_path: Path, fmus) -> None:
    """It was reported as "start value 2.5 does not fit the Integer variable"."""
    s = scenario(tmp_path, fmus, '[[events]]\ntime = 0.5\nvariable = "a.Int32_input"\nvalue = 2.5\n')
    line = one_line(["run", str(s), "--out", str(tmp_path / "o")], tmp_path)
    assert "variable 'Int32_input': [[events]] value at t = 0.5 s: 2.5 does not fit the Integer variable" in line


@pytest.mark.parametrize(("args", "body", "where"), [
    (["--set", "a.Float64_fixed_paramter=1"], "", "--set"),
    (["--variant", "v"], "[variants.v]\nstart_values = { a = { Float64_fixed_paramter = 2.0 } }\n",
     "[variants.v].start_values"),
])
def test_a_misspelt_start_value_names_where_it_was_given(tmp_path: Path, fmus, args: list[str], body: str,
                                                         where: str) -> None:
    """A misspelt ``--set`` was reported as ``start_values: ...``, as if the file had it."""
    s = scenario(tmp_path, fmus, body)
    line = one_line(["run", str(s), *args, "--out", str(tmp_path / "o")], tmp_path)
    assert f"variable 'Float64_fixed_paramter': {where}: component 'a' (Feedthrough) has no variable" in line, line
    assert "did you mean 'Float64_fixed_parameter'" in line


@pytest.mark.parametrize("var", ["UUV_COSIM_FMU_CACHE", "UUV_COSIM_DESIGN_CACHE"])
def test_a_relative_cache_folder_is_taken_from_the_working_folder(tmp_path, s1_file, var):
    """``UUV_COSIM_FMU_CACHE=relcache``: every PythonFMU FMU failed at fmi2Instantiate (fmpy: "relative path can't
    be expressed as a file URI"). Now the folder is the working folder's ``relcache``, and the run is ok."""
    work = tmp_path / "work"
    work.mkdir()
    done = run_cli(["run", str(s1_file), "--stop", "0.5", "--no-plots", "--out", str(tmp_path / "o")],
                   cwd=work, env={var: "relcache"})
    assert done.returncode == 0, done.stderr
    assert any((work / "relcache").iterdir())

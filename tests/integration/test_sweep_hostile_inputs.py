"""Sweep files a probe found ending in an internal error, a lost table, a run failed in a worker or a wrong message.

Each is now one line naming the sweep file, the component and the variable and the entry of the sweep file at
fault (``parameters[0].values[1]``), exit status 2, before the output folder is written and before any Dask worker
starts; or, where the input is legitimate (a String parameter), a sweep that runs and tables its values. The FMU
is the Modelica Reference-FMUs' Feedthrough (FMI 3.0: a variable of every type; ``tests/c_fmus.py``).
"""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd
import pytest
from helpers import error_lines, gain_description_fmu, run_cli
from helpers import write_file as write

from orchestration.errors import ScenarioError
from orchestration.sweep import expand_runs, load_sweep, run_sweep, write_tables

pytestmark = pytest.mark.integration

HEAD = '[sweep]\nscenario = "scenario.toml"\nrun_seed_to = []\n'


def _list(name: str, values: str, extra: str = "") -> str:
    return f'[[parameters]]\nname = "{name}"\nkind = "list"\nvalues = {values}\n{extra}'


@pytest.fixture
def feedthrough(tmp_path: Path, reference_fmu_files: dict[tuple[str, str], Path]) -> Path:
    """scenario.toml: the FMI 3.0 Feedthrough ``a`` alone for 0.5 s at 0.1 s, with a metric; returns its folder."""
    fmu = reference_fmu_files[("Feedthrough", "3")]
    write(tmp_path, f'[simulation]\nstop = 0.5\nstep = 0.1\n[components.a]\nfmu = "{fmu}"\n[[metrics]]\n'
                    'name = "last"\nkind = "final"\nexpr = "a.Float64_continuous_output"\n', "scenario.toml")
    return tmp_path


def _sweep(folder: Path, body: str, head: str = HEAD) -> Path:
    return write(folder, head + body, "sweep.toml")


def _refused_up_front(sweep: Path, out: Path) -> str:
    """The message of the ScenarioError :func:`run_sweep` raises before it writes the output folder."""
    with pytest.raises(ScenarioError) as info:
        run_sweep(load_sweep(sweep), out, workers=1, progress=False)
    message = str(info.value)
    assert "\n" not in message
    assert not out.exists()  # refused before the output folder (and the cluster)
    return message


def _refused_by_the_command(sweep: Path, out: Path) -> str:
    """The one line of ``uuv-cosim sweep``, which must exit 2 at once, without a traceback or an output folder."""
    done = run_cli(["sweep", str(sweep), "--out", str(out), "--no-progress", "--workers", "1"], timeout=120)
    assert done.returncode == 2, done.stderr
    assert "Traceback" not in done.stderr and "internal error" not in done.stderr, done.stderr
    (line,) = error_lines(done.stderr)
    assert not out.exists()
    return line


# ------------------------------------------------------------------ 1. String (categorical) parameters

def test_a_string_parameter_is_swept_and_its_values_tabled_as_strings(feedthrough: Path) -> None:
    """String values reach their runs and the tables hold them as a String column (next to a Boolean one)."""
    sweep = _sweep(feedthrough, _list("a.String_input", '["x", "y"]') + _list("a.Boolean_input", "[true, false]"))
    out = feedthrough / "out"
    done = run_cli(["sweep", str(sweep), "--out", str(out), "--no-progress", "--workers", "1"], timeout=180)
    assert done.returncode == 0, done.stderr
    assert "internal error" not in done.stderr, done.stderr
    table = pd.read_parquet(out / "results.parquet")
    assert table["status"].tolist() == ["ok"] * 4
    assert table["param:a.String_input"].tolist() == ["x", "x", "y", "y"]
    assert table["param:a.Boolean_input"].tolist() == [True, False, True, False]
    assert pd.read_csv(out / "results.csv")["param:a.String_input"].tolist() == ["x", "x", "y", "y"]
    assert (out / "summary.png").is_file()


def test_a_sweep_of_one_string_parameter_draws_its_summary(feedthrough: Path) -> None:
    """The probe's case: every run succeeded, then ``internal error, ValueError: could not convert string to float:
    'x'`` drawing the summary's curve of the metric against the one parameter, exit status 1."""
    sweep = _sweep(feedthrough, _list("a.String_input", '["x", "y"]'))
    out = feedthrough / "out"
    done = run_cli(["sweep", str(sweep), "--out", str(out), "--no-progress", "--workers", "1"], timeout=180)
    assert (out / "results.parquet").is_file() and (out / "results.csv").is_file()
    assert pd.read_parquet(out / "results.parquet")["param:a.String_input"].tolist() == ["x", "y"]
    assert "internal error" not in done.stderr, done.stderr
    assert done.returncode == 0 and (out / "summary.png").is_file(), done.stderr


# ------------------------------------------------------------------ 2. every value of a list, of its variable's type

def test_a_list_of_mixed_types_is_refused_naming_the_bad_value_before_any_worker_starts(feedthrough: Path) -> None:
    """Only the first run was checked: runs 1 and 2 failed in the workers, then ``internal error, ArrowInvalid``
    and no table at all."""
    sweep = _sweep(feedthrough, _list("a.Float64_fixed_parameter", '[1.0, "x", true]'))
    line = _refused_by_the_command(sweep, feedthrough / "out")
    assert line == (f"error: {sweep}, component 'a', variable 'Float64_fixed_parameter': parameters[0].values[1] = "
                    '"x" is a string; the Float64 variable takes a finite number (an integer or a float, not true '
                    "or false)")


TYPE_CASES = [
    ("real_bool", "Float64_fixed_parameter", "[1.0, 2, true]",
     "parameters[0].values[2] = true is a boolean; the Float64 variable takes a finite number"),
    ("real_inf", "Float64_fixed_parameter", "[1.0, inf]",
     "parameters[0].values[1] = inf is a number that is not finite; the Float64 variable takes a finite number"),
    ("list_length", "Float64_fixed_parameter", "[1.0, [1.0, 2.0]]",
     "parameters[0].values[1] = [1.0, 2.0] has 2 elements, 'a.Float64_fixed_parameter' names 1 variable"),
    ("int_float", "Int32_input", "[1, 2.5]",
     "parameters[0].values[1] = 2.5 is a float; the Int32 variable takes an integer (not a float, not true or false)"),
    ("int_range", "Int32_input", "[1, 2147483648]",
     "parameters[0].values[1] = 2147483648 is outside the range of the Int32 variable (int32: -2147483648 to "
     "2147483647)"),
    ("uint8_range", "UInt8_input", "[0, 255, 256]",
     "parameters[0].values[2] = 256 is outside the range of the UInt8 variable (uint8: 0 to 255)"),
    ("bool_int", "Boolean_input", "[true, 1]",
     "parameters[0].values[1] = 1 is an integer; the Boolean variable takes true or false"),
    ("string_int", "String_input", '["x", 1]',
     "parameters[0].values[1] = 1 is an integer; the String variable takes a string"),
    ("enum_name", "Enumeration_input", '[1, "Option 2"]',
     "parameters[0].values[1] = \"Option 2\" is a string; the Enumeration variable takes an integer"),
]


@pytest.mark.parametrize(("case", "variable", "values", "said"), TYPE_CASES, ids=[c[0] for c in TYPE_CASES])
def test_every_value_of_a_list_is_checked_against_its_variables_type(
        feedthrough: Path, case: str, variable: str, values: str, said: str) -> None:
    sweep = _sweep(feedthrough, _list(f"a.{variable}", values))
    message = _refused_up_front(sweep, feedthrough / "out")
    assert message.startswith(f"{sweep}, component 'a', variable '{variable}': {said}"), message


def test_a_sampled_parameter_of_an_integer_variable_is_refused_naming_the_parameter(feedthrough: Path) -> None:
    sweep = _sweep(feedthrough, '[[parameters]]\nname = "a.Int32_input"\nkind = "uniform"\nlow = 1.0\nhigh = 3.0\n',
                   HEAD + "samples = 2\n")
    message = _refused_up_front(sweep, feedthrough / "out")
    assert message == (f"{sweep}, component 'a', variable 'Int32_input': parameters[0] 'a.Int32_input' (kind "
                       "'uniform') gives real numbers, and the Int32 variable takes an integer (not a float, not true "
                       "or false): give its values as a list")


def test_a_factor_that_is_not_a_number_is_refused_at_load(feedthrough: Path) -> None:
    """With ``nominal`` each value is a factor: ``"x"`` was an internal error (``float('x')``) expanding the design."""
    sweep = _sweep(feedthrough, _list("scale", '[1.0, "x"]', 'targets = ["a.Float64_fixed_parameter"]\n'
                                                             "nominal = [2.0]\n"))
    with pytest.raises(ScenarioError) as info:
        load_sweep(sweep)
    assert str(info.value) == (f"{sweep}, variable 'values': [[parameters]] #1 'scale': values[1] = \"x\" is a "
                               "string; with 'nominal' each value is a factor: a finite number")


def test_the_tables_are_written_whatever_rows_the_journal_holds(feedthrough: Path) -> None:
    """A column of mixed kinds (a metric that is a number in one row and a string in another, an old journal's
    values), lines that are no rows: results.csv and results.parquet are still written (``ArrowInvalid`` before,
    or a ``TypeError`` reading the journal)."""
    sweep = _sweep(feedthrough, _list("a.Float64_fixed_parameter", "[1.0, 2.0]"))
    spec = load_sweep(sweep)
    runs = expand_runs(spec)
    out = feedthrough / "out"
    out.mkdir()
    rows = [{"run_id": runs[0].run_id, "index": 0, "status": "ok", "error": "", "metric:last": 1.5},
            {"run_id": runs[1].run_id, "index": 1, "status": "ok", "error": "", "metric:last": "x",
             "note": [1, "y"]}]
    junk = ["[]", '{"no": "run_id"}', '"text"', "{cut"]
    (out / "runs.jsonl").write_text("\n".join([*junk, *(json.dumps(r) for r in rows)]) + "\n")
    frame = run_sweep(spec, out, workers=1, progress=False)  # every run recorded: no worker is started
    assert frame["metric:last"].tolist() == ["1.5", "x"]  # the mixed column as text
    table = pd.read_parquet(out / "results.parquet")
    assert table["run_id"].tolist() == [r.run_id for r in runs]
    assert table["param:a.Float64_fixed_parameter"].tolist() == [1.0, 2.0]  # the runs' own values
    assert table["note"].isna().tolist() == [True, False] and table["note"][1] == '[1, "y"]'  # a list of mixed kinds
    assert pd.read_csv(out / "results.csv")["metric:last"].tolist() == ["1.5", "x"]


def test_write_tables_takes_a_parameter_column_of_every_kind(tmp_path: Path) -> None:
    rows = [{"index": i, "param:p": v, "status": "ok"} for i, v in enumerate([1.0, "x", True, None, [1.0, 2.0]])]
    frame = write_tables(rows[::-1], tmp_path)
    expected = ["1.0", "x", "true", None, "[1.0, 2.0]"]
    for column in (frame["param:p"], pd.read_parquet(tmp_path / "results.parquet")["param:p"]):
        assert [None if pd.isna(v) else v for v in column] == expected
    assert (tmp_path / "results.csv").is_file()


# ------------------------------------------------------------------ 3. every run's time grid and memory, up front

def test_a_step_whose_recorder_cannot_fit_in_memory_is_refused_before_the_cluster_starts(feedthrough: Path) -> None:
    """``run --step 1e-12`` is refused at once (exit 2); the sweep started its cluster and the run failed on the
    memory estimate in the worker (exit 1)."""
    sweep = _sweep(feedthrough, _list("simulation.step", "[0.1, 1e-12]"))
    line = _refused_by_the_command(sweep, feedthrough / "out")
    assert line.startswith(f"error: {sweep}, variable 'stop': run 1 (the base scenario) with simulation.start = 0.0, "
                           "simulation.stop = 0.5, simulation.step = 1e-12: the run would need "), line
    assert " of memory to record " in line, line


def test_the_sweeps_own_step_is_checked_against_the_memory_too(feedthrough: Path) -> None:
    sweep = _sweep(feedthrough, _list("a.Float64_fixed_parameter", "[1.0]"), HEAD + "step = 1e-12\n")
    message = _refused_up_front(sweep, feedthrough / "out")
    assert message.startswith(f"{sweep}, variable 'stop': run 0 (the base scenario) with "), message
    assert "the run would need " in message and " of memory to record " in message, message


def test_a_stop_that_breaks_a_step_multiple_in_any_run_is_refused_up_front(tmp_path: Path) -> None:
    """A component with ``step_multiple = 2`` whose FMU cannot change its communication step: 11 base steps
    (stop 1.1) was found only by that run, in its worker."""
    fmu = gain_description_fmu(tmp_path / "gain.fmu")  # FMI 2.0, canHandleVariableCommunicationStepSize absent
    write(tmp_path, f'[simulation]\nstop = 1.0\nstep = 0.1\n[components.g]\nfmu = "{fmu}"\nstep_multiple = 2\n',
          "scenario.toml")
    sweep = _sweep(tmp_path, _list("simulation.stop", "[1.0, 1.2, 1.1]"))
    message = _refused_up_front(sweep, tmp_path / "out")
    assert message.startswith(f"{sweep}, component 'g', variable 'step_multiple': run 2 (the base scenario) with "
                              "simulation.start = 0.0, simulation.stop = 1.1, simulation.step = 0.1: the run has 11 "
                              "base steps, not a multiple of step_multiple = 2"), message


# ------------------------------------------------------------------ 4. names, in the sweep file's terms

def test_an_unknown_component_is_named_by_the_sweep_files_entry_not_as_a_set(feedthrough: Path) -> None:
    """It said ``--set: unknown component 'zz'`` although no ``--set`` was given."""
    sweep = _sweep(feedthrough, _list("zz.nope", "[1.0]"))
    line = _refused_by_the_command(sweep, feedthrough / "out")
    assert line == (f"error: {sweep}, component 'zz', variable 'nope': parameters[0].name: unknown component 'zz' in "
                    "'zz.nope' (the scenario's components: a)")


NAME_CASES = [
    ("variable", _list("a.Float64_fixed_parameter", "[1.0]") + _list("a.Float64_fixed_parametr", "[1.0]"), HEAD,
     "component 'a', variable 'Float64_fixed_parametr': parameters[1].name: component 'a' (Feedthrough) has no "
     "variable 'Float64_fixed_parametr'; did you mean 'Float64_fixed_parameter'"),
    ("target", _list("scale", "[1.0]", 'targets = ["a.Float64_fixed_parameter", "b.k"]\n'), HEAD,
     "component 'b', variable 'k': parameters[0].targets[1]: unknown component 'b' in 'b.k' (the scenario's "
     "components: a)"),
    ("run_seed_to", _list("a.Float64_fixed_parameter", "[1.0]"),
     '[sweep]\nscenario = "scenario.toml"\nrun_seed_to = ["simulation.seed", "a.Int32_inpt"]\n',
     "component 'a', variable 'Int32_inpt': sweep.run_seed_to[1]: component 'a' (Feedthrough) has no variable "
     "'Int32_inpt'; did you mean 'Int32_input'"),
]


@pytest.mark.parametrize(("case", "body", "head", "said"), NAME_CASES, ids=[c[0] for c in NAME_CASES])
def test_a_name_that_does_not_resolve_is_named_by_its_entry_in_the_sweep_file(
        feedthrough: Path, case: str, body: str, head: str, said: str) -> None:
    sweep = _sweep(feedthrough, body, head)
    message = _refused_up_front(sweep, feedthrough / "out")
    assert message.startswith(f"{sweep}, {said}"), message
    assert "--set" not in message and "scenario.toml" not in message, message

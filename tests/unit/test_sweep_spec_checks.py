"""Sweep files refused at load, in one line naming the key: types of every value, simulation targets, design size.

Cases of the tester's battery (``seed = "abc"``, ``values = 5``, ``variants = "baseline"``, ...): each was an
unexpected exception (exit status 2 with no message), a silent truncation or a string split into characters.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from orchestration.errors import ScenarioError
from orchestration.sweep import MAX_RUNS, SIM_TARGETS, design_size, expand_runs, load_sweep

BASE = "[simulation]\nstop = 1.0\nstep = 0.1\n"

HEAD = '[sweep]\nscenario = "base.toml"\nrun_seed_to = []\n'
LIST = '[[parameters]]\nname = "d.k"\nkind = "list"\nvalues = [1.0, 2.0]\n'
UNIFORM = '[[parameters]]\nname = "d.k"\nkind = "uniform"\nlow = 1.0\nhigh = 2.0\n'


def _write(tmp_path: Path, body: str) -> Path:
    (tmp_path / "base.toml").write_text(BASE)
    path = tmp_path / "sweep.toml"
    path.write_text(body)
    return path


def _refused(tmp_path: Path, body: str) -> ScenarioError:
    with pytest.raises(ScenarioError) as info:
        load_sweep(_write(tmp_path, body))
    message = str(info.value)
    assert "\n" not in message and message.startswith(str(tmp_path / "sweep.toml")), message
    return info.value


@pytest.mark.parametrize(("body", "variable", "expected"), [
    (HEAD + 'seed = "abc"\n' + LIST, "seed", "'seed' must be an integer >= 0, got 'abc'"),
    (HEAD + "seed = -1\n" + LIST, "seed", "'seed' must be an integer >= 0, got -1"),
    (HEAD + "seed = 1.5\n" + LIST, "seed", "'seed' must be an integer >= 0, got 1.5"),  # was truncated to 1
    (HEAD + "seed = true\n" + LIST, "seed", "'seed' must be an integer >= 0, got True"),
    (HEAD + 'samples = true\nmethod = "random"\n' + UNIFORM, "samples", "'samples' must be an integer >= 1, got True"),
    (HEAD + "samples = 2.0\n" + UNIFORM, "samples", "'samples' must be an integer >= 1, got 2.0"),
    (HEAD + '[[parameters]]\nname = "d.k"\nkind = "list"\nvalues = 5\n', "values", "'values' must be a list"),
    (HEAD + '[[parameters]]\nname = "d.k"\nkind = "list"\nvalues = "12"\n', "values",
     "'values' must be a list (e.g. values = [1.0, 2.0]), got '12'"),
    (HEAD + LIST + 'targets = ["d.k"]\nnominal = ["a"]\n', "nominal", "'nominal' must be a list of finite numbers"),
    (HEAD + LIST + 'targets = ["d.k"]\nnominal = [true]\n', "nominal", "'nominal' must be a list of finite numbers"),
    (HEAD + 'name = "../../../escaped_sweep"\n' + LIST, "name", "'name' must be a plain name"),
    (HEAD + 'name = "a/b"\n' + LIST, "name", "'name' must be a plain name"),
    (HEAD + "name = 3\n" + LIST, "name", "'name' must be a plain name"),
    (HEAD + 'variants = "baseline"\n' + LIST, "variants",
     "'variants' must be a list of strings, got the string 'baseline' (write variants = [\"baseline\"])"),
    (HEAD + 'variants = ["a", "a"]\n' + LIST, "variants", "names a variant twice"),
    (HEAD + 'metrics = "fx"\n' + LIST, "metrics", "'metrics' must be a list of strings, got the string 'fx'"),
    (HEAD + "metrics = [1]\n" + LIST, "metrics", "'metrics' must be a list of non-empty strings"),
    ('[sweep]\nscenario = "base.toml"\nrun_seed_to = "d.k"\n' + LIST, "run_seed_to",
     "'run_seed_to' must be a list of strings, got the string 'd.k'"),
    ('[sweep]\nscenario = "base.toml"\nrun_seed_to = ["simulation.step"]\n' + LIST, "simulation.step",
     "must be 'simulation.seed' or 'component.variable'"),
    (HEAD + '[[parameters]]\nname = "scale"\nkind = "list"\nvalues = [1.0]\ntargets = "d.k"\n', "targets",
     "'targets' must be a list of strings, got the string 'd.k'"),
    (HEAD + 'algorithm = "bogus"\n' + LIST, "algorithm", "unknown master algorithm 'bogus'"),
    ("[sweep]\nscenario = 5\n" + LIST, "scenario", "'scenario' must be the path of a scenario file, got 5"),
])
def test_a_bad_value_is_refused_in_one_line_naming_its_key(tmp_path: Path, body: str, variable: str,
                                                           expected: str) -> None:
    exc = _refused(tmp_path, body)
    assert exc.variable == variable, str(exc)
    assert expected in str(exc), str(exc)


@pytest.mark.parametrize(("target", "suggested"), [
    ("simulation.stepp", "simulation.step"), ("simulation.stpo", "simulation.stop"), ("simulation.foo", None),
])
def test_a_simulation_target_other_than_the_supported_ones_is_refused_with_the_valid_names(
        tmp_path: Path, target: str, suggested: str | None) -> None:
    """``simulation.<anything>`` was dropped silently while results.csv reported it as applied."""
    exc = _refused(tmp_path, HEAD + f'[[parameters]]\nname = "{target}"\nkind = "list"\nvalues = [0.5]\n')
    assert exc.variable == target
    assert f"expected one of {', '.join(SIM_TARGETS)}" in str(exc), str(exc)
    if suggested:
        assert f"did you mean '{suggested}'" in str(exc), str(exc)
    # the same through targets of a labelled parameter
    exc = _refused(tmp_path, HEAD + f'[[parameters]]\nname = "t"\nkind = "list"\nvalues = [0.5]\n'
                             f'targets = ["{target}"]\n')
    assert exc.variable == target


def test_simulation_seed_is_refused_as_a_parameter_and_sim_values_must_be_of_their_type(tmp_path: Path) -> None:
    exc = _refused(tmp_path, HEAD + '[[parameters]]\nname = "simulation.seed"\nkind = "list"\nvalues = [1]\n')
    assert "receives each run's own seed (run_seed_to)" in str(exc)
    exc = _refused(tmp_path, HEAD + '[[parameters]]\nname = "simulation.stop"\nkind = "list"\nvalues = [0.5, "x"]\n')
    assert "simulation.stop values must be finite numbers (s), got 'x'" in str(exc)
    exc = _refused(tmp_path, HEAD + '[[parameters]]\nname = "simulation.algorithm"\nkind = "list"\n'
                                    'values = ["jacobi", "gauss-seidle"]\n')
    assert "unknown master algorithm 'gauss-seidle'" in str(exc) and "did you mean 'gauss-seidel'" in str(exc)


def test_supported_simulation_targets_reach_each_run(tmp_path: Path) -> None:
    body = (HEAD + '[[parameters]]\nname = "simulation.stop"\nkind = "list"\nvalues = [0.5, 1.0]\n'
            '[[parameters]]\nname = "simulation.algorithm"\nkind = "list"\nvalues = ["jacobi"]\n'
            '[[parameters]]\nname = "simulation.start"\nkind = "list"\nvalues = [0.2]\n')
    runs = expand_runs(load_sweep(_write(tmp_path, body)))
    assert [r.assignments for r in runs] == [
        {"simulation.stop": stop, "simulation.algorithm": "jacobi", "simulation.start": 0.2} for stop in (0.5, 1.0)]


@pytest.mark.parametrize(("body", "variable"), [
    (HEAD + '[[parameters]]\nname = "d.k"\nkind = "grid"\nlow = 1.0\nhigh = 2.0\nnum = 100000000\n', "num"),
    (HEAD + 'samples = 100000000\nmethod = "random"\n' + UNIFORM, "samples"),
    # neither alone is too large; their product is
    (HEAD + 'samples = 1001\n' + UNIFORM + '[[parameters]]\nname = "d.j"\nkind = "grid"\nlow = 1.0\nhigh = 2.0\n'
     'num = 1000\n', "parameters"),
])
def test_a_design_beyond_the_limit_is_refused_at_once(tmp_path: Path, body: str, variable: str) -> None:
    """``num = 100000000`` hung with no output (the design was expanded first); refused in milliseconds now."""
    import time

    start = time.perf_counter()
    exc = _refused(tmp_path, body)
    assert time.perf_counter() - start < 1.0
    assert exc.variable == variable, str(exc)
    assert f"at most {MAX_RUNS}" in str(exc) or f"largest design of {MAX_RUNS} runs" in str(exc), str(exc)


def test_a_design_at_the_limit_is_accepted(tmp_path: Path) -> None:
    spec = load_sweep(_write(tmp_path, HEAD + 'variants = ["a", "b"]\nsamples = 1000\n' + UNIFORM
                             + '[[parameters]]\nname = "d.j"\nkind = "grid"\nlow = 1.0\nhigh = 2.0\nnum = 500\n'))
    assert design_size(spec.parameters, len(spec.variants), spec.samples) == MAX_RUNS


def test_an_interrupt_before_any_run_names_no_journal_that_does_not_exist(tmp_path):
    from orchestration.sweep import SweepInterrupted

    said = str(SweepInterrupted(0, 5, tmp_path))
    assert said == "sweep interrupted: 0 of 5 runs recorded; the same command resumes it"
    (tmp_path / "runs.jsonl").write_text('{"run": 0}\n')
    assert f"1 of 5 runs recorded in {tmp_path / 'runs.jsonl'};" in str(SweepInterrupted(1, 5, tmp_path))

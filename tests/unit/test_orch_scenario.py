"""Scenario files: keys, values, variants and overrides (no FMU opened)."""

from __future__ import annotations

from pathlib import Path

import pytest

from orchestration.errors import ScenarioError
from orchestration.scenario import load_scenario, normalize_algorithm, parse_assignment

BASE = """
[simulation]
stop = 2.0
step = 0.01
algorithm = "jacobi"
seed = 7

[components.plant]
fmu = "fmus/plant.fmu"
step_multiple = 1
start_values = { m = 1.12, "x0[3]" = -1.0 }

[components.controller]
fmu = "fmus/mpc.fmu"
step_multiple = 5
start_values = { N = 30 }

[[connections]]
from = "controller.omega[1:4]"
to = "plant.omega[1:4]"

[variants.baseline]
description = "no disturbance states"
simulation = { stop = 1.0 }
start_values = { plant = { m = 2.0 } }
replace = { controller = { fmu = "fmus/pid.fmu", start_values = { kp = 3.0 } } }
"""


@pytest.fixture
def scenario_file(tmp_path: Path):
    (tmp_path / "fmus").mkdir()
    for name in ("plant", "mpc", "pid"):
        (tmp_path / "fmus" / f"{name}.fmu").write_bytes(b"not a real fmu")

    def write(text: str = BASE) -> Path:
        p = tmp_path / "s.toml"
        p.write_text(text)
        return p

    return write


def test_load_resolves_paths_relative_to_the_file(scenario_file):
    p = scenario_file()
    sc = load_scenario(p)
    assert sc.components["plant"].fmu == (p.parent / "fmus" / "plant.fmu").resolve()
    assert sc.components["controller"].step_multiple == 5
    assert sc.components["plant"].start_values == {"m": 1.12, "x0[3]": -1.0}
    assert sc.simulation.algorithm == "jacobi" and sc.simulation.seed == 7
    assert sc.connections[0].src == ["controller.omega[1:4]"] and len(sc.sha256) == 64


@pytest.mark.parametrize(("old", "new", "bad", "suggestion"), [
    ("[simulation]", "[simulaton]", "simulaton", "simulation"),
    ("step_multiple = 5", "step_multipel = 5", "step_multipel", "step_multiple"),
    ('algorithm = "jacobi"', 'algoritm = "jacobi"', "algoritm", "algorithm"),
    ("to = ", "too = ", "too", "to"),
])
def test_unknown_keys_are_refused_with_suggestions(scenario_file, old, new, bad, suggestion):
    with pytest.raises(ScenarioError) as info:
        load_scenario(scenario_file(BASE.replace(old, new, 1)))
    assert info.value.variable == bad and suggestion in info.value.suggestions
    assert f"unknown key '{bad}'" in str(info.value) and "s.toml" in str(info.value)


@pytest.mark.parametrize("value", ["2.5", "2.0", '"2"', "0", "true"])
def test_step_multiple_must_be_a_positive_integer(scenario_file, value):
    with pytest.raises(ScenarioError, match="step_multiple must be") as info:
        load_scenario(scenario_file(BASE.replace("step_multiple = 5", f"step_multiple = {value}")))
    assert info.value.component == "controller" and info.value.variable == "step_multiple"


def test_non_integer_multiple_message_gives_nearest_integers(scenario_file):
    with pytest.raises(ScenarioError, match=r"nearest integers: 2, 3"):
        load_scenario(scenario_file(BASE.replace("step_multiple = 5", "step_multiple = 2.5")))


def test_stop_must_be_whole_number_of_steps(scenario_file):
    with pytest.raises(ScenarioError, match="not a whole number of steps"):
        load_scenario(scenario_file(), step=0.3)


def test_variant_overrides_start_values_and_replaces_component(scenario_file):
    p = scenario_file()
    sc = load_scenario(p, variant="baseline")
    assert sc.simulation.stop == 1.0 and sc.name == "s:baseline"
    assert sc.components["plant"].start_values["m"] == 2.0
    ctrl = sc.components["controller"]
    assert ctrl.fmu.name == "pid.fmu" and ctrl.replaced_from.name == "mpc.fmu"
    # the replaced FMU's start values are dropped; the replacement's are used; the rate is kept
    assert ctrl.start_values == {"kp": 3.0} and ctrl.step_multiple == 5


def test_unknown_variant_suggests(scenario_file):
    with pytest.raises(ScenarioError, match="unknown variant 'basline'") as info:
        load_scenario(scenario_file(), variant="basline")
    assert info.value.suggestions == ["baseline"]


def test_overrides_set_replace_step_algorithm(scenario_file, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    sc = load_scenario(scenario_file(), set_values={"plant.m": 1.5}, replace={"controller": "fmus/pid.fmu"},
                       step=0.02, algorithm="gs", stop=1.0)
    assert sc.components["plant"].start_values["m"] == 1.5
    assert sc.components["controller"].fmu.name == "pid.fmu"
    assert (sc.simulation.step, sc.simulation.algorithm, sc.simulation.stop) == (0.02, "gauss-seidel", 1.0)
    assert sc.overrides["set"] == {"plant.m": 1.5}
    with pytest.raises(ScenarioError, match="unknown component 'plnt'"):
        load_scenario(scenario_file(), set_values={"plnt.m": 1.5})
    with pytest.raises(ScenarioError, match="replacement FMU not found"):
        load_scenario(scenario_file(), replace={"controller": "missing.fmu"})



def test_overrides_of_a_load_change_only_its_scenario(scenario_file):
    """load_scenario applies its overrides to the scenario it parsed (no copy); apply_overrides copies."""
    from orchestration.scenario import apply_overrides

    p = scenario_file()
    sc = load_scenario(p, variant="baseline", set_values={"plant.m": 3.0, "plant.x0[3]": -2.0}, seed=9)
    assert sc.components["plant"].start_values == {"m": 3.0, "x0[3]": -2.0}
    assert sc.variants["baseline"]["start_values"] == {"plant": {"m": 2.0}}   # the variant's table unchanged
    assert (sc.simulation.seed, sc.overrides["seed"]) == (9, 9)
    plain = load_scenario(p)
    assert plain.components["plant"].start_values == {"m": 1.12, "x0[3]": -1.0} and plain.simulation.seed == 7
    assert plain.overrides == {}
    copied = apply_overrides(plain, set_values={"plant.m": 5.0}, stop=1.0)
    assert copied.components["plant"].start_values["m"] == 5.0 and copied.simulation.stop == 1.0
    assert plain.components["plant"].start_values["m"] == 1.12 and plain.simulation.stop == 2.0
    assert plain.overrides == {} and copied.overrides == {"set": {"plant.m": 5.0}, "stop": 1.0}

def test_parse_assignment_reads_toml_literals():
    assert parse_assignment("plant.m=1.5") == ("plant.m", 1.5)
    assert parse_assignment("obs.extended=false") == ("obs.extended", False)
    assert parse_assignment("ref.kind=helix") == ("ref.kind", "helix")
    assert parse_assignment('plant.x0=[1, 2, 3]') == ("plant.x0", [1, 2, 3])
    with pytest.raises(ScenarioError):
        parse_assignment("plant.m")


def test_algorithm_names():
    assert normalize_algorithm("Gauss_Seidel") == "gauss-seidel"
    with pytest.raises(ScenarioError) as info:
        normalize_algorithm("jacoby")
    assert info.value.suggestions == ["jacobi"]


def test_metric_and_plot_sections_are_checked(scenario_file):
    bad = BASE + '\n[[metrics]]\nname = "e"\nkind = "rmse"\nexpr = "plant.x"\n'
    with pytest.raises(ScenarioError, match="unknown metric kind 'rmse'") as info:
        load_scenario(scenario_file(bad))
    assert "rms" in info.value.suggestions
    bad = BASE + '\n[[plots]]\nfile = "x.svg"\nsignals = ["plant.x"]\n'
    with pytest.raises(ScenarioError, match="needs file"):
        load_scenario(scenario_file(bad))

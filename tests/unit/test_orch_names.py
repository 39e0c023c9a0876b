"""Component names that are not identifiers (as SSP allows): quoting, verbatim signal names, suggestions.

The FMUs are model descriptions only (zip files without binaries): loading, checking, exporting and
importing read interfaces and never instantiate.
"""

from __future__ import annotations

import zipfile
from pathlib import Path

import pytest

from orchestration import ScenarioError, parse_scenario
from orchestration.names import format_name, is_expression, quote, split_known, split_text
from orchestration.scenario import apply_overrides
from orchestration.ssp import export_ssp
from orchestration.ssp_import import import_ssp
from orchestration.system import build_system

MD = """<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="{name}" guid="{{0000000{i}-0000-0000-0000-000000000000}}">
  <CoSimulation modelIdentifier="{name}"/>
  <ModelVariables>
    <ScalarVariable name="gain" valueReference="0" causality="parameter" variability="fixed"><Real start="1"/>
    </ScalarVariable>
    <ScalarVariable name="u" valueReference="1" causality="input" variability="continuous"><Real start="0"/>
    </ScalarVariable>
    <ScalarVariable name="y[1]" valueReference="2" causality="output" variability="continuous"><Real/>
    </ScalarVariable>
    <ScalarVariable name="y[2]" valueReference="3" causality="output" variability="continuous"><Real/>
    </ScalarVariable>
  </ModelVariables>
  <ModelStructure><Outputs><Unknown index="3" dependencies=""/><Unknown index="4" dependencies=""/></Outputs>
  </ModelStructure>
</fmiModelDescription>
"""

NAMES = ("DP Controller", "Reference Generator", "Vessel.Thruster")


@pytest.fixture
def fmu(tmp_path: Path) -> Path:
    path = tmp_path / "Block.fmu"
    with zipfile.ZipFile(path, "w") as z:
        z.writestr("modelDescription.xml", MD.format(name="Block", i=1))
    return path


def _scenario(fmu: Path, connections, **extra):
    data = {"simulation": {"stop": 1.0, "step": 0.1},
            "components": {n: {"fmu": str(fmu)} for n in NAMES},
            "connections": [{"from": a, "to": b} for a, b in connections], **extra}
    return parse_scenario(data, fmu.parent / "names.toml")


WIRING = [('"Reference Generator".y[1]', "'DP Controller'.u"), ("'DP Controller'.y[2]", "Vessel.Thruster.u"),
          ("Vessel.Thruster.y[1]", '"Reference Generator".u')]


def test_split_and_quote_are_inverse() -> None:
    for comp in ("plant", "DP Controller", "it's", 'say "hi"', "Vessel.Thruster"):
        assert split_text(format_name(comp, "x[2]")) == (comp, "x[2]")
    assert quote("plant") == "plant" and quote("DP Controller") == '"DP Controller"'
    assert split_text("plant.'flow rate'") == ("plant", "flow rate")
    assert split_text("noDot") is None and split_text('"open.x') is None


def test_is_expression() -> None:
    """How a plot line is told from a signal name (system's plot lines): operators, calls, spaces."""
    assert not is_expression("plant.x")
    assert not is_expression("plant.omega_applied[1:4]")
    assert not is_expression("disturbance.*")
    assert is_expression("disturbance.force[3] / 1.12")
    assert is_expression("hypot(plant.x, plant.y)")
    assert is_expression("plant.x*2")


def test_quoted_and_qualified_names_resolve_and_stay_verbatim(fmu: Path) -> None:
    sc = _scenario(fmu, WIRING, metrics=[{"name": "e", "kind": "max",
                                          "expr": "'DP Controller'.y[1] - \"Reference Generator\".y[2]"}],
                   plots=[{"file": "p.png", "signals": ['"DP Controller".y[1:2]', "Vessel.Thruster.*"]}])
    system = build_system(sc, emit_warnings=False)
    assert [str(c) for c in system.connections] == [
        "Reference Generator.y[1] -> DP Controller.u", "DP Controller.y[2] -> Vessel.Thruster.u",
        "Vessel.Thruster.y[1] -> Reference Generator.u"]
    assert "DP Controller.y[1]" in system.signal_names() and "Reference Generator.y[2]" in system.signal_names()
    (_, parsed), = system.metrics
    assert sorted(parsed.signals.values()) == ["DP Controller.y[1]", "Reference Generator.y[2]"]
    (_, panels), = system.plots
    assert [name for _, name, _ in panels[0]] == ["DP Controller.y[1]", "DP Controller.y[2]",
                                                  "Vessel.Thruster.y[1]", "Vessel.Thruster.y[2]"]
    assert system.connections[0].src.text == '"Reference Generator".y[1]'


def test_a_typo_in_a_quoted_name_gets_the_same_suggestion(fmu: Path) -> None:
    sc = _scenario(fmu, [('"DP Controler".y[1]', "Vessel.Thruster.u")])
    with pytest.raises(ScenarioError, match=r"unknown component 'DP Controler'.*did you mean 'DP Controller'"):
        build_system(sc, emit_warnings=False)
    sc = _scenario(fmu, [("'DP Controller'.yy[1]", "Vessel.Thruster.u")])
    with pytest.raises(ScenarioError, match=r"component 'DP Controller'.*no variable 'yy\[1\]'.*did you mean 'y\[1\]'"):
        build_system(sc, emit_warnings=False)


@pytest.mark.parametrize("expr", ['"Vessel.Thruster".y', "Vessel.Thruster.y", "2 * 'Vessel.Thruster'.y"])
def test_a_vector_in_a_metric_names_the_variable_of_a_component_with_a_dot(fmu: Path, expr: str) -> None:
    """The component ``Vessel.Thruster`` holds a dot: the variable named is ``y``, not ``Thruster.y``."""
    sc = _scenario(fmu, WIRING, metrics=[{"name": "e", "kind": "max", "expr": expr}])
    with pytest.raises(ScenarioError) as info:
        build_system(sc, emit_warnings=False)
    assert (info.value.component, info.value.variable) == ("Vessel.Thruster", "y")
    assert "'Vessel.Thruster.y' is a vector of 2 elements" in str(info.value)


def test_split_known_takes_the_longest_known_component_or_the_quoted_one() -> None:
    known = ["Vessel", "Vessel.Thruster", "DP Controller"]
    assert split_known("Vessel.Thruster.rpm", known) == ("Vessel.Thruster", "rpm")
    assert split_known("Vessel.rpm", known) == ("Vessel", "rpm")
    assert split_known('"Vessel.Thruster".rpm', known) == ("Vessel.Thruster", "rpm")
    assert split_known("'Vessel.Thruster 2'.rpm", known) == ("Vessel.Thruster 2", "rpm")  # not known: as written
    assert split_known("DP Controller.'flow rate'", known) == ("DP Controller", "flow rate")
    assert split_known("rpm", known) is None and split_known("Vessel", known) is None


def test_set_values_take_quoted_names(fmu: Path) -> None:
    sc = apply_overrides(_scenario(fmu, WIRING), set_values={"'DP Controller'.gain": 2.0})
    assert sc.components["DP Controller"].start_values == {"gain": 2.0}
    with pytest.raises(ScenarioError, match="unknown component 'DP Controler'"):
        apply_overrides(sc, set_values={'"DP Controler".gain': 2.0})


def test_names_survive_ssp_export_and_import(fmu: Path, tmp_path: Path) -> None:
    sc = _scenario(fmu, WIRING, recording={"signals": ['"DP Controller".y[1]', "Vessel.Thruster.*"]})
    back = import_ssp(export_ssp(sc, tmp_path / "names.ssp").path)
    assert list(back.components) == list(NAMES)
    assert [str(c) for c in build_system(back, emit_warnings=False).connections] == \
        [str(c) for c in build_system(sc, emit_warnings=False).connections]
    assert back.recording == sc.recording

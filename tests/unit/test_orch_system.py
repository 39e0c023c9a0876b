"""Load-time checks of a scenario against (fake) FMU interfaces, and their messages."""

from __future__ import annotations

from pathlib import Path

import pytest

from orchestration.errors import ScenarioError, ScenarioWarning
from orchestration.scenario import parse_scenario
from orchestration.system import FMUInterface, Variable, build_system, compress_names, resolve_names

FILE = Path("/tmp/checks.toml")


def var(name, vr, causality, type_="Real", unit=None, variability=None, initial=None):
    variability = variability or ("fixed" if causality == "parameter" else "continuous")
    return Variable(name, vr, type_, causality, variability, initial=initial, unit=unit, start=0)


def interface(name, variables, deps=None):
    v = {x.name: x for x in variables}
    inputs = [x.name for x in variables if x.causality == "input"]
    dependencies = {x.name: frozenset(inputs if deps is None else deps.get(x.name, ()))
                    for x in variables if x.causality == "output"}
    return FMUInterface(None, "2.0", "g", name, name, v, dependencies)


PLANT = interface("Plant", [var("m", 0, "parameter", unit="kg"), *[var(f"omega[{i}]", i, "input", unit="rad/s")
                                                                    for i in range(1, 5)],
                            var("x", 5, "output", unit="m"), var("y", 6, "output", unit="m"),
                            var("mode", 7, "input", "Integer")], deps={"x": [], "y": []})
CTRL = interface("Ctrl", [var("xm", 0, "input", unit="m"), var("ym", 1, "input", unit="m"),
                          *[var(f"omega[{i}]", 1 + i, "output", unit="rad/s") for i in range(1, 5)],
                          var("gain", 6, "parameter"), var("count", 7, "output", "Integer")])


def scenario(connections, components=None, **extra):
    data = {"simulation": {"stop": 1.0, "step": 0.1},
            "components": components or {"plant": {"fmu": "p.fmu"}, "ctrl": {"fmu": "c.fmu"}},
            "connections": [{"from": a, "to": b} for a, b in connections], **extra}
    return parse_scenario(data, FILE)


ITF = {"plant": PLANT, "ctrl": CTRL}
GOOD = [("plant.x", "ctrl.xm"), ("plant.y", "ctrl.ym"), ("ctrl.omega[1:4]", "plant.omega[1:4]")]


def error(connections, itf=ITF, **kw) -> ScenarioError:
    with pytest.raises(ScenarioError) as info:
        build_system(scenario(connections, **kw), itf, emit_warnings=False)
    return info.value


def test_good_system_resolves_vector_ranges_to_scalar_connections():
    system = build_system(scenario(GOOD, components={"plant": {"fmu": "p.fmu", "start_values": {"mode": 1}},
                                                     "ctrl": {"fmu": "c.fmu"}}), ITF, emit_warnings=False)
    assert [str(c) for c in system.connections][2:] == [f"ctrl.omega[{i}] -> plant.omega[{i}]" for i in range(1, 5)]
    assert system.order == ["plant", "ctrl"]
    assert system.warnings == []


def test_unknown_component_names_file_and_suggests():
    e = error([("plnt.x", "ctrl.xm")])
    assert e.file == str(FILE) and e.component == "plnt" and e.suggestions == ["plant"]
    assert "unknown component 'plnt'" in str(e) and "did you mean 'plant'" in str(e)


def test_unknown_variable_names_component_and_suggests_nearest():
    e = error([("plant.xx", "ctrl.xm")])
    assert (e.component, e.variable) == ("plant", "xx") and "x" in e.suggestions
    assert "has no variable 'xx'" in str(e) and str(FILE) in str(e)
    e = error([("ctrl.omega[1:5]", "plant.omega[1:5]")])
    assert "omega[5]" in str(e) and "omega[1:4]" in e.suggestions


def test_causality_mismatch():
    e = error([("plant.omega[1]", "ctrl.xm")])
    assert "must be an output" in str(e) and "is an input" in str(e) and e.variable == "omega[1]"
    e = error([("plant.x", "ctrl.gain")])
    assert "must be an input" in str(e) and "parameter" in str(e) and e.component == "ctrl"


def test_type_mismatch():
    e = error([("ctrl.count", "plant.omega[1]")])
    assert "type mismatch" in str(e) and "Integer" in str(e) and "Real" in str(e)


def test_unit_mismatch_is_a_warning():
    sensor = interface("Sensor", [var("depth", 0, "input", unit="m"), var("range", 1, "input", unit="ft")],
                       deps={})
    comps = {"plant": {"fmu": "p.fmu", "start_values": {"mode": 1, "omega": [0.0] * 4}}, "s": {"fmu": "s.fmu"}}
    with pytest.warns(ScenarioWarning, match=r"unit mismatch, 'plant.y' is in m but 's.range' expects ft"):
        system = build_system(scenario([("plant.x", "s.depth"), ("plant.y", "s.range")], components=comps),
                              {"plant": PLANT, "s": sensor})
    assert any("unit mismatch" in w for w in system.warnings)


def test_input_fed_by_two_outputs():
    e = error([("plant.x", "ctrl.xm"), ("plant.y", "ctrl.xm")])
    assert "fed by two outputs" in str(e) and "'plant.x'" in str(e) and "'plant.y'" in str(e)
    assert (e.component, e.variable) == ("ctrl", "xm")


def test_unconnected_inputs_are_listed_in_a_warning():
    with pytest.warns(ScenarioWarning) as rec:
        build_system(scenario([("plant.x", "ctrl.xm")]), ITF)
    text = " ".join(str(w.message) for w in rec)
    assert "component 'plant': inputs left unconnected" in text and "omega[1:4], mode" in text
    assert "component 'ctrl': inputs left unconnected (held at their start values): ym" in text


def test_algebraic_loop_of_feedthrough_is_refused_with_its_path():
    gain = interface("Gain", [var("u", 0, "input"), var("y", 1, "output")])  # y depends on u (assumed)
    e = error([("a.y", "b.u"), ("b.y", "a.u")], itf={"a": gain, "b": gain},
              components={"a": {"fmu": "g.fmu"}, "b": {"fmu": "g.fmu"}})
    assert "algebraic loop" in str(e)
    assert "a.y -> b.u -> b.y -> a.u -> a.y" in str(e) or "b.y -> a.u -> a.y -> b.u -> b.y" in str(e)


def test_loop_through_component_without_feedthrough_is_accepted():
    gain = interface("Gain", [var("u", 0, "input"), var("y", 1, "output")])
    acc = interface("Acc", [var("u", 0, "input"), var("x", 1, "output")], deps={"x": []})
    system = build_system(scenario([("a.y", "b.u"), ("b.x", "a.u")],
                                   components={"a": {"fmu": "g.fmu"}, "b": {"fmu": "a.fmu"}}),
                          {"a": gain, "b": acc}, emit_warnings=False)
    assert system.order == ["b", "a"]


def test_direct_feedthrough_false_in_scenario_breaks_an_assumed_loop():
    gain = interface("Gain", [var("u", 0, "input"), var("y", 1, "output")])
    comps = {"a": {"fmu": "g.fmu"}, "b": {"fmu": "g.fmu", "direct_feedthrough": False}}
    system = build_system(scenario([("a.y", "b.u"), ("b.y", "a.u")], components=comps), {"a": gain, "b": gain},
                          emit_warnings=False)
    assert system.order == ["b", "a"]


def test_length_mismatch_of_vector_connection():
    e = error([("ctrl.omega[1:3]", "plant.omega[1:4]")])
    assert "'from' has 3 variables but 'to' has 4" in str(e)


def test_vector_base_name_and_scalar_lists():
    refs = resolve_names("plant.omega", ITF)
    assert [r.variable.name for r in refs] == [f"omega[{i}]" for i in range(1, 5)]
    system = build_system(scenario([(["plant.x", "plant.y"], ["ctrl.xm", "ctrl.ym"]), ("ctrl.omega", "plant.omega")],
                                   components={"plant": {"fmu": "p.fmu", "start_values": {"mode": 2}},
                                               "ctrl": {"fmu": "c.fmu"}}), ITF, emit_warnings=False)
    assert len(system.connections) == 6


def test_start_value_checks():
    e = error(GOOD, components={"plant": {"fmu": "p.fmu", "start_values": {"mass": 1.0}}, "ctrl": {"fmu": "c.fmu"}})
    assert e.variable == "mass" and "m" in e.suggestions
    e = error(GOOD, components={"plant": {"fmu": "p.fmu", "start_values": {"m": "heavy"}}, "ctrl": {"fmu": "c.fmu"}})
    assert "does not fit the Real variable" in str(e)
    e = error(GOOD, components={"plant": {"fmu": "p.fmu", "start_values": {"x": 1.0}}, "ctrl": {"fmu": "c.fmu"}})
    assert "cannot set a start value on an output" in str(e)
    e = error(GOOD, components={"plant": {"fmu": "p.fmu", "start_values": {"omega": [1, 2]}},
                                "ctrl": {"fmu": "c.fmu"}})
    assert "has 2 elements, the FMU variable has 4" in str(e)


def test_metric_expression_names_are_checked_against_fmus():
    e = error(GOOD, metrics=[{"name": "m1", "kind": "rms", "expr": "plant.z - plant.x"}])
    assert "has no variable 'z'" in str(e) and "metric 'm1'" in str(e)
    system = build_system(scenario(GOOD, metrics=[{"name": "m1", "kind": "rms", "expr": "hypot(plant.x, plant.y)"}],
                                   recording={"signals": ["ctrl.omega[1]"]},
                                   components={"plant": {"fmu": "p.fmu", "start_values": {"mode": 1}},
                                               "ctrl": {"fmu": "c.fmu"}}), ITF, emit_warnings=False)
    # signals used by metrics are recorded even when the recording list omits them
    assert system.signal_names() == ["ctrl.omega[1]", "plant.x", "plant.y"]


def test_recording_patterns():
    system = build_system(scenario(GOOD, recording={"signals": ["ctrl.*", "plant.omega[2:3]"]},
                                   components={"plant": {"fmu": "p.fmu", "start_values": {"mode": 1}},
                                               "ctrl": {"fmu": "c.fmu"}}), ITF, emit_warnings=False)
    assert system.signal_names() == [*[f"ctrl.omega[{i}]" for i in range(1, 5)], "ctrl.count",
                                     "plant.omega[2]", "plant.omega[3]"]
    e = error(GOOD, recording={"signals": ["ctrl.zz*"]})
    assert "matches no output" in str(e)


def test_compress_names():
    assert compress_names(["x[1]", "x[2]", "x[3]", "y", "z[2]", "z[4]"]) == ["x[1:3]", "y", "z[2]", "z[4]"]


def test_seed_is_bound_to_parameters_unless_given_explicitly():
    dist = interface("Dist", [var("seed", 0, "parameter", "Integer"), var("f", 1, "output")])
    comps = {"d1": {"fmu": "d.fmu"}, "d2": {"fmu": "d.fmu", "start_values": {"seed": 99}}}
    sc = parse_scenario({"simulation": {"stop": 1.0, "step": 0.1, "seed": 7, "seed_to": ["d1.seed", "d2.seed"]},
                         "components": comps}, FILE)
    system = build_system(sc, {"d1": dist, "d2": dist}, emit_warnings=False)
    assert [(sv.variable.name, sv.value) for sv in system.instances["d1"].start_values] == [("seed", 7)]
    assert [(sv.variable.name, sv.value) for sv in system.instances["d2"].start_values] == [("seed", 99)]
    sc.simulation.seed_to = ["d1.sed"]
    with pytest.raises(ScenarioError) as info:
        build_system(sc, {"d1": dist, "d2": dist}, emit_warnings=False)
    assert "seed" in info.value.suggestions


def test_shortened_last_step_refused_for_fixed_step_fmu():
    fixed = interface("Fixed", [var("y", 0, "output")])
    fixed.can_handle_variable_step = False
    comps = {"f": {"fmu": "f.fmu", "step_multiple": 3}}
    sc = parse_scenario({"simulation": {"stop": 1.0, "step": 0.1}, "components": comps}, FILE)
    with pytest.raises(ScenarioError, match="not a multiple of step_multiple = 3") as info:
        build_system(sc, {"f": fixed}, emit_warnings=False)
    assert info.value.component == "f"
    sc = parse_scenario({"simulation": {"stop": 1.2, "step": 0.1}, "components": comps}, FILE)
    assert build_system(sc, {"f": fixed}, emit_warnings=False).instances["f"].step_multiple == 3

"""Fleet expansion of scenario tables: names rewritten per vehicle, shared parts kept once."""

from __future__ import annotations

import pytest

from orchestration.errors import ScenarioError
from orchestration.fleet import expand_fleet

BASE = {
    "simulation": {"stop": 1.0, "step": 0.01, "seed_to": ["disturbance.seed"]},
    "components": {
        "plant": {"fmu": "p.fmu"},
        "controller": {"fmu": "c.fmu", "start_values": {"k": 2.0}},
        "current": {"fmu": "w.fmu"},
    },
    "connections": [
        {"from": "controller.omega[1:4]", "to": "plant.omega[1:4]"},
        {"from": ["plant.x", "plant.y"], "to": ["controller.xhat[1]", "controller.xhat[2]"]},
        {"from": "current.v[1:3]", "to": "plant.current[1:3]"},
    ],
    "recording": {"signals": ["plant.*", "current.v[1]"]},
    "metrics": [{"name": "rms", "kind": "rms", "expr": "hypot(plant.x - 1, plant.y)"},
                {"name": "cur", "kind": "max", "expr": "current.v[1]"}],
    "plots": [{"file": "pos.png", "signals": ["plant.x"]}],
    "variants": {"slow": {"start_values": {"controller": {"k": 1.0}, "current": {"v0": 0.1}}}},
    "fleet": {"count": 2, "template": ["plant", "controller"],
              "start_values": {"controller.target[1]": [1.0, 5.0]}},
}


def test_template_components_are_copied_and_renamed() -> None:
    out = expand_fleet(BASE)
    assert list(out["components"]) == ["plant_1", "plant_2", "controller_1", "controller_2", "current"]
    assert out["components"]["controller_2"]["start_values"] == {"k": 2.0, "target[1]": 5.0}
    assert out["components"]["controller_1"]["start_values"] == {"k": 2.0, "target[1]": 1.0}
    assert "fleet" not in out and "fleet" in BASE  # input untouched


def test_connections_metrics_plots_and_variants_are_repeated_per_vehicle() -> None:
    out = expand_fleet(BASE)
    conns = [(c["from"], c["to"]) for c in out["connections"]]
    assert ("controller_2.omega[1:4]", "plant_2.omega[1:4]") in conns
    assert (["plant_1.x", "plant_1.y"], ["controller_1.xhat[1]", "controller_1.xhat[2]"]) in conns
    assert ("current.v[1:3]", "plant_1.current[1:3]") in conns  # shared source feeds every vehicle
    assert ("current.v[1:3]", "plant_2.current[1:3]") in conns
    assert len(conns) == 6
    assert out["recording"]["signals"] == ["plant_1.*", "plant_2.*", "current.v[1]"]
    assert [m["name"] for m in out["metrics"]] == ["rms_1", "rms_2", "cur"]
    assert out["metrics"][1]["expr"] == "hypot(plant_2.x - 1, plant_2.y)"
    assert [p["file"] for p in out["plots"]] == ["pos_1.png", "pos_2.png"]
    assert out["variants"]["slow"]["start_values"] == {"controller_1": {"k": 1.0}, "controller_2": {"k": 1.0},
                                                       "current": {"v0": 0.1}}
    assert out["simulation"]["seed_to"] == ["disturbance.seed"]  # not a template component: kept


def test_names_inside_other_identifiers_are_not_rewritten() -> None:
    data = dict(BASE, components={**BASE["components"], "plant2": {"fmu": "q.fmu"}},
                connections=[{"from": "plant2.x", "to": "controller.xhat[1]"}])
    out = expand_fleet(data)
    assert [c["from"] for c in out["connections"]] == ["plant2.x", "plant2.x"]


@pytest.mark.parametrize(
    ("fleet", "pattern"),
    [({"count": 0, "template": ["plant"]}, "'count' must be an integer >= 1"),
     ({"count": 2, "template": ["plnt"]}, "did you mean 'plant'"),
     ({"count": 2, "template": ["plant"], "start_values": {"plant.m": [1.0]}}, "needs a list of 2 values"),
     ({"count": 2, "template": ["plant"], "cout": 3}, "unknown key 'cout'")],
)
def test_bad_fleet_tables(fleet: dict, pattern: str) -> None:
    with pytest.raises(ScenarioError, match=pattern):
        expand_fleet(dict(BASE, fleet=fleet))


@pytest.mark.parametrize("position", ["before", "after"])
def test_a_component_named_like_a_generated_vehicle_member_is_refused_not_dropped(position: str) -> None:
    # the user's plant_1 would be overwritten by vehicle 1's copy of 'plant' (or overwrite it): refused either way
    own = {"plant_1": {"fmu": "mine.fmu"}}
    comps = {**own, **BASE["components"]} if position == "before" else {**BASE["components"], **own}
    with pytest.raises(ScenarioError) as info:
        expand_fleet(dict(BASE, components=comps), file="f.toml")
    msg = str(info.value)
    assert msg.startswith("f.toml, component 'plant_1': ") and "\n" not in msg
    assert "vehicle 1 of template component 'plant'" in msg
    # a name the fleet does not generate is kept beside the vehicles (count 2: plant_3 is free)
    out = expand_fleet(dict(BASE, components={**BASE["components"], "plant_3": {"fmu": "mine.fmu"}}))
    assert out["components"]["plant_3"] == {"fmu": "mine.fmu"}
    assert [n for n in out["components"] if n.startswith("plant")] == ["plant_1", "plant_2", "plant_3"]


def test_template_components_with_a_dot_or_a_space_are_found_quoted_or_bare() -> None:
    """``Vessel.Thruster`` holds a dot and ``DP Controller`` a space (SSP names; quoted in a scenario file)."""
    data = {
        "simulation": {"stop": 1.0, "step": 0.1},
        "components": {"Vessel": {"fmu": "v.fmu"}, "Vessel.Thruster": {"fmu": "t.fmu"},
                       "DP Controller": {"fmu": "c.fmu"}},
        "connections": [{"from": "'DP Controller'.y", "to": '"Vessel.Thruster".rpm'},
                        {"from": "Vessel.Thruster.rpm", "to": "Vessel.u"}],
        "metrics": [{"name": "top", "kind": "max", "expr": 'abs("Vessel.Thruster".rpm) + Vessel.u'}],
        "fleet": {"count": 2, "template": ["Vessel.Thruster", "DP Controller"],
                  "start_values": {'"Vessel.Thruster".rpm_max': [10.0, 20.0],
                                   "'DP Controller'.gain": [1.0, 2.0], "Vessel.Thruster.d": [0.1, 0.2]}},
    }
    out = expand_fleet(data)
    assert list(out["components"]) == ["Vessel", "Vessel.Thruster_1", "Vessel.Thruster_2", "DP Controller_1",
                                       "DP Controller_2"]
    assert out["components"]["Vessel.Thruster_2"]["start_values"] == {"rpm_max": 20.0, "d": 0.2}
    assert out["components"]["DP Controller_1"]["start_values"] == {"gain": 1.0}
    assert [(c["from"], c["to"]) for c in out["connections"]] == [
        ("'DP Controller_1'.y", '"Vessel.Thruster_1".rpm'), ("'DP Controller_2'.y", '"Vessel.Thruster_2".rpm'),
        ("Vessel.Thruster_1.rpm", "Vessel.u"), ("Vessel.Thruster_2.rpm", "Vessel.u")]
    assert [m["expr"] for m in out["metrics"]] == ['abs("Vessel.Thruster_1".rpm) + Vessel.u',
                                                   'abs("Vessel.Thruster_2".rpm) + Vessel.u']


@pytest.mark.parametrize("key", ["plant", "plnt.m", '"plant.m'])
def test_a_fleet_start_value_key_without_a_template_component_is_refused(key: str) -> None:
    with pytest.raises(ScenarioError, match=r"\[fleet.start_values\]: .* must be 'template_component.variable'"
                                            r".*did you mean 'plant'"):
        expand_fleet(dict(BASE, fleet={"count": 2, "template": ["plant"], "start_values": {key: [1.0, 2.0]}}))

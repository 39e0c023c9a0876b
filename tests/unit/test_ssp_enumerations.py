"""SSP export of Enumeration variables, and the FMU file names shared by the SSP and OSP exports.

SSP 1.0 requires ``name`` on a connector's ``ssc:Enumeration``, naming an entry of the SSD's
``ssd:Enumerations``. The exporter leaves out the Enumeration variables no connection uses and
writes a connected one with its type, defined from the FMU's type definition. The FMUs here are
model descriptions only (export and import read interfaces, they never instantiate); the runs,
with the compiled Reference-FMUs, are in ``tests/integration/test_ssp_feedthrough.py``.
"""

from __future__ import annotations

import zipfile
from pathlib import Path
from xml.etree import ElementTree as ET

from orchestration import parse_scenario
from orchestration.osp import OSP_NS, export_osp
from orchestration.scenario import Scenario
from orchestration.ssp import NS, export_ssp
from orchestration.ssp_import import import_ssp

# an FMU with an Enumeration input and output of type `type_name`, items `items`, and a Real pair
MODES_MD = """<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="{model}" guid="{{00000000-0000-0000-0000-0000000000{guid}}}">
  <CoSimulation modelIdentifier="{model}"/>
  <TypeDefinitions>
    <SimpleType name="{type_name}"><Enumeration>{items}</Enumeration></SimpleType>
  </TypeDefinitions>
  <ModelVariables>
    <ScalarVariable name="mode_in" valueReference="0" causality="input" variability="discrete">
      <Enumeration declaredType="{type_name}" start="1"/></ScalarVariable>
    <ScalarVariable name="mode_out" valueReference="1" causality="output" variability="discrete">
      <Enumeration declaredType="{type_name}"/></ScalarVariable>
    <ScalarVariable name="u" valueReference="2" causality="input" variability="continuous">
      <Real start="0"/></ScalarVariable>
    <ScalarVariable name="y" valueReference="3" causality="output" variability="continuous">
      <Real/></ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs><Unknown index="2" dependencies=""/><Unknown index="4" dependencies=""/></Outputs>
  </ModelStructure>
</fmiModelDescription>
"""
OFF_ON = '<Item name="off" value="1"/><Item name="on" value="2"/>'
SLOW_FAST = '<Item name="slow" value="0"/><Item name="medium" value="3"/><Item name="fast" value="7"/>'


def _fmu(path: Path, model: str, items: str = OFF_ON, type_name: str = "Mode", guid: str = "01") -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    with zipfile.ZipFile(path, "w") as z:
        z.writestr("modelDescription.xml", MODES_MD.format(model=model, items=items, type_name=type_name, guid=guid))
    return path


def _scenario(tmp_path: Path, fmus: dict[str, Path], connections: list[tuple[str, str]],
              start_values: dict[str, dict[str, object]] | None = None) -> Scenario:
    data = {"name": "modes", "simulation": {"stop": 1.0, "step": 0.1},
            "components": {n: {"fmu": str(f), "start_values": (start_values or {}).get(n, {})}
                           for n, f in fmus.items()},
            "connections": [{"from": a, "to": b} for a, b in connections]}
    return parse_scenario(data, tmp_path / "modes.toml")


def _valid_ssd(ssd: str) -> None:
    import fmpy
    from lxml import etree

    schema = etree.XMLSchema(etree.parse(str(Path(fmpy.__file__).parent / "ssp" / "schema" /
                                             "SystemStructureDescription.xsd")))
    assert schema.validate(etree.fromstring(ssd.encode())), schema.error_log


def _q(prefix: str, tag: str) -> str:
    return f"{{{NS[prefix]}}}{tag}"


def _connectors(root: ET.Element) -> dict[str, dict[str, ET.Element]]:
    """Component -> connector name -> its typed child."""
    return {c.get("name", ""): {k.get("name", ""): k[0] for k in c.iter(_q("ssd", "Connector"))}
            for c in root.iter(_q("ssd", "Component"))}


def _enumerations(root: ET.Element) -> dict[str, list[tuple[str, str]]]:
    enums = root.find(_q("ssd", "Enumerations"))
    if enums is None:
        return {}
    return {e.get("name", ""): [(i.get("name", ""), i.get("value", "")) for i in e.iter(_q("ssc", "Item"))]
            for e in enums.iter(_q("ssc", "Enumeration"))}


def test_unconnected_enumerations_are_left_out_and_the_ssd_is_valid(tmp_path: Path) -> None:
    fmu = _fmu(tmp_path / "Modes.fmu", "Modes")
    sc = _scenario(tmp_path, {"a": fmu, "b": fmu}, [("a.y", "b.u")])
    out = export_ssp(sc, tmp_path / "x.ssp")
    _valid_ssd(out.ssd)
    root = ET.fromstring(out.ssd)
    conns = _connectors(root)
    assert {c: list(k) for c, k in conns.items()} == {"a": ["u", "y"], "b": ["u", "y"]}
    assert {k.tag for c in conns.values() for k in c.values()} == {_q("ssc", "Real")}
    assert root.find(_q("ssd", "Enumerations")) is None
    assert not list(root.iter(_q("ssc", "Enumeration")))


def test_a_connected_enumeration_names_its_type_defined_from_the_fmu(tmp_path: Path) -> None:
    fmu = _fmu(tmp_path / "Modes.fmu", "Modes")
    sc = _scenario(tmp_path, {"a": fmu, "b": fmu}, [("a.mode_out", "b.mode_in"), ("a.y", "b.u")])
    out = export_ssp(sc, tmp_path / "x.ssp")
    _valid_ssd(out.ssd)
    root = ET.fromstring(out.ssd)
    conns = _connectors(root)
    assert set(conns["a"]) == {"mode_out", "u", "y"} and set(conns["b"]) == {"mode_in", "u", "y"}
    for comp, var in (("a", "mode_out"), ("b", "mode_in")):
        el = conns[comp][var]
        assert el.tag == _q("ssc", "Enumeration") and el.attrib == {"name": "Mode"}
    assert _enumerations(root) == {"Mode": [("off", "1"), ("on", "2")]}
    # SSD element order: System, Enumerations, (Units,) DefaultExperiment, Annotations
    assert [c.tag.split("}")[1] for c in root] == ["System", "Enumerations", "DefaultExperiment", "Annotations"]
    # our importer reads it back: the same components and connections
    back = import_ssp(out.path)
    assert [(c.src, c.dst) for c in back.connections] == [(c.src, c.dst) for c in sc.connections]


def test_different_types_of_one_name_get_unique_names_and_equal_ones_share_one(tmp_path: Path) -> None:
    off_on = _fmu(tmp_path / "OffOn.fmu", "OffOn", guid="02")
    off_on_too = _fmu(tmp_path / "OffOnToo.fmu", "OffOnToo", guid="03")  # another file, the same definition
    speeds = _fmu(tmp_path / "Speeds.fmu", "Speeds", items=SLOW_FAST, guid="04")
    sc = _scenario(tmp_path, {"a": off_on, "b": speeds, "c": off_on_too},
                   [("a.mode_out", "b.mode_in"), ("b.mode_out", "c.mode_in"), ("c.mode_out", "a.mode_in")])
    out = export_ssp(sc, tmp_path / "x.ssp")
    _valid_ssd(out.ssd)
    root = ET.fromstring(out.ssd)
    assert _enumerations(root) == {"Mode": [("off", "1"), ("on", "2")],
                                   "Mode_2": [("slow", "0"), ("medium", "3"), ("fast", "7")]}
    conns = _connectors(root)
    assert {(c, v): conns[c][v].get("name") for c in conns for v in conns[c] if v.startswith("mode")} == {
        ("a", "mode_in"): "Mode", ("a", "mode_out"): "Mode", ("b", "mode_in"): "Mode_2",
        ("b", "mode_out"): "Mode_2", ("c", "mode_in"): "Mode", ("c", "mode_out"): "Mode"}


def test_a_start_value_of_an_unconnected_enumeration_is_bound_without_a_connector(tmp_path: Path) -> None:
    fmu = _fmu(tmp_path / "Modes.fmu", "Modes")
    sc = _scenario(tmp_path, {"a": fmu}, [], start_values={"a": {"mode_in": 2}})
    for parameter_files in (False, True):
        out = export_ssp(sc, tmp_path / f"x{parameter_files}.ssp", parameter_files=parameter_files)
        _valid_ssd(out.ssd)
        assert "mode_in" not in _connectors(ET.fromstring(out.ssd))["a"]
        assert import_ssp(out.path).components["a"].start_values == {"mode_in": 2}


def test_osp_copies_have_the_names_of_the_ssp_resources(tmp_path: Path) -> None:
    # three different files named Modes.fmu and one other: Modes.fmu, Modes_2.fmu, Modes_3.fmu in both
    fmus = {"a": _fmu(tmp_path / "1" / "Modes.fmu", "Modes", guid="05"),
            "b": _fmu(tmp_path / "2" / "Modes.fmu", "Modes", guid="06"),
            "c": _fmu(tmp_path / "Other.fmu", "Other", guid="07"),
            "d": _fmu(tmp_path / "3" / "Modes.fmu", "Modes", guid="08")}
    fmus["e"] = fmus["b"]
    sc = _scenario(tmp_path, fmus, [])
    ssp = export_ssp(sc, tmp_path / "x.ssp")
    xml = export_osp(sc, tmp_path / "osp", copy_fmus=True)
    expected = {"a": "Modes.fmu", "b": "Modes_2.fmu", "c": "Other.fmu", "d": "Modes_3.fmu", "e": "Modes_2.fmu"}
    assert ssp.fmus == {n: f"resources/{f}" for n, f in expected.items()}
    sims = {s.get("name"): s.get("source") for s in ET.parse(xml).getroot().iter(f"{{{OSP_NS}}}Simulator")}
    assert sims == expected
    assert sorted(p.name for p in xml.parent.glob("*.fmu")) == sorted(set(expected.values()))
    with zipfile.ZipFile(ssp.path) as z:
        for n, name in expected.items():  # each name holds the component's own FMU, in both exports
            assert (xml.parent / name).read_bytes() == fmus[n].read_bytes() == z.read(f"resources/{name}")

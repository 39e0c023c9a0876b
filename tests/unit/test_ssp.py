"""Unit tests of orchestration.ssp (and .osp): schema validity, exact round trip of the structure, errors.

The FMUs here are model descriptions only (no binaries): export and import read interfaces,
they never instantiate. Runs are in tests/integration/test_interop_*.py.
"""

from __future__ import annotations

import os
import zipfile
from pathlib import Path
from xml.etree import ElementTree as ET

import pytest

from orchestration import ScenarioError, parse_scenario
from orchestration.osp import OSP_NS, export_osp
from orchestration.ssp import NS, export_ssp
from orchestration.ssp_import import import_ssp

SOURCE_MD = """<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="Source" guid="{00000000-0000-0000-0000-00000000000a}">
  <CoSimulation modelIdentifier="Source"/>
  <UnitDefinitions><Unit name="N"><BaseUnit kg="1" m="1" s="-2"/></Unit></UnitDefinitions>
  <ModelVariables>
    <ScalarVariable name="k" valueReference="0" causality="parameter" variability="fixed">
      <Real start="1"/></ScalarVariable>
    <ScalarVariable name="n" valueReference="1" causality="parameter" variability="fixed">
      <Integer start="1"/></ScalarVariable>
    <ScalarVariable name="on" valueReference="2" causality="parameter" variability="fixed">
      <Boolean start="true"/></ScalarVariable>
    <ScalarVariable name="mode" valueReference="3" causality="parameter" variability="fixed">
      <String start="a"/></ScalarVariable>
    <ScalarVariable name="y[1]" valueReference="4" causality="output" variability="continuous" description="first">
      <Real unit="N"/></ScalarVariable>
    <ScalarVariable name="y[2]" valueReference="5" causality="output" variability="continuous">
      <Real unit="N"/></ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs><Unknown index="5" dependencies=""/><Unknown index="6" dependencies=""/></Outputs>
  </ModelStructure>
</fmiModelDescription>
"""

SINK_MD = """<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="Sink" guid="{00000000-0000-0000-0000-00000000000b}">
  <CoSimulation modelIdentifier="Sink"/>
  <UnitDefinitions><Unit name="N"><BaseUnit kg="1" m="1" s="-2"/></Unit></UnitDefinitions>
  <ModelVariables>
    <ScalarVariable name="u[1]" valueReference="0" causality="input" variability="continuous">
      <Real start="0" unit="N"/></ScalarVariable>
    <ScalarVariable name="u[2]" valueReference="1" causality="input" variability="continuous">
      <Real start="0" unit="N"/></ScalarVariable>
    <ScalarVariable name="z" valueReference="2" causality="output" variability="continuous">
      <Real/></ScalarVariable>
  </ModelVariables>
  <ModelStructure><Outputs><Unknown index="3" dependencies=""/></Outputs></ModelStructure>
</fmiModelDescription>
"""


def _fmu(path: Path, md: str) -> Path:
    with zipfile.ZipFile(path, "w") as z:
        z.writestr("modelDescription.xml", md)
    return path


@pytest.fixture
def scenario(tmp_path):
    src, snk = _fmu(tmp_path / "Source.fmu", SOURCE_MD), _fmu(tmp_path / "Sink.fmu", SINK_MD)
    data = {
        "name": "unit",
        "simulation": {"start": 0.5, "stop": 2.5, "step": 0.1, "algorithm": "gauss-seidel", "seed": 7,
                       "seed_to": ["source.n"]},
        "components": {
            "source": {"fmu": str(src), "start_values": {"k": 0.1 + 0.2, "on": False, "mode": "b"}},
            "sink": {"fmu": str(snk), "step_multiple": 4, "start_values": {"u[2]": -1e-300}},
        },
        "connections": [{"from": "source.y[1]", "to": "sink.u[1]"}],
        "recording": {"signals": ["sink.z", "source.y[1]"]},
        "metrics": [{"name": "zmax", "kind": "max", "expr": "sink.z", "window": [1.0, 2.0]}],
        "events": [{"time": 1.0, "variable": "sink.u[2]", "value": 3.0}],
    }
    return parse_scenario(data, tmp_path / "unit.toml")


def _schema(name: str):
    import fmpy
    from lxml import etree

    d = Path(fmpy.__file__).parent / "ssp" / "schema"
    return etree.XMLSchema(etree.parse(str(d / name)))


@pytest.mark.parametrize("parameter_files", [False, True])
def test_exported_ssd_and_ssv_are_valid_ssp_1_0(scenario, tmp_path, parameter_files):
    from lxml import etree

    out = export_ssp(scenario, tmp_path / "x.ssp", parameter_files=parameter_files)
    with zipfile.ZipFile(out.path) as z:
        names = set(z.namelist())
        ssd = etree.fromstring(z.read("SystemStructure.ssd"))
        ssd_schema = _schema("SystemStructureDescription.xsd")
        assert ssd_schema.validate(ssd), ssd_schema.error_log
        assert {"resources/Source.fmu", "resources/Sink.fmu"} <= names
        if parameter_files:
            ssv_schema = _schema("SystemStructureParameterValues.xsd")
            for n in ("resources/source.ssv", "resources/sink.ssv"):
                assert ssv_schema.validate(etree.fromstring(z.read(n))), ssv_schema.error_log
        else:
            assert not [n for n in names if n.endswith(".ssv")]


def test_fmpys_ssd_reader_reads_our_export(scenario, tmp_path):
    from fmpy.ssp.ssd import read_ssd

    out = export_ssp(scenario, tmp_path / "x.ssp")
    ssd = read_ssd(str(out.path))  # a second parser, which also validates against the schema
    assert [e.name for e in ssd.system.elements] == ["source", "sink"]
    assert [(c.startElement, c.startConnector, c.endElement, c.endConnector) for c in ssd.system.connections] == \
        [("source", "y[1]", "sink", "u[1]")]


def test_export_writes_types_units_bindings_and_osp_annotations(scenario, tmp_path):
    out = export_ssp(scenario, tmp_path / "x.ssp")
    root = ET.fromstring(out.ssd)
    q = lambda p, t: f"{{{NS[p]}}}{t}"  # noqa: E731
    comps = {c.get("name"): c for c in root.iter(q("ssd", "Component"))}
    assert comps["source"].get("source") == "resources/Source.fmu"
    conn = {c.get("name"): c for c in comps["source"].iter(q("ssd", "Connector"))}
    assert conn["y[1]"].get("kind") == "output" and conn["y[1]"].find(q("ssc", "Real")).get("unit") == "N"
    params = {p.get("name"): p[0] for p in comps["source"].iter(q("ssv", "Parameter"))}
    assert params["k"].tag == q("ssv", "Real") and float(params["k"].get("value")) == 0.1 + 0.2  # exact
    assert params["n"].tag == q("ssv", "Integer") and params["n"].get("value") == "7"  # the seed
    assert params["on"].tag == q("ssv", "Boolean") and params["on"].get("value") == "false"
    assert params["mode"].tag == q("ssv", "String") and params["mode"].get("value") == "b"
    hint = comps["sink"].find(f".//{q('osp', 'StepSizeHint')}")
    assert float(hint.get("value")) == pytest.approx(0.4, rel=1e-15)
    base = root.find(f".//{q('osp', 'FixedStepAlgorithm')}")
    assert float(base.get("baseStepSize")) == 0.1
    exp = root.find(q("ssd", "DefaultExperiment"))
    assert (float(exp.get("startTime")), float(exp.get("stopTime"))) == (0.5, 2.5)
    unit = root.find(f"{q('ssd', 'Units')}/{q('ssc', 'Unit')}")
    assert unit.get("name") == "N" and unit[0].attrib == {"kg": "1", "m": "1", "s": "-2"}
    (c,) = root.iter(q("ssd", "Connection"))
    assert c.attrib == {"startElement": "source", "startConnector": "y[1]", "endElement": "sink",
                        "endConnector": "u[1]"}


@pytest.mark.parametrize("parameter_files", [False, True])
def test_round_trip_restores_the_scenario(scenario, tmp_path, parameter_files):
    out = export_ssp(scenario, tmp_path / "x.ssp", parameter_files=parameter_files)
    back = import_ssp(out.path)
    assert back.simulation == scenario.simulation
    assert {n: c.step_multiple for n, c in back.components.items()} == {"source": 1, "sink": 4}
    assert back.components["source"].start_values == {"k": 0.1 + 0.2, "on": False, "mode": "b", "n": 7}
    assert back.components["sink"].start_values == {"u[2]": -1e-300}
    assert [(c.src, c.dst) for c in back.connections] == [(["source.y[1]"], ["sink.u[1]"])]
    assert back.recording == scenario.recording
    assert [(m.name, m.kind, m.expr, m.window) for m in back.metrics] == [("zmax", "max", "sink.z", (1.0, 2.0))]
    assert [(e.time, e.variable, e.value) for e in back.events] == [(1.0, "sink.u[2]", 3.0)]
    # the FMUs inside the archive are the same files
    assert back.components["sink"].fmu.read_bytes() == scenario.components["sink"].fmu.read_bytes()


def test_options_override_the_ssp(scenario, tmp_path):
    out = export_ssp(scenario, tmp_path / "x.ssp")
    back = import_ssp(out.path, step=0.05, algorithm="jacobi", stop=1.5, set_values={"source.k": 2.0})
    assert (back.simulation.step, back.simulation.algorithm, back.simulation.stop) == (0.05, "jacobi", 1.5)
    assert back.components["source"].start_values["k"] == 2.0


def _ssd(tmp_path: Path, body: str, version: str = "1.0", experiment: str = '<ssd:DefaultExperiment stopTime="1"/>'):
    _fmu(tmp_path / "Source.fmu", SOURCE_MD)
    _fmu(tmp_path / "Sink.fmu", SINK_MD)
    text = f"""<?xml version="1.0"?>
<ssd:SystemStructureDescription version="{version}" name="t" xmlns:ssd="{NS['ssd']}" xmlns:ssc="{NS['ssc']}"
    xmlns:ssv="{NS['ssv']}">
  <ssd:System name="s">
    <ssd:Elements>
      <ssd:Component name="source" source="Source.fmu"/>
      <ssd:Component name="sink" source="Sink.fmu"/>
      {body}
    </ssd:Elements>
  </ssd:System>
  {experiment}
</ssd:SystemStructureDescription>"""
    if "<ssd:Connections>" in body:
        elements, _, connections = body.partition("<ssd:Connections>")
        text = text.replace(body, elements).replace("</ssd:Elements>",
                                                    "</ssd:Elements>\n<ssd:Connections>" + connections)
    path = tmp_path / "SystemStructure.ssd"
    path.write_text(text)
    return path


@pytest.mark.parametrize(("body", "kwargs", "match"), [
    ("", {"version": "2.0"}, "SSP version '2.0' is not supported"),
    ("", {"experiment": ""}, "no stop time"),
    ('<ssd:SignalDictionaryReference name="sd" dictionary="d"/>', {},
     "ssd:SignalDictionaryReference elements are not supported"),
    ('<ssd:Connections><ssd:Connection startElement="source" startConnector="y[1]" endElement="snik" '
     'endConnector="u[1]"/></ssd:Connections>', {}, r"unknown element 'snik'.*did you mean 'sink'"),
    ('<ssd:Connections><ssd:Connection startElement="source" startConnector="y[1]" endElement="sink" '
     'endConnector="u[1]"><ssc:BooleanMappingTransformation/></ssd:Connection></ssd:Connections>', {},
     "ssc:BooleanMappingTransformation is not supported"),
])
def test_unsupported_or_wrong_content_is_refused_by_name(tmp_path, body, kwargs, match):
    path = _ssd(tmp_path, body, **kwargs)
    with pytest.raises(ScenarioError, match=match):
        import_ssp(path, step=0.1)


def test_parameter_errors_name_the_component_and_variable(tmp_path):
    path = _ssd(tmp_path, "")
    text = path.read_text().replace(
        '<ssd:Component name="source" source="Source.fmu"/>',
        '<ssd:Component name="source" source="Source.fmu"><ssd:ParameterBindings><ssd:ParameterBinding>'
        '<ssd:ParameterValues><ssv:ParameterSet version="1.0" name="p"><ssv:Parameters>'
        '<ssv:Parameter name="kk"><ssv:Real value="1"/></ssv:Parameter></ssv:Parameters></ssv:ParameterSet>'
        '</ssd:ParameterValues></ssd:ParameterBinding></ssd:ParameterBindings></ssd:Component>')
    path.write_text(text)
    with pytest.raises(ScenarioError, match=r"component 'source', variable 'kk'.*did you mean 'k'"):
        import_ssp(path, step=0.1)
    path.write_text(text.replace('name="kk"><ssv:Real value="1"/>', 'name="on"><ssv:Real value="1"/>'))
    with pytest.raises(ScenarioError, match="ssv:Real value for the Boolean variable"):
        import_ssp(path, step=0.1)


def test_connector_type_must_match_the_fmu(tmp_path):
    path = _ssd(tmp_path, "")
    path.write_text(path.read_text().replace(
        '<ssd:Component name="sink" source="Sink.fmu"/>',
        '<ssd:Component name="sink" source="Sink.fmu"><ssd:Connectors><ssd:Connector name="u[1]" kind="input">'
        '<ssc:Integer/></ssd:Connector></ssd:Connectors></ssd:Component>'))
    with pytest.raises(ScenarioError, match=r"component 'sink', variable 'u\[1\]'.*ssc:Integer"):
        import_ssp(path, step=0.1)


def test_osp_export_is_valid_for_libcosims_schema(scenario, tmp_path):
    xml = export_osp(scenario, tmp_path / "osp")
    root = ET.parse(xml).getroot()
    assert root.tag == f"{{{OSP_NS}}}OspSystemStructure" and root.get("version") == "0.1"
    sims = {s.get("name"): s for s in root.iter(f"{{{OSP_NS}}}Simulator")}
    assert float(sims["sink"].get("stepSize")) == pytest.approx(0.4, rel=1e-15)
    assert (xml.parent / sims["source"].get("source")).resolve() == scenario.components["source"].fmu.resolve()
    values = {iv.get("variable"): iv[0] for iv in sims["source"].iter(f"{{{OSP_NS}}}InitialValue")}
    assert values["n"].tag.endswith("Integer") and values["n"].get("value") == "7"
    assert values["on"].tag.endswith("Boolean") and values["on"].get("value") == "false"
    # element order of libcosim's OspSystemStructure.xsd
    order = [c.tag.split("}")[1] for c in root]
    assert order == ["StartTime", "EndTime", "BaseStepSize", "Algorithm", "Simulators", "Connections"]
    assert os.path.isabs(sims["sink"].get("source")) is False


def test_cli_export_and_load_any(tmp_path, capsys):
    from orchestration.cli import main
    from orchestration.scenario import load_any

    _fmu(tmp_path / "Source.fmu", SOURCE_MD)
    _fmu(tmp_path / "Sink.fmu", SINK_MD)
    toml = tmp_path / "s.toml"
    toml.write_text('[simulation]\nstop = 1.0\nstep = 0.1\n[components.source]\nfmu = "Source.fmu"\n'
                    '[components.sink]\nfmu = "Sink.fmu"\n[[connections]]\nfrom = "source.y[1:2]"\nto = "sink.u[1:2]"\n'
                    '[variants.fast]\nsimulation = { step = 0.05 }\n')
    assert main(["export-ssp", str(toml), "--variant", "fast", "--set", "source.k=3",
                 "--out", str(tmp_path / "o.ssp"), "--osp", str(tmp_path / "osp")]) == 0
    assert str(tmp_path / "o.ssp") in capsys.readouterr().out
    assert (tmp_path / "osp" / "OspSystemStructure.xml").is_file() and (tmp_path / "osp" / "Sink.fmu").is_file()
    back = load_any(tmp_path / "o.ssp")
    assert back.simulation.step == 0.05 and back.components["source"].start_values == {"k": 3.0}
    assert load_any(toml, "fast").simulation.step == 0.05
    with pytest.raises(ScenarioError, match="an SSP has no variants"):
        load_any(tmp_path / "o.ssp", "fast")

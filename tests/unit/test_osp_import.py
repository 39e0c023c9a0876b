"""``OspSystemStructure.xml`` -> scenario: simulators, steps, initial values, connections, groups, refusals.

The FMUs are model descriptions only (never instantiated); the runs of a published OSP system are in
``tests/integration/test_interop_foreign.py``.
"""

from __future__ import annotations

import zipfile
from pathlib import Path

import pytest

from orchestration import ScenarioError
from orchestration.osp import export_osp
from orchestration.osp_import import import_osp, is_osp_path
from orchestration.scenario import load_any
from orchestration.system import build_system

MD = """<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="{name}" guid="{{00000000-0000-0000-0000-00000000000{i}}}">
  <CoSimulation modelIdentifier="{name}"/>
  <ModelVariables>
    <ScalarVariable name="k" valueReference="0" causality="parameter" variability="fixed"><Real start="1"/>
    </ScalarVariable>
    <ScalarVariable name="mode" valueReference="1" causality="parameter" variability="fixed"><String start="a"/>
    </ScalarVariable>
    <ScalarVariable name="u[1]" valueReference="2" causality="input" variability="continuous"><Real start="0"/>
    </ScalarVariable>
    <ScalarVariable name="u[2]" valueReference="3" causality="input" variability="continuous"><Real start="0"/>
    </ScalarVariable>
    <ScalarVariable name="y[1]" valueReference="4" causality="output" variability="continuous"><Real/>
    </ScalarVariable>
    <ScalarVariable name="y[2]" valueReference="5" causality="output" variability="continuous"><Real/>
    </ScalarVariable>
  </ModelVariables>
  <ModelStructure><Outputs><Unknown index="5" dependencies=""/><Unknown index="6" dependencies=""/></Outputs>
  </ModelStructure>
</fmiModelDescription>
"""

GROUPS = """<?xml version="1.0" encoding="utf-8"?>
<OspModelDescription xmlns="http://opensimulationplatform.com/MSMI/OSPModelDescription" version="0.1">
  <VariableGroups>
    <Generic name="{name}">
      <LinearDisplacement name="{name}_first"><Variable ref="{a}"/></LinearDisplacement>
    </Generic>
  </VariableGroups>
</OspModelDescription>
"""

SYSTEM = """<?xml version="1.0" encoding="UTF-8"?>
<OspSystemStructure xmlns="http://opensimulationplatform.com/MSMI/OSPSystemStructure" version="0.1">
  <StartTime>0.5</StartTime>
  <BaseStepSize>0.1</BaseStepSize>
  {algorithm}
  <Simulators>
    <Simulator name="Ship A" source="A.fmu" stepSize="0.2">
      <InitialValues>
        <InitialValue variable="k"><Real value="2.5"/></InitialValue>
        <InitialValue variable="mode"><String value="b"/></InitialValue>
      </InitialValues>
    </Simulator>
    <Simulator name="b" source="B.fmu"/>
  </Simulators>
  <Connections>
    <VariableConnection><Variable simulator="b" name="u[1]"/>
      <Variable simulator="Ship A" name="y[1]"/></VariableConnection>
    <VariableGroupConnection><VariableGroup simulator="Ship A" name="out"/>
      <VariableGroup simulator="b" name="{group}"/></VariableGroupConnection>
  </Connections>
  {extra}
</OspSystemStructure>
"""


def _write(tmp_path: Path, group: str = "in", algorithm: str = "", extra: str = "") -> Path:
    for i, name in enumerate(("A", "B"), start=1):
        with zipfile.ZipFile(tmp_path / f"{name}.fmu", "w") as z:
            z.writestr("modelDescription.xml", MD.format(name=name, i=i))
    (tmp_path / "A_OspModelDescription.xml").write_text(GROUPS.format(name="out", a="y[2]"))
    (tmp_path / "B_OspModelDescription.xml").write_text(GROUPS.format(name="in", a="u[2]"))
    path = tmp_path / "OspSystemStructure.xml"
    path.write_text(SYSTEM.format(algorithm=algorithm, group=group, extra=extra))
    return path


def test_simulators_steps_initial_values_and_connections(tmp_path: Path) -> None:
    path = _write(tmp_path)
    assert is_osp_path(path) and is_osp_path(tmp_path) and not is_osp_path(tmp_path / "A_OspModelDescription.xml")
    sc = import_osp(path, stop=2.5)
    assert (sc.simulation.start, sc.simulation.stop, sc.simulation.step, sc.simulation.algorithm) == \
        (0.5, 2.5, 0.1, "jacobi")
    assert sc.components["Ship A"].step_multiple == 2 and sc.components["b"].step_multiple == 1
    assert sc.components["Ship A"].start_values == {"k": 2.5, "mode": "b"}
    conns = [str(c) for c in build_system(sc, emit_warnings=False).connections]
    # the VariableConnection is written input first: it is taken from its output; the group, nested, pairs
    assert conns == ["Ship A.y[1] -> b.u[1]", "Ship A.y[2] -> b.u[2]"]


def test_the_same_system_as_our_export(tmp_path: Path) -> None:
    sc = import_osp(_write(tmp_path), stop=2.5, set_values={"b.k": 4.0})
    back = load_any(export_osp(sc, tmp_path / "again"), stop=2.5)
    assert [str(c) for c in build_system(back, emit_warnings=False).connections] == \
        [str(c) for c in build_system(sc, emit_warnings=False).connections]
    assert back.components["b"].start_values == {"k": 4.0}


@pytest.mark.parametrize(("kwargs", "match"), [
    ({"group": "inn"}, r"simulator 'b' has no variable group 'inn'.*did you mean 'in'"),
    ({"algorithm": "<Algorithm>ecco</Algorithm>"}, r"<Algorithm>ecco</Algorithm> is not supported"),
    ({"extra": "<Functions/>"}, r"<Functions> is not supported"),
])
def test_unsupported_or_wrong_content_is_refused_by_name(tmp_path: Path, kwargs, match) -> None:
    with pytest.raises(ScenarioError, match=match):
        import_osp(_write(tmp_path, **kwargs), stop=2.5)


def test_no_stop_time_is_one_clear_error(tmp_path: Path) -> None:
    with pytest.raises(ScenarioError, match=r"no EndTime; give a stop time \(--stop\)"):
        import_osp(_write(tmp_path))

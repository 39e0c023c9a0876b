"""SSP and OSP files made hostile by hand or by another tool: each is one line, never an internal error.

A probe found the ``org.uuv-cosim`` annotation read without a check of its structure (an internal error for
a list, a string, a truncated or monstrous JSON), numbers of OSP and SSP attributes read with a bare
``float()`` (``stepSize="x"``), an ``--ssv`` export whose component named ``../evil`` wrote the archive
member ``resources/../evil.ssv`` (and an import that named its temporary folder), and an
``ssd:Connection`` without its connectors dropped with a raw Python warning. Each is now refused in one
line naming the file (component, variable, JSON path), exit status 2, nothing left in the temporary
folder; the export writes plain member names and reads back to the same run.

The material is the project's own export (``uuv-cosim export-ssp --osp``) of a small scenario of the
Modelica Reference-FMUs (Dahlquist and Feedthrough, FMI 2.0).
"""

from __future__ import annotations

import re
import sys
import zipfile
from collections.abc import Callable
from pathlib import Path, PurePosixPath

import numpy as np
import pytest
from helpers import error_lines, read_signals, refused_in_one_line, run_cli

from orchestration import cli

pytestmark = pytest.mark.integration

SCENARIO = """\
[simulation]
stop = 1.0
step = 0.1
seed = 3
[components.d]
fmu = "{dahlquist}"
start_values = {{ k = 2.0 }}
step_multiple = 2
[components.f]
fmu = "{feedthrough}"
start_values = {{ Float64_fixed_parameter = 3.0, Int32_input = 3 }}
[[connections]]
from = "d.x"
to = "f.Float64_continuous_input"
factor = 2.0
offset = 1.0
"""

EVIL = """\
[simulation]
stop = 1.0
step = 0.1
[components."../evil"]
fmu = "{dahlquist}"
start_values = {{ k = 2.0 }}
[components."a/b"]
fmu = "{feedthrough}"
start_values = {{ Float64_fixed_parameter = 3.0 }}
[[connections]]
from = '"../evil".x'
to = '"a/b".Float64_continuous_input'
[recording]
signals = ['"../evil".x', '"a/b".Float64_continuous_output']
"""

ANNOTATION = re.compile(r"<uuv:Scenario>(.*?)</uuv:Scenario>", re.DOTALL)


def scenario(tmp_path: Path, fmus, text: str = SCENARIO, name: str = "s.toml") -> Path:
    """``text`` with the Reference-FMUs' paths, written to ``tmp_path/name``."""
    path = tmp_path / name
    path.write_text(text.format(dahlquist=fmus[("Dahlquist", "2")], feedthrough=fmus[("Feedthrough", "2")]))
    return path


def exported(tmp_path: Path, fmus, *args: str, text: str = SCENARIO) -> Path:
    """The ``.ssp`` of :data:`SCENARIO` (and, with ``--osp``, its OSP folder), written by ``uuv-cosim export-ssp``."""
    ssp = tmp_path / "x.ssp"
    assert cli.main(["export-ssp", str(scenario(tmp_path, fmus, text)), "--out", str(ssp), *args]) == 0
    return ssp


def unpacked(tmp_path: Path, fmus) -> Path:
    """The ``SystemStructure.ssd`` of the export, extracted with its FMUs into ``tmp_path/ssx``."""
    with zipfile.ZipFile(exported(tmp_path, fmus)) as z:
        z.extractall(tmp_path / "ssx")
    return tmp_path / "ssx" / "SystemStructure.ssd"


def edit(path: Path, old: str, new: str) -> Path:
    """``path`` with its first ``old`` replaced by ``new`` (``old`` must be there)."""
    text = path.read_text()
    assert old in text, old
    path.write_text(text.replace(old, new, 1))
    return path


def refused(args: list[str], tmp_path: Path) -> str:
    """:func:`helpers.refused_in_one_line`, whose line names no temporary path of the archive's extraction."""
    line = refused_in_one_line(args, tmp_path)
    assert str(tmp_path / "tmp") not in line
    return line


# 1. the org.uuv-cosim annotation


def original(ssd: Path) -> str:
    match = ANNOTATION.search(ssd.read_text())
    assert match is not None
    return match.group(1)


_DEEP = '{"format":2,"x":' + "[" * 100_000 + "]" * 100_000 + "}"
_DIGITS = '{"format":2,"simulation":{"seed":1' + "0" * 5000 + "}}"
ANNOTATIONS: list[tuple[Callable[[str], str], str]] = [
    (lambda o: "[1,2]", "annotation org.uuv-cosim: its JSON must be a table (an object), not an array"),
    (lambda o: '"hello"', "annotation org.uuv-cosim: its JSON must be a table (an object), not a string"),
    (lambda o: '{"format": 2, "simulation": "x"}',
     "annotation org.uuv-cosim: 'simulation' must be a table (an object), not a string"),
    (lambda o: '{"format": 2, "components": {"a": 5}}',
     "annotation org.uuv-cosim: 'components.a' must be a table (an object), not the number 5"),
    (lambda o: '{"format": 2, "components": {"d": 5}}',
     "annotation org.uuv-cosim: 'components.d' must be a table (an object), not the number 5"),
    (lambda o: o.replace('"components": {', '"components": [1,2], "x": {'),
     "annotation org.uuv-cosim: 'components' must be a table (an object), not an array"),
    (lambda o: o[: len(o) // 2], "annotation org.uuv-cosim: not valid JSON: "),
    (lambda o: _DEEP, "annotation org.uuv-cosim: not valid JSON: arrays or objects nested too deeply"),
    (lambda o: _DIGITS, f"annotation org.uuv-cosim: not valid JSON: a number has more than "
                        f"{sys.get_int_max_str_digits()} digits"),
    (lambda o: o.replace('"step": 0.1', '"step": "x"'),
     "annotation org.uuv-cosim: 'simulation.step' must be a finite number > 0 (seconds), not a string"),
    (lambda o: o.replace('"format": 2', '"format": true'), "annotation org.uuv-cosim: format true is not supported"),
    (lambda o: '{"format": 2, "components": {"dd": {}}}',
     "annotation org.uuv-cosim: 'components.dd' is not a component of the SSD; did you mean 'd'?"),
    (lambda o: '{"format": 2, "components": {"d": {"fmu": "/x.fmu"}}}',
     "annotation org.uuv-cosim: 'components.d.fmu' is not read from the annotation"),
    (lambda o: o.replace('"seed": 3', '"seed": 1' + "0" * 30),
     "annotation org.uuv-cosim: 'simulation.seed' is an integer beyond 64 bits"),
    (lambda o: o.replace('"format": 2', '"format": 2, "events": [{"time": 0.5, "variable": "f.String_input", '
                                        '"value": ' + "[" * 100 + "]" * 100 + "}]"),
     "annotation org.uuv-cosim: 'events[0].value[0][0]"),
]


@pytest.mark.parametrize(("make", "said"), ANNOTATIONS, ids=[f"{i}" for i in range(len(ANNOTATIONS))])
def test_a_malformed_annotation_is_one_line_naming_the_ssd_and_what_is_wrong(tmp_path, fmus, make, said):
    ssd = unpacked(tmp_path, fmus)
    old = original(ssd)
    edit(ssd, f"<uuv:Scenario>{old}</uuv:Scenario>", f"<uuv:Scenario>{make(old)}</uuv:Scenario>")
    line = refused(["run", str(ssd), "--out", str(tmp_path / "o")], tmp_path)
    assert line.startswith(f"error: {ssd}") and said in line, line
    assert len(line) < 300
    assert not (tmp_path / "o" / "signals.csv").exists()


@pytest.mark.parametrize("command", [["validate"], ["compare", "--out", "c"], ["export-ssp", "--out", "y.ssp"]])
def test_every_command_that_reads_the_annotation_refuses_it_in_the_same_line(tmp_path, fmus, command):
    ssd = unpacked(tmp_path, fmus)
    edit(ssd, f"<uuv:Scenario>{original(ssd)}</uuv:Scenario>", "<uuv:Scenario>[1,2]</uuv:Scenario>")
    args = [command[0], str(ssd), *(str(tmp_path / a) if i % 2 else a for i, a in enumerate(command[1:]))]
    line = refused(args, tmp_path)
    assert line == f"error: {ssd}: annotation org.uuv-cosim: its JSON must be a table (an object), not an array"
    assert not (tmp_path / "y.ssp").exists()


# 2. numbers of OSP and SSP attributes

HUGE = "1" + "0" * 5000
OSP_CASES = [
    ('stepSize="0.2"', 'stepSize="x"', "component 'd', variable 'stepSize': Simulator stepSize \"x\" is not a number"),
    ('stepSize="0.2"', 'stepSize="nan"', "variable 'stepSize': Simulator stepSize \"nan\" is not a finite number"),
    ('stepSize="0.2"', 'stepSize="inf"', "variable 'stepSize': Simulator stepSize \"inf\" is not a finite number"),
    ('stepSize="0.2"', 'stepSize=""', "component 'd', variable 'stepSize': Simulator stepSize \"\" is not a number"),
    ('stepSize="0.2"', f'stepSize="{HUGE}"', 'Simulator stepSize "1000000000000000000000000000000000000000... '
                                             '(5001 characters)" is not a finite number'),
    ('stepSize="0.2"', 'stepSize="1_0"', "Simulator stepSize \"1_0\" is not a number"),
    ("<BaseStepSize>0.1<", "<BaseStepSize>nan<",
     "variable 'BaseStepSize': BaseStepSize \"nan\" is not a finite number"),
    ("<BaseStepSize>0.1<", "<BaseStepSize>1e-320<", "stepSize 0.2 s is not a whole multiple of the base step"),
    ("<EndTime>1.0<", "<EndTime>0<", "variable 'stop': simulation.stop (0.0) must be greater than start"),
    ('<Real value="2.0" />', '<Real value="1_0" />', "component 'd', variable 'k': InitialValue Real value '1_0' "
                                                     "is not valid"),
    ('<Integer value="3" />', f'<Integer value="{HUGE}" />', "component 'f', variable 'Int32_input': InitialValue "
                                                             "Integer value '10000000000"),
]


@pytest.mark.parametrize(("old", "new", "said"), OSP_CASES)
def test_a_number_of_an_osp_system_structure_that_is_none_is_one_line(tmp_path, fmus, old, new, said):
    plain = SCENARIO.replace("factor = 2.0\noffset = 1.0\n", "")  # a VariableConnection has no factor
    exported(tmp_path, fmus, "--osp", str(tmp_path / "osp"), text=plain)
    xml = edit(tmp_path / "osp" / "OspSystemStructure.xml", old, new)
    line = refused(["run", str(xml), "--out", str(tmp_path / "o")], tmp_path)
    assert line.startswith(f"error: {xml}") and said in line, line
    assert len(line) < 300


UNITS = '<ssd:Units><ssc:Unit name="u"><ssc:BaseUnit m="1" factor="x" /></ssc:Unit></ssd:Units><ssd:DefaultExperiment'
SSD_CASES = [
    ("<ssd:DefaultExperiment", UNITS, "variable 'factor': ssc:Unit 'u' ssc:BaseUnit factor \"x\" is not a number"),
    ('baseStepSize="0.1"', 'baseStepSize="x"', "osp:FixedStepAlgorithm baseStepSize \"x\" is not a number"),
    ('StepSizeHint value="0.2"', 'StepSizeHint value=""', "osp:StepSizeHint value \"\" is not a number"),
    ('factor="2.0"', 'factor="1_0"', "component 'f': the system, connection #1: ssc:LinearTransformation factor "
                                     "\"1_0\" is not a number"),
    ('offset="1.0"', 'offset="1_0"', "ssc:LinearTransformation offset \"1_0\" is not a number"),
    ('<ssv:Integer value="3" />', '<ssv:Integer value="1_0" />', "ssv:Integer value \"1_0\" is not valid"),
    ("<ssd:DefaultExperiment", UNITS.replace('m="1" factor="x"', 'm="x"'), "ssc:BaseUnit m \"x\" is not a number"),
]


@pytest.mark.parametrize(("old", "new", "said"), SSD_CASES)
def test_a_number_of_an_ssd_that_is_none_is_one_line(tmp_path, fmus, old, new, said):
    ssd = edit(unpacked(tmp_path, fmus), old, new)
    line = refused(["run", str(ssd), "--out", str(tmp_path / "o")], tmp_path)
    assert line.startswith(f"error: {ssd}") and said in line, line


# 3. archive members named after components, and references that leave the archive


def test_export_writes_plain_member_names_for_any_component_name_and_reads_back_to_the_same_run(tmp_path, fmus):
    ssp = exported(tmp_path, fmus, "--ssv", text=EVIL)
    with zipfile.ZipFile(ssp) as z:
        names = z.namelist()
    assert all(".." not in PurePosixPath(n).parts and not n.startswith("/") and "//" not in n for n in names), names
    assert sorted(n for n in names if n.endswith(".ssv")) == ["resources/_evil.ssv", "resources/a_b.ssv"]
    assert all(PurePosixPath(n).parent == PurePosixPath("resources") for n in names if n != "SystemStructure.ssd")
    for source, out in ((ssp, "from_ssp"), (tmp_path / "s.toml", "from_toml")):
        done = run_cli(["run", str(source), "--out", str(tmp_path / out)])
        assert done.returncode == 0, done.stderr
    a, b = (read_signals(tmp_path / out / "signals.csv") for out in ("from_ssp", "from_toml"))
    assert a.keys() == b.keys() and "../evil.x" in a
    assert np.array_equal(a["../evil.x"], b["../evil.x"]) and not np.all(a["../evil.x"] == a["../evil.x"][0])
    assert all(np.array_equal(a[k], b[k]) for k in a if a[k].dtype.kind == "f")


def rezipped(src: Path, dst: Path, ssd_edit: Callable[[str], str] = lambda s: s,
             members: dict[str, str] | None = None) -> Path:
    """A copy of the archive ``src``: its SSD edited, ``members`` added or replaced."""
    members = members or {}
    with zipfile.ZipFile(src) as z, zipfile.ZipFile(dst, "w") as out:
        for info in z.infolist():
            if info.filename not in members:
                data = z.read(info)
                out.writestr(info, ssd_edit(data.decode()) if info.filename == "SystemStructure.ssd" else data)
        for name, text in members.items():
            out.writestr(name, text)
    return dst


def test_a_source_that_leaves_the_archive_or_names_no_member_is_one_line_without_temporary_paths(tmp_path, fmus):
    ssp = exported(tmp_path, fmus, "--ssv")
    cases = {
        "../Dahlquist.fmu": "component 'd', variable 'source': source '../Dahlquist.fmu' points outside the archive",
        str(fmus[("Dahlquist", "2")]): "points outside the archive",
        "resources/Dahlquis.fmu": "source 'resources/Dahlquis.fmu' is not a file of the archive; did you mean "
                                  "'resources/Dahlquist.fmu' or 'resources/Feedthrough.fmu'?",
    }
    for i, (source, said) in enumerate(cases.items()):
        bad = rezipped(ssp, tmp_path / f"bad{i}.ssp", lambda s, source=source: s.replace(
            'source="resources/Dahlquist.fmu"', f'source="{source}"'))
        line = refused(["run", str(bad), "--out", str(tmp_path / "o")], tmp_path)
        assert line.startswith(f"error: {bad}!SystemStructure.ssd") and said in line, line
        assert "uuv-ssp-" not in line


def test_an_archive_member_with_a_dotdot_part_and_a_broken_ssv_are_named_inside_the_archive(tmp_path, fmus):
    ssp = exported(tmp_path, fmus, "--ssv")
    slip = rezipped(ssp, tmp_path / "slip.ssp", lambda s: s.replace("resources/d.ssv", "resources/../d.ssv"),
                    {"resources/../d.ssv": "<x/>"})
    line = refused(["run", str(slip), "--out", str(tmp_path / "o")], tmp_path)
    assert line == f"error: {slip}: archive member 'resources/../d.ssv' has a '..' part or is absolute (a zip-slip " \
                   "entry: nothing is extracted)"
    broken = rezipped(ssp, tmp_path / "broken.ssp", members={"resources/d.ssv": "<oops"})
    line = refused(["run", str(broken), "--out", str(tmp_path / "o")], tmp_path)
    assert line.startswith(f"error: {broken}!resources/d.ssv: not valid XML"), line
    assert "uuv-ssp-" not in line


# 4. connections without their connectors


@pytest.mark.parametrize(("connection", "said"), [
    ('<ssd:Connection startElement="d" />', 'the system, connection #1 (startElement="d"): no startConnector and no '
                                            "endConnector (SSP 1.0 requires startConnector and endConnector)"),
    ('<ssd:Connection startElement="d" startConnector="x" endElement="f" />',
     'connection #1 (startElement="d", startConnector="x", endElement="f"): no endConnector'),
])
def test_a_connection_without_its_connectors_is_refused_naming_it(tmp_path, fmus, connection, said):
    ssd = unpacked(tmp_path, fmus)
    text = ssd.read_text()
    ssd.write_text(re.sub(r"<ssd:Connection .*?</ssd:Connection>", connection, text, count=1, flags=re.DOTALL))
    assert connection in ssd.read_text()
    done = run_cli(["run", str(ssd), "--out", str(tmp_path / "o")])
    assert done.returncode == 2 and "ScenarioWarning" not in done.stderr, done.stderr
    (line,) = error_lines(done.stderr)
    assert line.startswith(f"error: {ssd}: the system, ") and said in line, line


def test_a_warning_while_importing_an_ssd_is_one_warning_line(tmp_path: Path, s1_file: Path) -> None:
    """A connector unit that differs from its FMU variable's printed Python's raw warning (``.../ssp_import.py:720:
    ScenarioWarning: ...`` and the source line): importing ran before the command's warnings were one line each."""
    assert cli.main(["export-ssp", str(s1_file), "--out", str(tmp_path / "s1.ssp")]) == 0
    with zipfile.ZipFile(tmp_path / "s1.ssp") as z:
        z.extractall(tmp_path / "s1")
    ssd = tmp_path / "s1" / "SystemStructure.ssd"
    text = ssd.read_text()
    at = text.index('unit="m"', text.index('<ssd:Connector name="z" kind="output"'))
    ssd.write_text(text[:at] + 'unit="ft"' + text[at + len('unit="m"'):])
    done = run_cli(["validate", str(ssd)])
    assert done.returncode == 0, done.stderr
    said = [line for line in done.stderr.splitlines() if "connector 'z' is in ft" in line]
    assert said == [f"warning: {ssd}: component 'plant': connector 'z' is in ft but the FMU variable is in m "
                    "(no conversion is made)"], done.stderr
    assert "ScenarioWarning" not in done.stderr and "ssp_import.py" not in done.stderr

"""Exported SSPs of systems with the Reference-FMU Feedthrough: valid SSP 1.0, run by libcosim and by us.

Feedthrough (``tests/data/reference_fmus``, compiled by ``tests/c_fmus.py``) has an Enumeration
input and output of type ``Option`` (items ``Option 1`` = 1, ``Option 2`` = 2). Left unconnected,
they are left out of the SSD (they were written as ``<ssc:Enumeration/>`` without the ``name`` SSP
1.0 requires, and libcosim aborted on them: ``Don't know how to handle Enumeration type!``);
connected, they are ``<ssc:Enumeration name="Option"/>`` with ``Option`` defined in the SSD.

libcosim runs FMI 1.0 and 2.0 only: its system is VanDerPol (FMI 1.0), BouncingBall and
Feedthrough (FMI 2.0) into a Feedthrough (FMI 1.0), with no start value on the FMI 1.0 FMUs (libcosim
does not apply SSP parameter values to FMI 1.0 parameters, causality ``internal``). Its results must
equal our Jacobi run within ``ATOL = 1e-12``, as in ``test_interop_tools.py`` (libcosim counts
integer nanoseconds where we compute ``t0 + k h``; here no model depends on the time, and they are
equal). Our own run of the re-imported ``.ssp`` must write the same ``signals.csv``, byte for byte,
as the run of the TOML file.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from orchestration import load_scenario, run
from orchestration.ssp import NS, export_ssp
from orchestration.ssp_import import import_ssp

pytestmark = [pytest.mark.integration, pytest.mark.system_packages("libatomic1", "libtbb12", "gcc", "libc6-dev"),
              # the Feedthroughs have many inputs; those the systems leave unconnected are meant to be
              pytest.mark.filterwarnings("ignore:.*inputs left unconnected")]

RUNNERS = Path(__file__).resolve().parent / "interop_runners"
ATOL = 1e-12
H, STOP = 0.05, 2.0
OPTION = [("Option 1", "1"), ("Option 2", "2")]

CHAIN = """
name = "feedthrough_chain"
[simulation]
stop = {stop}
step = {step}
algorithm = "jacobi"
[components.vdp]
fmu = "{vdp1}"
[components.bb]
fmu = "{bb2}"
start_values = {{ e = 0.8 }}
[components.ft2]
fmu = "{ft2}"
[components.ft1]
fmu = "{ft1}"
[[connections]]
from = "vdp.x0"
to = "ft2.Float64_continuous_input"
[[connections]]
from = "ft2.Float64_continuous_output"
to = "ft1.Float64_continuous_input"
[[connections]]
from = "bb.h"
to = "ft2.Float64_discrete_input"
[[connections]]
from = "ft2.Float64_discrete_output"
to = "ft1.Float64_discrete_input"
[[connections]]
from = "ft2.Int32_output"
to = "ft1.Int32_input"
"""
# what libcosim's observer can record (Real and Integer) of the chain
CHAIN_SIGNALS = ["vdp.x0", "vdp.x1", "bb.h", "bb.v", "ft2.Float64_continuous_output", "ft2.Float64_discrete_output",
                 "ft2.Int32_output", "ft1.Float64_continuous_output", "ft1.Float64_discrete_output", "ft1.Int32_output"]

# a's Enumeration input set to 2, its output into b's Enumeration input
ENUM = """
name = "enumerations"
[simulation]
stop = 0.3
step = 0.1
algorithm = "jacobi"
[components.a]
fmu = "{a}"
start_values = {{ Enumeration_input = 2 }}
[components.b]
fmu = "{b}"
[[connections]]
from = "a.Enumeration_output"
to = "b.Enumeration_input"
[[connections]]
from = "a.Int32_output"
to = "b.Int32_input"
"""


def _schema():
    import fmpy
    from lxml import etree

    return etree.XMLSchema(etree.parse(str(Path(fmpy.__file__).parent / "ssp" / "schema" /
                                             "SystemStructureDescription.xsd")))


def _assert_valid(ssd: str) -> None:
    from lxml import etree

    schema = _schema()
    assert schema.validate(etree.fromstring(ssd.encode())), schema.error_log


def _q(prefix: str, tag: str) -> str:
    return f"{{{NS[prefix]}}}{tag}"


def _connectors(ssd: str) -> dict[str, dict[str, str]]:
    """Component -> connector name -> local name of its type element."""
    from xml.etree import ElementTree as ET

    return {c.get("name", ""): {k.get("name", ""): k[0].tag.split("}")[1] for k in c.iter(_q("ssd", "Connector"))}
            for c in ET.fromstring(ssd).iter(_q("ssd", "Component"))}


def _round_trip_is_byte_identical(toml: Path, ssp: Path, d: Path) -> None:
    """The run of the TOML file and the run of its re-imported export write the same signals.csv."""
    run(load_scenario(toml), d / "toml", raise_on_fault=True)
    run(import_ssp(ssp), d / "ssp", raise_on_fault=True)
    for name in ("signals.csv", "signals.units.json"):
        assert (d / "ssp" / name).read_bytes() == (d / "toml" / name).read_bytes(), name


@pytest.fixture(scope="module")
def chain(fmus, tmp_path_factory) -> SimpleNamespace:
    d = tmp_path_factory.mktemp("feedthrough_chain")
    toml = d / "chain.toml"
    toml.write_text(CHAIN.format(stop=STOP, step=H, vdp1=fmus["VanDerPol", "1"], bb2=fmus["BouncingBall", "2"],
                                 ft2=fmus["Feedthrough", "2"], ft1=fmus["Feedthrough", "1"]))
    sc = load_scenario(toml)
    return SimpleNamespace(dir=d, toml=toml, sc=sc, ssp=export_ssp(sc, d / "chain.ssp"))


@pytest.mark.parametrize("version", ["1", "2", "3"])
def test_unconnected_enumeration_ports_are_left_out_and_the_ssd_is_valid_ssp_1_0(fmus, tmp_path, version):
    toml = tmp_path / "one.toml"
    toml.write_text(f'[simulation]\nstop = 1.0\nstep = 0.1\n[components.vdp]\nfmu = "{fmus["VanDerPol", "2"]}"\n'
                    f'[components.ft]\nfmu = "{fmus["Feedthrough", version]}"\n'
                    '[[connections]]\nfrom = "vdp.x0"\nto = "ft.Float64_continuous_input"\n')
    out = export_ssp(load_scenario(toml), tmp_path / "one.ssp")
    _assert_valid(out.ssd)
    ft = _connectors(out.ssd)["ft"]
    assert "Enumeration_input" not in ft and "Enumeration_output" not in ft
    assert "Enumeration" not in ft.values()
    # the other inputs and outputs keep their connectors, connected or not
    assert ft["Float64_continuous_input"] == ft["Float64_continuous_output"] == "Real"
    assert ft["Int32_input"] == ft["Int32_output"] == "Integer" and ft["Boolean_output"] == "Boolean"
    assert "<ssd:Enumerations" not in out.ssd


def test_exported_ssp_runs_in_libcosim_like_our_jacobi_run(chain):
    out = chain.dir / "libcosim.csv"
    res = subprocess.run([sys.executable, str(RUNNERS / "run_libcosim.py"), str(chain.ssp.path), repr(H), repr(STOP),
                          str(out), *CHAIN_SIGNALS], capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    theirs = np.genfromtxt(out, delimiter=",", names=True, deletechars="")
    ours = run(chain.sc, raise_on_fault=True)
    assert len(theirs["time"]) == len(ours["vdp.x0"]) == round(STOP / H) + 1
    for name in CHAIN_SIGNALS:
        np.testing.assert_allclose(theirs[name], ours[name], rtol=0, atol=ATOL, err_msg=name)
    # the chain carries something: VanDerPol's state reaches the last Feedthrough a step later per hop
    assert np.ptp(ours["ft1.Float64_continuous_output"]) > 1.0
    np.testing.assert_array_equal(ours["ft1.Float64_continuous_output"][2:], ours["vdp.x0"][:-2])


def test_reimported_ssp_runs_byte_identical_to_the_toml_run(chain):
    _round_trip_is_byte_identical(chain.toml, chain.ssp.path, chain.dir / "runs")


@pytest.mark.parametrize("versions", ["22", "33", "13"])
def test_a_connected_enumeration_is_named_defined_valid_and_round_trips(fmus, tmp_path, versions):
    toml = tmp_path / "enum.toml"
    toml.write_text(ENUM.format(a=fmus["Feedthrough", versions[0]], b=fmus["Feedthrough", versions[1]]))
    out = export_ssp(load_scenario(toml), tmp_path / "enum.ssp")
    _assert_valid(out.ssd)
    conns = _connectors(out.ssd)
    assert conns["a"]["Enumeration_output"] == conns["b"]["Enumeration_input"] == "Enumeration"
    assert "Enumeration_input" not in conns["a"] and "Enumeration_output" not in conns["b"]  # unconnected
    from xml.etree import ElementTree as ET

    root = ET.fromstring(out.ssd)
    types = {k.get("name"): k.find(_q("ssc", "Enumeration")) for k in root.iter(_q("ssd", "Connector"))}
    assert types["Enumeration_output"].attrib == types["Enumeration_input"].attrib == {"name": "Option"}
    # one definition, from the FMUs' type definitions (the same in FMI 1.0, 2.0 and 3.0)
    enums = root.findall(f"{_q('ssd', 'Enumerations')}/{_q('ssc', 'Enumeration')}")
    assert [(e.get("name"), [(i.get("name"), i.get("value")) for i in e]) for e in enums] == [("Option", OPTION)]
    _round_trip_is_byte_identical(toml, out.path, tmp_path / "runs")
    # the connection carries the value: b's input starts at 1 (its FMU's start), its output is a's 2
    # from t0 on (the outputs are passed to the inputs after initialisation)
    back = run(import_ssp(out.path), raise_on_fault=True)
    np.testing.assert_array_equal(back["a.Enumeration_output"], [2, 2, 2, 2])
    np.testing.assert_array_equal(back["b.Enumeration_output"], [2, 2, 2, 2])

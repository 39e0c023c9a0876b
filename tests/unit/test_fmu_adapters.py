"""The FMU adapter classes, instantiated directly (no FMU build): ports, model description, errors.

The adapters imported from the source tree use the installed ``components`` (plain static imports);
inside a built FMU the same imports see the bundled copy (tests/integration/test_plant_fmu.py shows that).
"""

from __future__ import annotations

import math
import re
from pathlib import Path
from xml.etree.ElementTree import Element

import numpy as np
import pytest
from helpers import STATE, set_ports
from pythonfmu.enums import Fmi2Status

import components
from components.disturbance import ChannelSpec, DisturbanceGenerator
from components.integrators import PlantSimulator
from components.params import HydroParams, vehicle_params
from fmus import _ports, build
from fmus._ports import SlaveCallError
from fmus.disturbance import Disturbance
from fmus.plant import UUVPlant


def _get(slave: _ports.PortSlave, names: list[str]) -> np.ndarray:
    return np.array(slave.get_real([slave.port[n].value_reference for n in names]))


def _errors(slave: _ports.PortSlave) -> list[str]:
    return [m.msg for m in slave.log_queue if m.status >= Fmi2Status.error]


INPUTS = [f"omega[{i}]" for i in range(1, 5)] + [f"force[{i}]" for i in range(1, 4)] + \
         [f"torque[{i}]" for i in range(1, 4)]


def test_adapters_use_installed_components_from_source_tree() -> None:
    import fmus.plant

    assert fmus.plant.integrators is components.integrators
    assert fmus.plant.integrators.PlantSimulator is PlantSimulator


def test_plant_steps_like_the_simulator() -> None:
    """Non-default parameters in every group reach the simulator; outputs are the state after each step."""
    plant = UUVPlant(instance_name="unit")
    x0 = np.linspace(-0.3, 0.3, 12)
    set_ports(plant, m=1.3, hydro=True, max_step=2e-3, **{f"x0[{i + 1}]": v for i, v in enumerate(x0)},
         **{"current[1]": 0.1, "added_mass[3]": 1.2})
    plant.setup_experiment(0.0)
    plant.exit_initialization_mode()
    np.testing.assert_array_equal(_get(plant, STATE), x0)

    params = vehicle_params("table1", m=1.3)
    hydro = HydroParams(enabled=True, current=(0.1, 0.0, 0.0), added_mass=(0.6, 0.6, 1.2, 0.01, 0.01, 0.003))
    sim = PlantSimulator(params, hydro, x0=x0, max_step=2e-3)
    rng = np.random.default_rng(3)
    vrs = [plant.port[n].value_reference for n in INPUTS]
    for k in range(5):
        u = np.concatenate([rng.uniform(-16, 16, 4), rng.uniform(-0.3, 0.3, 3), rng.uniform(-0.03, 0.03, 3)])
        plant.set_real(vrs, list(u))
        assert plant.do_step(k * 0.01, 0.01)
        expected = sim.step(0.01, u[0:4], u[4:7], u[7:10])
        np.testing.assert_allclose(_get(plant, STATE), expected, rtol=0, atol=1e-12)
        # omega_applied: the commanded speeds clipped to ±omega_max = ±15 rad/s
        np.testing.assert_array_equal(_get(plant, [f"omega_applied[{i}]" for i in range(1, 5)]),
                                      np.clip(u[0:4], -15.0, 15.0))


def _yaw_rate_after(parameter_set: str, **explicit: float) -> tuple[float, UUVPlant]:
    """Yaw rate after 0.1 s with rotors 2, 4 faster than 1, 3 (pure yaw moment)."""
    plant = UUVPlant(instance_name="unit")
    set_ports(plant, parameter_set=parameter_set, **explicit)
    plant.exit_initialization_mode()
    plant.set_real([plant.port[n].value_reference for n in INPUTS[:4]], [4.0, 5.0, 4.0, 5.0])
    assert plant.do_step(0.0, 0.1)
    return float(_get(plant, ["r"])[0]), plant


def test_parameter_set_rule() -> None:
    """The set supplies the vehicle parameters the host did not set; explicit values override it."""
    r_table1, plant = _yaw_rate_after("table1")
    assert _get(plant, ["Km"])[0] == 8.6e-4
    r_literal, plant = _yaw_rate_after("paper_literal")
    assert _get(plant, ["Km"])[0] == 8.6e-2
    # nu1 = nu3, nu2 = nu4 and p = q = 0: r' = Km (-nu1 + nu2 - nu3 + nu4) / Jzz is constant, so r(t) is
    # exactly linear in Km (RK4 integrates a constant exactly)
    nu_sum = -16.0 + 25.0 - 16.0 + 25.0
    assert r_table1 == pytest.approx(8.6e-4 * nu_sum / 0.098 * 0.1, rel=1e-12)
    assert r_literal / r_table1 == pytest.approx(100.0, rel=1e-12)
    # an explicitly set Km wins over the set, even when it equals the table1 value
    r_explicit, plant = _yaw_rate_after("paper_literal", Km=8.6e-4)
    assert _get(plant, ["Km"])[0] == 8.6e-4
    assert r_explicit == pytest.approx(r_table1, rel=1e-12)


@pytest.mark.parametrize(
    ("name", "value"),
    [("m", -1.0), ("m", 0.0), ("V", -1e-4), ("omega_max", 0.0), ("Kf", math.nan), ("x0[4]", math.inf),
     ("max_step", 0.0), ("quadratic_damping[2]", -5.0)],
)
def test_bad_plant_parameter_fails_initialisation_naming_it(name: str, value: float) -> None:
    plant = UUVPlant(instance_name="unit")
    set_ports(plant, **{name: value})
    with pytest.raises(SlaveCallError):
        plant.exit_initialization_mode()
    errors = _errors(plant)
    assert len(errors) == 1
    assert f"'{name}'" in errors[0] or f"{name} " in errors[0], errors[0]
    assert repr(value) in errors[0], errors[0]
    # and the instance refuses to step afterwards, with a reason
    assert not plant.do_step(0.0, 0.01)
    assert "initialisation failed" in _errors(plant)[-1]


def test_unknown_parameter_set_suggests_the_nearest() -> None:
    plant = UUVPlant(instance_name="unit")
    set_ports(plant, parameter_set="tabel1")
    with pytest.raises(SlaveCallError, match="did you mean 'table1'"):
        plant.exit_initialization_mode()


def test_non_finite_input_refuses_the_step_and_keeps_the_state() -> None:
    plant = UUVPlant(instance_name="unit")
    set_ports(plant, **{"x0[3]": -2.0})
    plant.exit_initialization_mode()
    before = _get(plant, STATE)
    set_ports(plant, **{"omega[2]": math.nan})
    assert not plant.do_step(0.0, 0.01)
    assert any("omega[2] = nan" in e for e in _errors(plant)), _errors(plant)
    np.testing.assert_array_equal(_get(plant, STATE), before)
    set_ports(plant, **{"omega[2]": 0.0, "torque[3]": math.inf})
    assert not plant.do_step(0.0, 0.01)
    assert "torque[3] = inf" in _errors(plant)[-1]
    set_ports(plant, **{"torque[3]": 0.0})
    assert plant.do_step(0.0, 0.01)


def test_parameters_are_fixed_after_initialisation() -> None:
    plant = UUVPlant(instance_name="unit")
    plant.exit_initialization_mode()
    set_ports(plant, m=2.0, **{"omega[1]": 3.0})
    assert _get(plant, ["m", "omega[1]"]).tolist() == [1.12, 3.0]
    assert any("['m']" in m.msg and m.status == Fmi2Status.warning for m in plant.log_queue)


def test_wrong_type_of_value_reference_is_an_error() -> None:
    plant = UUVPlant(instance_name="unit")
    with pytest.raises(SlaveCallError, match="not a Real"):
        plant.get_real([plant.port["hydro"].value_reference])
    with pytest.raises(SlaveCallError, match="not a Boolean"):
        plant.get_boolean([plant.port["m"].value_reference])


def test_disturbance_matches_the_generator_at_the_end_of_each_step() -> None:
    dist = Disturbance(instance_name="unit")
    set_ports(dist, seed=5, noise_dt=0.02, force3_sine_amplitude=0.3, force3_sine_frequency=0.5,
         torque1_ramp_start=0.05, torque1_ramp_duration=0.1, torque1_ramp_peak=0.04,
         force1_step_time=0.07, force1_step_value=-1.0, force2_noise_sigma=0.2, force2_noise_tau=0.5)
    dist.setup_experiment(0.01)
    dist.exit_initialization_mode()
    generator = DisturbanceGenerator(
        {"force3": ChannelSpec(sine_amplitude=0.3, sine_frequency=0.5),
         "torque1": ChannelSpec(ramp_start=0.05, ramp_duration=0.1, ramp_peak=0.04),
         "force1": ChannelSpec(step_time=0.07, step_value=-1.0),
         "force2": ChannelSpec(noise_sigma=0.2, noise_tau=0.5)},
        seed=5, noise_dt=0.02)
    outputs = ["force[1]", "force[2]", "force[3]", "torque[1]", "torque[2]", "torque[3]"]
    np.testing.assert_array_equal(_get(dist, outputs), generator.evaluate(0.01))
    for k in range(1, 30):
        t = 0.01 * k
        assert dist.do_step(t, 0.01)
        np.testing.assert_array_equal(_get(dist, outputs), generator.evaluate(t + 0.01))


@pytest.mark.parametrize(
    ("name", "value"),
    [("force2_noise_tau", -1.0), ("torque3_ramp_duration", -0.5), ("torque1_sine_frequency", math.nan),
     ("noise_dt", 0.0)],
)
def test_bad_disturbance_parameter_names_the_fmi_variable(name: str, value: float) -> None:
    dist = Disturbance(instance_name="unit")
    set_ports(dist, **{name: value})
    with pytest.raises(SlaveCallError):
        dist.exit_initialization_mode()
    assert f"'{name}'" in _errors(dist)[0] and repr(value) in _errors(dist)[0], _errors(dist)


def test_negative_seed_is_rejected() -> None:
    dist = Disturbance(instance_name="unit")
    set_ports(dist, seed=-3)
    with pytest.raises(SlaveCallError, match="'seed' must be >= 0, got -3"):
        dist.exit_initialization_mode()


def _base_exponents(unit: str) -> dict[str, int]:
    """Independent reading of a unit string ('N.m.s2/rad2') into SI base exponents."""
    derived = {"N": {"kg": 1, "m": 1, "s": -2}}
    total: dict[str, int] = {}
    numerator, _, denominator = unit.partition("/")
    for part, sign in ((numerator, 1), (denominator, -1)):
        for factor in filter(None, part.split(".")):
            match = re.fullmatch(r"([a-zA-Z]+)(\d*)", factor)
            symbol, power = match.group(1), int(match.group(2) or 1)
            for base, exp in derived.get(symbol, {symbol: 1}).items():
                total[base] = total.get(base, 0) + sign * power * exp
    return {k: v for k, v in total.items() if v != 0}


@pytest.mark.parametrize("unit", sorted(set(_ports.UNITS) - {"1"}))
def test_unit_table_matches_the_unit_names(unit: str) -> None:
    if re.search(r"\d\.\d", unit):
        # a fractional power (fmus.sensors adds its random-walk densities, m/s0.5, when imported): FMI 2.0's
        # integer base-unit exponents cannot say it, so it is declared without a BaseUnit
        assert _ports.UNITS[unit] == {}
    else:
        assert _ports.UNITS[unit] == _base_exponents(unit)


@pytest.mark.parametrize("cls", [UUVPlant, Disturbance])
def test_model_description_has_units_descriptions_and_structure(cls: type[_ports.PortSlave]) -> None:
    slave = cls(instance_name="unit")
    root: Element = slave.to_xml()
    tags = [child.tag for child in root]
    # FMI 2.0 schema order
    assert tags.index("CoSimulation") < tags.index("UnitDefinitions") < tags.index("ModelVariables") \
        < tags.index("ModelStructure")
    defined = {u.get("name") for u in root.find("UnitDefinitions")}
    variables = list(root.find("ModelVariables"))
    assert len(variables) == len(slave.ports)
    outputs = []
    for index, sv in enumerate(variables, start=1):
        assert sv.get("description"), sv.get("name")
        real = sv.find("Real")
        if real is not None:
            assert real.get("unit") in defined, sv.get("name")
        if sv.get("causality") == "parameter":
            assert sv.get("variability") == "fixed"
        if sv.get("causality") == "output":
            outputs.append(str(index))
    structure = root.find("ModelStructure")
    assert [u.get("index") for u in structure.find("Outputs")] == outputs
    assert [u.get("index") for u in structure.find("InitialUnknowns")] == outputs
    assert all(u.get("dependencies") == "" for u in structure.find("Outputs"))  # no direct feedthrough
    names = [sv.get("name") for sv in variables]
    first = structure.find("InitialUnknowns")[0]
    depends_on = {names[int(i) - 1] for i in first.get("dependencies").split()}
    expected = {"x0[1]"} if cls is UUVPlant else \
        {f"force1_{f}" for f in ChannelSpec.__dataclass_fields__} | {"seed", "noise_dt"}
    assert depends_on == expected


def test_plant_exposes_every_vehicle_parameter_with_its_default() -> None:
    plant = UUVPlant(instance_name="unit")
    table1 = vehicle_params("table1")
    for name in table1.__dataclass_fields__:
        assert plant.value(name) == getattr(table1, name), name
    assert plant.value("parameter_set") == "table1"


def test_builder_bundles_the_adapter_and_the_components_it_uses_only() -> None:
    spec = build.REGISTRY["UUVPlant"]
    names = [arcname for arcname, _ in build.bundle_files(spec)]
    assert {"fmus/__init__.py", "fmus/_ports.py", "fmus/_pythonfmu_fixes.py", "fmus/plant.py",
            "components/__init__.py", "components/plant.py", "components/integrators.py",
            "components/params.py"} <= set(names)
    assert not {"fmus/disturbance.py", "fmus/build.py", "components/mpc.py", "components/observer.py",
                "components/closed_loop.py"} & set(names)
    assert build.source_digest(spec) == build.source_digest(spec)
    assert build.source_digest(spec) != build.source_digest(build.REGISTRY["Disturbance"])
    # requirements follow the imports: only the MPC needs osqp
    requirement_names = {name: {line.split(">")[0] for line in build.requirements(s).splitlines()[1:]}
                         for name, s in build.REGISTRY.items()}
    assert requirement_names["UUVPlant"] == {"numpy"}
    assert "osqp" in requirement_names["MPC"]
    assert all("osqp" not in names for fmu, names in requirement_names.items() if fmu != "MPC")


def _fake_repository(tmp_path: Path, monkeypatch: pytest.MonkeyPatch, adapter: str) -> build.FmuSpec:
    """A repository with fmus/adapter.py, components/{__init__,a,b}.py (a imports b); build.ROOT points at it."""
    for rel, text in {"fmus/__init__.py": "", "fmus/adapter.py": adapter, "components/__init__.py": "",
                      "components/a.py": "from .b import VALUE\nimport numpy\n", "components/b.py": "VALUE = 1\n",
                      "components/unused.py": "import osqp\n", "fmus/requirements.txt": "numpy>=1\nosqp>=1\n",
                      "data/table.txt": "1 2 3\n"}.items():
        (tmp_path / rel).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / rel).write_text(text)
    monkeypatch.setattr(build, "ROOT", tmp_path)
    monkeypatch.setattr(build, "REQUIREMENTS", tmp_path / "fmus" / "requirements.txt")
    return build.FmuSpec("Fake", "adapter", "uuvcosim_fake")


def test_bundle_follows_imports_transitively(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    spec = _fake_repository(tmp_path, monkeypatch, "from components import a\n")
    assert [n for n, _ in build.bundle_files(spec)] == [
        "components/__init__.py", "components/a.py", "components/b.py", "fmus/__init__.py", "fmus/adapter.py"]
    assert build.requirements(spec).splitlines()[1:] == ["numpy>=1"]


@pytest.mark.parametrize(("adapter", "message"), [
    ("import components.a\n", r"fmus/adapter.py:1: 'import components.a'"),
    ("from components.a import VALUE\n", r"fmus/adapter.py:1: 'from components.a import \.\.\.'"),
    ("from components import a\nimport yaml\n", r"imports \['yaml'\] have no line"),
    ("from components import nothere\n", r"no module components.nothere"),
])
def test_bundle_refuses_imports_it_cannot_honour(tmp_path: Path, monkeypatch: pytest.MonkeyPatch, adapter: str,
                                                 message: str) -> None:
    spec = _fake_repository(tmp_path, monkeypatch, adapter)
    with pytest.raises(build.BundleError, match=message):
        build.requirements(spec)


def test_extra_resources_are_made_by_their_build_step_and_in_the_digest(tmp_path: Path,
                                                                         monkeypatch: pytest.MonkeyPatch) -> None:
    def make(dest: Path) -> None:  # a build step, as compiling a library would be
        dest.write_text((build.ROOT / "data" / "table.txt").read_text().upper() + "made")

    spec = _fake_repository(tmp_path, monkeypatch, "from components import a\n")
    spec = build.FmuSpec("Fake", "adapter", "uuvcosim_fake", resources=(
        build.Resource("uuvcosim-bundle/components/table.bin", ("data/table.txt",), make),
        build.Resource("copied.txt", ("data/table.txt",))))
    staged = build._stage_resources(spec, tmp_path / "staging")
    assert (staged / "uuvcosim-bundle" / "components" / "table.bin").read_text() == "1 2 3\nmade"
    assert (staged / "copied.txt").read_text() == "1 2 3\n"
    assert (staged / "requirements.txt").read_text().splitlines()[1:] == ["numpy>=1"]
    before = build.source_digest(spec)
    (tmp_path / "data" / "table.txt").write_text("4 5 6\n")
    assert build.source_digest(spec) != before


def test_pythonfmu_compensations_are_gated_on_its_version(monkeypatch: pytest.MonkeyPatch) -> None:
    import sys

    import pythonfmu

    from fmus import _pythonfmu_fixes

    assert _pythonfmu_fixes.compensating("0.7.0") and _pythonfmu_fixes.compensating("0.6.9")
    assert not _pythonfmu_fixes.compensating("0.7.1") and not _pythonfmu_fixes.compensating("1.0.0rc1")
    namespace: dict = {}
    before = sys.getrefcount(namespace)
    _pythonfmu_fixes.entry_module_executed(namespace, namespace)  # a normal import: nothing
    assert sys.getrefcount(namespace) == before
    monkeypatch.setattr(pythonfmu, "__version__", "0.8.0")  # a fixed release: no compensation
    _pythonfmu_fixes.entry_module_executed(namespace, {})
    assert sys.getrefcount(namespace) == before


def test_initial_outputs_before_the_first_step_follow_the_declared_structure() -> None:
    """The one hook: preview in initialisation mode; after it, only outputs with direct feedthrough follow."""
    plant = UUVPlant(instance_name="unit")
    plant.setup_experiment(0.0)
    set_ports(plant, **{"x0[3]": -2.0, "omega[1]": 20.0})
    assert _get(plant, ["z", "omega_applied[1]"]).tolist() == [-2.0, 15.0]  # the preview, saturated
    plant.exit_initialization_mode()
    set_ports(plant, **{"omega[1]": 3.0})
    # no direct feedthrough (ModelStructure/Outputs): the point of exitInitializationMode is kept
    assert _get(plant, ["z", "omega_applied[1]"]).tolist() == [-2.0, 15.0]
    assert plant.do_step(0.0, 0.01)
    assert _get(plant, ["omega_applied[1]"]).tolist() == [3.0]


def test_builder_cli_rejects_unknown_names_with_a_suggestion(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exit_info:
        build.main(["UUVPlnt"])
    assert exit_info.value.code == 2
    assert "did you mean UUVPlant" in capsys.readouterr().err


def test_register_rejects_clashing_names() -> None:
    with pytest.raises(ValueError, match="clashes"):
        build.register(build.FmuSpec("UUVPlant", "plant", "uuvcosim_other"))
    with pytest.raises(ValueError, match="clashes"):
        build.register(build.FmuSpec("Other", "plant", "uuvcosim_plant"))


def test_entry_module_loads_the_bundle_under_aliases_and_compensates_findclass(tmp_path) -> None:
    """The generated entry module, run as pythonfmu 0.7 does: imported once, then re-executed per instance.

    Its first import must leave the module's globals alone; each re-execution with separate locals
    (what the C wrapper's findClass does before releasing one reference it never took) adds exactly one.
    """
    import importlib.util
    import shutil
    import sys

    spec = build.REGISTRY["UUVPlant"]
    bundle = tmp_path / build.BUNDLE
    for arcname, path in build.bundle_files(spec):
        (bundle / arcname).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(path, bundle / arcname)
    prefix = "_uuvcosim_unittest_0123456789"
    entry = tmp_path / "uuvcosim_unittest_entry.py"
    entry.write_text(build.entry_module(spec, prefix))
    try:
        module_spec = importlib.util.spec_from_file_location("uuvcosim_unittest_entry", entry)
        module = importlib.util.module_from_spec(module_spec)
        before_import = sys.getrefcount(module.__dict__)
        module_spec.loader.exec_module(module)
        cls = module.UUVPlant
        assert cls.__module__ == f"{prefix}_fmus.plant"
        assert sys.modules[f"{prefix}_components"] is not components
        assert Path(sys.modules[f"{prefix}_components.integrators"].__file__).is_relative_to(bundle)
        assert cls(instance_name="unit")._sim is None  # the bundled adapter works
        code = compile(entry.read_text(), str(entry), "exec")
        counts = [sys.getrefcount(module.__dict__)]
        for _ in range(3):
            exec(code, module.__dict__, {})  # findClass: globals = the module's, fresh locals
            counts.append(sys.getrefcount(module.__dict__))
        assert np.diff(counts).tolist() == [1, 1, 1]
        # the normal import took no extra reference (functions defined in it hold theirs)
        assert counts[0] - before_import == sum(
            1 for v in vars(module).values() if getattr(v, "__globals__", None) is module.__dict__)
        # the loaded packages are cached: re-execution binds the same class, no second copy
        local: dict = {}
        exec(code, module.__dict__, local)
        assert local["UUVPlant"] is cls
    finally:
        for name in [m for m in sys.modules if m.startswith(prefix)]:
            del sys.modules[name]

"""Broken copies of the Reference-FMU Feedthrough (FMI 2.0 and 3.0) that a probe found accepted or worded badly.

Each copy is the Feedthrough archive with its ``modelDescription.xml`` (or its binary) rewritten. A run refuses
what the FMI standard refuses in one line naming the FMU, the component and the variable (exit status 2, before
any FMU is instantiated); ``validate --strict`` fails on it; a malformed model description is described as such
(the element, the attribute, what was expected), never with Python's own words (``list index out of range``);
``inspect`` and ``validate`` word a file that is not an FMU the same. The unbroken FMUs pass every one of these.
"""

from __future__ import annotations

import re
import zipfile
from collections.abc import Callable
from pathlib import Path

import pytest
from helpers import error_lines, run_cli
from helpers import write_file as write

from orchestration.cli import main

pytestmark = [pytest.mark.integration, pytest.mark.system_packages("gcc", "libc6-dev")]

PYTHON_WORDS = ("list index out of range", "invalid literal", "base 10", "Traceback", "internal error", "KeyError",
                "NoneType", "object has no attribute", "File is not a zip file")


def rewrite(src: Path, dst: Path, md: Callable[[str], str] = lambda t: t,
            member: Callable[[str, bytes], bytes] = lambda n, d: d) -> Path:
    """A copy of the FMU ``src`` at ``dst`` with its model description passed through ``md`` and every other
    member's bytes through ``member``."""
    with zipfile.ZipFile(src) as z, zipfile.ZipFile(dst, "w") as out:
        for item in z.namelist():
            data = z.read(item)
            data = md(data.decode()).encode() if item == "modelDescription.xml" else member(item, data)
            out.writestr(item, data)
    return dst


def sub(pattern: str, repl: str) -> Callable[[str], str]:
    """``md`` that replaces ``pattern`` (a regular expression, which must match) once."""
    def edit(text: str) -> str:
        new, n = re.subn(pattern, repl, text, count=1)
        assert n == 1, pattern
        return new
    return edit


def scenario(tmp_path: Path, fmu: Path) -> Path:
    return write(tmp_path, f'[simulation]\nstop = 0.2\nstep = 0.1\n[components.a]\nfmu = "{fmu}"\n')


def refused_run(tmp_path: Path, fmu: Path) -> str:
    """The one error line of ``uuv-cosim run`` of ``fmu`` alone as component ``a``: exit 2, no results."""
    done = run_cli(["run", str(scenario(tmp_path, fmu)), "--out", str(tmp_path / "out")])
    assert done.returncode == 2, done.stderr
    (line,) = error_lines(done.stderr)
    assert not any(w in done.stderr for w in PYTHON_WORDS), done.stderr
    assert not (tmp_path / "out" / "signals.csv").exists()
    return line


def validate(path: Path, capsys: pytest.CaptureFixture[str], *args: str) -> tuple[int, str]:
    rc = main(["validate", str(path), *args])
    captured = capsys.readouterr()
    return rc, captured.out + captured.err


VERSIONS = ["2", "3"]


# --------------------------------------------------------------------------- 1. names declared twice

@pytest.mark.parametrize("version", VERSIONS)
def test_a_run_refuses_a_variable_name_declared_twice(fmus, tmp_path, version) -> None:
    fmu = rewrite(fmus[("Feedthrough", version)], tmp_path / "Dup.fmu",
                  md=sub(r'name="Float64_continuous_output"', 'name="Float64_continuous_input"'))
    line = refused_run(tmp_path, fmu)
    assert "algebraic loop" not in line
    assert line.startswith(f"error: {tmp_path / 's.toml'}, component 'a'")
    assert str(fmu) in line and "'Float64_continuous_input'" in line and "more than once" in line


# --------------------------------------------------------------------------- 2. validate --strict

def _garbage_binary(name: str, data: bytes) -> bytes:
    return b"this is not a shared library\n" if name.startswith("binaries/") and name.endswith(".so") else data


@pytest.mark.parametrize("version", VERSIONS)
def test_strict_validation_refuses_a_binary_that_is_not_a_shared_library(fmus, tmp_path, capsys, version) -> None:
    fmu = rewrite(fmus[("Feedthrough", version)], tmp_path / "Garbage.fmu", member=_garbage_binary)
    rc, out = validate(fmu, capsys, "--strict")
    assert rc == 2
    assert re.search(rf"error: {re.escape(str(fmu))}: cannot run here: binaries/[^ ]+/Feedthrough\.so "
                     r"cannot be loaded: not a shared library", out), out
    line = refused_run(tmp_path, fmu)  # and a run refuses it before loading it, with no temporary path
    assert "file too short" not in line and "/tmp/tmp" not in line and "component 'a'" in line


def test_strict_validation_refuses_a_value_reference_two_inputs_share(fmus, tmp_path, capsys) -> None:
    """FMI 2.0: variables of one base type sharing a valueReference are aliases, and at most one variable of an
    alias set may be an input or a parameter (the importer would set one value twice)."""
    fmu = rewrite(fmus[("Feedthrough", "2")], tmp_path / "VR2.fmu",
                  md=sub(r'name="Float64_discrete_input" valueReference="9"',
                         'name="Float64_discrete_input" valueReference="7"'))
    rc, out = validate(fmu, capsys, "--strict")
    assert rc == 2
    assert "valueReference 7" in out and "Float64_continuous_input" in out and "Float64_discrete_input" in out
    line = refused_run(tmp_path, fmu)
    assert "component 'a'" in line and "valueReference 7" in line


def test_an_fmi2_alias_of_an_input_and_an_output_is_accepted(fmus, tmp_path, capsys) -> None:
    """What FMI 2.0 allows: an output aliased with an input (same type and valueReference)."""
    fmu = rewrite(fmus[("Feedthrough", "2")], tmp_path / "Alias2.fmu",
                  md=sub(r'name="Float64_continuous_output" valueReference="8"',
                         'name="Float64_continuous_output" valueReference="7"'))
    _, out = validate(fmu, capsys, "--strict")
    assert "valueReference" not in out, out


def test_strict_validation_refuses_an_fmi3_value_reference_declared_twice(fmus, tmp_path, capsys) -> None:
    """FMI 3.0: a valueReference is unique among all variables (aliases are <Alias> elements)."""
    fmu = rewrite(fmus[("Feedthrough", "3")], tmp_path / "VR3.fmu",
                  md=sub(r'name="Float64_tunable_parameter" valueReference="6"',
                         'name="Float64_tunable_parameter" valueReference="5"'))
    rc, out = validate(fmu, capsys, "--strict")
    assert rc == 2
    assert "valueReference 5" in out and "Float64_tunable_parameter" in out
    line = refused_run(tmp_path, fmu)
    assert "component 'a'" in line and "valueReference 5" in line


def test_an_fmi3_alias_element_is_accepted(fmus, tmp_path, capsys) -> None:
    """FMI 3.0's own aliases (<Alias> elements, which fmpy lists with their variable's valueReference)."""
    fmu = rewrite(fmus[("Feedthrough", "3")], tmp_path / "Alias3.fmu",
                  md=sub(r'(<Float64 name="Float64_fixed_parameter" valueReference="5" [^/]*)/>',
                         r'\1><Alias name="p_alias"/></Float64>'))
    rc, out = validate(fmu, capsys, "--strict")
    assert rc == 0 and "valueReference" not in out, out


@pytest.mark.parametrize("version", VERSIONS)
def test_strict_validation_refuses_an_empty_variable_name(fmus, tmp_path, capsys, version) -> None:
    fmu = rewrite(fmus[("Feedthrough", version)], tmp_path / "Empty.fmu",
                  md=sub(r'name="Float64_discrete_output"', 'name=""'))
    rc, out = validate(fmu, capsys, "--strict")
    assert rc == 2
    assert "empty name" in out and "valueReference 10" in out
    line = refused_run(tmp_path, fmu)
    assert "component 'a'" in line and "empty name" in line


# --------------------------------------------------------------------------- 3. malformed model descriptions

MALFORMED = {
    "dependencies": (sub(r'<Unknown index="5" dependencies="4"', '<Unknown index="5" dependencies="999"'),
                     "<Unknown index=\"5\">: dependencies=\"999\" refers to variable 999, and the model description "
                     "declares"),
    "valueReference": (sub(r'valueReference="7"', 'valueReference="abc"'),
                       "valueReference=\"abc\" of variable 'Float64_continuous_input' (<ScalarVariable>) is not an "
                       "unsigned integer"),
    "fmi3 structure": (sub(r'name="Float64_continuous_output" valueReference="8"',
                           'name="Float64_continuous_output" valueReference="99"'),
                       "<Output valueReference=\"8\">: no variable has this valueReference"),
}


@pytest.mark.parametrize("case", sorted(MALFORMED))
def test_a_malformed_model_description_is_named_as_such(fmus, tmp_path, capsys, case) -> None:
    edit, said = MALFORMED[case]
    fmu = rewrite(fmus[("Feedthrough", "3" if case.startswith("fmi3") else "2")], tmp_path / "Bad.fmu", md=edit)
    for command in ("inspect", "validate"):
        rc = main([command, str(fmu)])
        err = capsys.readouterr().err
        assert rc == 2, (command, err)
        (line,) = error_lines(err)
        assert said in line, (command, line)
        assert line.startswith(f"error: {fmu}: invalid modelDescription.xml: ")
        assert not any(w in line for w in PYTHON_WORDS), line
    line = refused_run(tmp_path, fmu)
    assert said in line and "component 'a'" in line


def _not_fmus(tmp_path: Path, fmus) -> dict[str, Path]:
    src = fmus[("Feedthrough", "2")]
    other = tmp_path / "other.fmu"
    with zipfile.ZipFile(other, "w") as z:
        z.writestr("readme.txt", "no model description here")
    empty = tmp_path / "empty.fmu"
    empty.write_bytes(b"")
    cut = tmp_path / "cut.fmu"
    cut.write_bytes(src.read_bytes()[: src.stat().st_size // 2])
    return {"no model description": other, "empty": empty, "truncated": cut}


@pytest.mark.parametrize("case", ["no model description", "empty", "truncated"])
def test_inspect_and_validate_word_a_file_that_is_not_an_fmu_alike(fmus, tmp_path, capsys, case) -> None:
    path = _not_fmus(tmp_path, fmus)[case]
    said = {}
    for command in ("inspect", "validate"):
        assert main([command, str(path)]) == 2
        (said[command],) = error_lines(capsys.readouterr().err)
    assert said["inspect"] == said["validate"], said
    assert said["inspect"].startswith(f"error: {path}: not an FMU: ")
    assert not any(w in said["inspect"] for w in PYTHON_WORDS)


# --------------------------------------------------------------------------- the unbroken FMUs

@pytest.mark.parametrize("version", ["1", "2", "3"])
@pytest.mark.parametrize("model", ["Feedthrough", "BouncingBall", "Dahlquist", "VanDerPol", "Stair", "Resource"])
def test_the_reference_fmus_pass_the_same_checks(fmus, capsys, model, version) -> None:
    fmu = fmus[(model, version)]
    rc, out = validate(fmu, capsys, "--strict")
    assert rc == 0, out
    assert "error" not in out
    assert main(["inspect", str(fmu)]) == 0
    assert "cannot run here" not in capsys.readouterr().out


def test_an_unbroken_feedthrough_runs(fmus, tmp_path) -> None:
    done = run_cli(["run", str(scenario(tmp_path, fmus[("Feedthrough", "2")])), "--out", str(tmp_path / "out")])
    assert done.returncode == 0, done.stderr
    assert (tmp_path / "out" / "signals.csv").exists()

"""Parameter sweeps and Monte-Carlo studies of a scenario, run on Dask distributed.

A sweep file (TOML) names a base scenario and its variants, the parameters to vary and the metrics
to collect::

    [sweep]
    name = "mass_mismatch"
    scenario = "../s1_setpoint.toml"   # relative to this file
    variants = ["eso_mpc", "baseline"] # each run of the design is made with every variant
    method = "lhs"                     # random | lhs | sobol: how the random parameters are sampled
    samples = 16                       # number of samples of the random parameters
    seed = 7                           # seeds the design and every run's own seed
    run_seed_to = ["simulation.seed"]  # where each run's seed goes ("simulation.seed" or comp.param)
    metrics = ["rms_pos_last10"]       # default: every metric of the scenario
    stop = 20.0                        # optional overrides of the scenario's experiment
    step = 0.01

    [[parameters]]
    name = "plant.m"                   # "comp.variable", or simulation.step | stop | start | algorithm
    kind = "uniform"                   # grid | list | uniform | normal
    low = 0.9                          # uniform: [low, high]; normal: mean, std; grid: low, high, num; list: values
    high = 1.35

    [[parameters]]
    name = "inertia_scale"             # a factor applied to several targets
    kind = "normal"
    mean = 1.0
    std = 0.1
    targets = ["plant.Jxx", "plant.Jyy", "plant.Jzz"]
    nominal = [0.038, 0.046, 0.098]    # target value = sample * nominal

Every value is checked at load: lists are TOML arrays (``variants = "baseline"`` is refused, not split
into characters), ``seed`` an integer >= 0, ``samples`` and ``num`` integers >= 1, a design of at most
:data:`MAX_RUNS` runs, a ``name`` usable as a folder name; a ``simulation.*`` target other than
:data:`SIM_TARGETS` is refused (``simulation.seed`` receives each run's seed through ``run_seed_to``).
Before the output folder is written and any worker starts (:func:`check_runs`), every target is resolved
against the scenario's FMUs, named by its entry (``parameters[0].name``) when it does not resolve; every value
of a list is checked against its variable's type, by index (``parameters[0].values[1] = "x" is a string; the
Float64 variable takes a finite number``: String, Boolean and Enumeration parameters are swept like the others,
their values tabled as they are); and every run's time grid, step multiples and recorder memory, as ``run``
checks its own.

Grid and list parameters form a Cartesian product; the random parameters (uniform, normal) are
drawn ``samples`` times with ``scipy.stats.qmc`` (Latin hypercube, scrambled Sobol) or a seeded
``numpy`` generator, the same draws for every grid point. Every run is identified by a hash of its
scenario, variant, values and seed, so a second invocation skips the runs already recorded
(resume). Each finished run is appended at once to ``runs.jsonl`` in the output folder (nothing is
lost when the sweep dies); ``results.parquet`` and ``results.csv`` are rebuilt from it.
"""

from __future__ import annotations

import contextlib
import hashlib
import itertools
import json
import math
import os
import signal
import sys
import time
import tomllib
import traceback
import warnings
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .checks import is_positive_number
from .errors import ScenarioError, not_a_regular_file, suggest
from .signals import signal_name

__all__ = [
    "ParameterSpec",
    "RunSpec",
    "SweepSpec",
    "execute_run",
    "expand_runs",
    "load_sweep",
    "run_sweep",
]

KINDS = ("grid", "list", "uniform", "normal")
METHODS = ("random", "lhs", "sobol")
_SWEEP_KEYS = ("name", "scenario", "variants", "variant", "method", "samples", "seed", "run_seed_to",
               "metrics", "stop", "step", "algorithm", "description", "run_timeout")
_PARAM_KEYS = ("name", "kind", "low", "high", "num", "values", "mean", "std", "targets", "nominal")
SIM_TARGETS = ("simulation.start", "simulation.stop", "simulation.step", "simulation.algorithm")
"""The experiment settings a parameter may vary (any other ``simulation.*`` target is refused at load)."""
MAX_RUNS = 1_000_000
"""The largest design a sweep file may describe (variants x grid points x samples): larger ones are refused at
load, before the design is expanded (``num = 100000000`` would hang for minutes, then exhaust the memory)."""
MAX_WORKERS_PER_CPU = 8
"""The most worker processes of a local cluster per CPU of the machine (``--workers``); it starts no more than the
runs to do."""


def _is_number(value: Any) -> bool:
    """A finite real number (a bool is not one)."""
    return not isinstance(value, bool) and isinstance(value, int | float) and math.isfinite(value)


def _is_count(value: Any) -> bool:
    """An integer >= 1 (a bool or a float such as 2.0 is not one)."""
    return isinstance(value, int) and not isinstance(value, bool) and value >= 1


_EXPECTED = {"real": "a finite number (an integer or a float, not true or false)",
             "integer": "an integer (not a float, not true or false)", "boolean": "true or false",
             "string": "a string"}
"""What a start value of each kind of variable must be (as :func:`orchestration.system.build_system` converts it)."""


def _fits(kind: str, value: Any) -> bool:
    """Whether ``value`` may be swept into a variable of this kind: the rule of the scenario's start values
    (:func:`orchestration.system.value_fits`), a Real's finite."""
    from .system import value_fits

    return value_fits(kind, value) and (kind != "real" or math.isfinite(value))


def _toml_text(value: Any) -> str:
    """``value`` as it reads in a TOML file (``true``, ``"x"``, ``1.5``), for messages."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return json.dumps(value, ensure_ascii=False)
    if isinstance(value, list):
        return "[" + ", ".join(_toml_text(v) for v in value) + "]"
    return repr(value)


def _what(value: Any) -> str:
    """What ``value`` is, for messages: ``a string``, ``a boolean``, ``an integer``, ``a float`` ..."""
    if isinstance(value, bool):
        return "a boolean"
    if isinstance(value, int):
        return "an integer"
    if isinstance(value, float):
        return "a float" if math.isfinite(value) else "a number that is not finite"
    if isinstance(value, str):
        return "a string"
    if isinstance(value, list | dict):
        return "a list" if isinstance(value, list) else "a table"
    return f"a {type(value).__name__}"  # a TOML date or time


def _str_list(value: Any, what: str, file: str, variable: str, *, example: str) -> list[str]:
    """``value`` as a list of non-empty strings; a single string (split into characters before) is refused."""
    if isinstance(value, str):
        raise _fail(f"{what} must be a list of strings, got the string {value!r} (write {variable} = "
                    f"[{json.dumps(value)}])", file, variable)
    if not isinstance(value, list) or not all(isinstance(v, str) and v.strip() for v in value):
        raise _fail(f"{what} must be a list of non-empty strings (e.g. {variable} = {example}), got {value!r}",
                    file, variable)
    return list(value)


@dataclass(frozen=True)
class ParameterSpec:
    """One varied parameter: its distribution or values, and where its value goes.

    ``targets`` are ``comp.variable`` names (or one of :data:`SIM_TARGETS`: ``simulation.step``,
    ``simulation.stop``, ``simulation.start``, ``simulation.algorithm``); with ``nominal`` each
    target receives ``value * nominal[i]``, otherwise ``value`` itself.
    """

    name: str
    kind: str
    low: float | None = None
    high: float | None = None
    num: int | None = None
    values: tuple[Any, ...] = ()
    mean: float | None = None
    std: float | None = None
    targets: tuple[str, ...] = ()
    nominal: tuple[float, ...] = ()

    @property
    def is_random(self) -> bool:
        """Uniform and normal parameters are sampled; grid and list ones are enumerated."""
        return self.kind in ("uniform", "normal")

    def points(self) -> list[Any]:
        """The enumerated values of a grid or list parameter."""
        if self.kind == "list":
            return list(self.values)
        # grid: num equally spaced values in [low, high]
        assert self.low is not None and self.high is not None and self.num is not None  # checked at parse
        return np.linspace(self.low, self.high, self.num).tolist()

    def from_unit(self, u: float) -> float:
        """Map a uniform sample u in (0, 1) to this parameter's distribution."""
        if self.kind == "uniform":
            assert self.low is not None and self.high is not None  # checked at parse
            # x = low + u (high - low)
            return float(self.low + u * (self.high - self.low))
        from scipy.stats import norm

        assert self.mean is not None and self.std is not None  # checked at parse
        # x = mean + std Φ^-1(u)
        return float(self.mean + self.std * norm.ppf(u))

    def assignments(self, value: Any) -> dict[str, Any]:
        """Target name -> value for one sampled value."""
        targets = self.targets or (self.name,)
        if self.nominal:
            return {t: float(value) * n for t, n in zip(targets, self.nominal, strict=True)}
        return dict.fromkeys(targets, value)


@dataclass
class SweepSpec:
    """A parsed sweep file."""

    path: Path | None
    name: str
    scenario: Path
    variants: list[str | None]
    parameters: list[ParameterSpec]
    method: str = "lhs"
    samples: int = 1
    seed: int = 0
    run_seed_to: list[str] = field(default_factory=lambda: ["simulation.seed"])
    metrics: list[str] | None = None
    stop: float | None = None
    step: float | None = None
    algorithm: str | None = None
    run_timeout: float | None = None

    @property
    def file(self) -> str:
        return str(self.path) if self.path else "<sweep>"


@dataclass(frozen=True)
class RunSpec:
    """One co-simulation of a sweep: everything a worker needs, nothing it must look up."""

    run_id: str
    index: int
    scenario: str
    variant: str | None
    values: dict[str, Any]
    assignments: dict[str, Any]
    seed: int
    run_seed_to: tuple[str, ...]
    metrics: tuple[str, ...] | None
    stop: float | None
    step: float | None
    algorithm: str | None


def _fail(msg: str, file: str, variable: str | None = None, suggestions: Sequence[str] = ()) -> ScenarioError:
    return ScenarioError(msg, file=file, variable=variable, suggestions=suggestions)


def _check_keys(table: Mapping[str, Any], allowed: Sequence[str], where: str, file: str) -> None:
    for key in table:
        if key not in allowed:
            raise _fail(f"{where}: unknown key '{key}'", file, key, suggest(key, allowed))


def _parse_parameter(i: int, t: Mapping[str, Any], file: str) -> ParameterSpec:
    where = f"[[parameters]] #{i}"
    if not isinstance(t, Mapping):
        raise _fail(f"{where}: expected a table", file)
    _check_keys(t, _PARAM_KEYS, where, file)
    name = t.get("name")
    kind = t.get("kind")
    if not isinstance(name, str) or not name:
        raise _fail(f"{where}: 'name' (comp.variable or a label with 'targets') is required", file, "name")
    if kind not in KINDS:
        raise _fail(f"{where} '{name}': kind must be one of {', '.join(KINDS)}, got {kind!r}", file, "kind",
                    suggest(str(kind), KINDS))
    need = {"grid": ("low", "high", "num"), "list": ("values",), "uniform": ("low", "high"),
            "normal": ("mean", "std")}[kind]
    for key in need:
        if key not in t:
            raise _fail(f"{where} '{name}': kind '{kind}' needs '{key}'", file, key)
    for key in ("low", "high", "mean", "std"):
        v = t.get(key)
        if v is not None and not _is_number(v):
            raise _fail(f"{where} '{name}': '{key}' must be a finite number, got {v!r}", file, key)
    values = t.get("values", [])
    if not isinstance(values, list):
        raise _fail(f"{where} '{name}': 'values' must be a list (e.g. values = [1.0, 2.0]), got {values!r}", file,
                    "values")
    targets = _str_list(t["targets"], f"{where} '{name}': 'targets'", file, "targets",
                        example='["plant.Jxx", "plant.Jyy"]') if "targets" in t else []
    nominal = t.get("nominal", [])
    if not isinstance(nominal, list) or not all(_is_number(v) for v in nominal):
        raise _fail(f"{where} '{name}': 'nominal' must be a list of finite numbers, one per target, got {nominal!r}",
                    file, "nominal")
    if "num" in t and not _is_count(t["num"]):
        raise _fail(f"{where} '{name}': 'num' must be an integer >= 1, got {t['num']!r}", file, "num")
    if "num" in t and t["num"] > MAX_RUNS:
        raise _fail(f"{where} '{name}': 'num' = {t['num']} exceeds the largest design of {MAX_RUNS} runs", file,
                    "num")
    spec = ParameterSpec(
        name=name, kind=kind, low=t.get("low"), high=t.get("high"), num=t.get("num"),
        values=tuple(values), mean=t.get("mean"), std=t.get("std"),
        targets=tuple(targets), nominal=tuple(float(v) for v in nominal),
    )
    if kind in ("grid", "uniform") and not (spec.low is not None and spec.high is not None
                                            and spec.high >= spec.low):
        raise _fail(f"{where} '{name}': need finite low <= high, got [{spec.low}, {spec.high}]", file, "low")
    if kind == "grid" and not (isinstance(spec.num, int) and not isinstance(spec.num, bool) and spec.num >= 1):
        raise _fail(f"{where} '{name}': 'num' must be an integer >= 1, got {spec.num!r}", file, "num")
    if kind == "normal" and not (spec.std is not None and spec.std >= 0):
        raise _fail(f"{where} '{name}': 'std' must be finite and >= 0, got {spec.std!r}", file, "std")
    if kind == "list" and not spec.values:
        raise _fail(f"{where} '{name}': 'values' must not be empty", file, "values")
    if spec.nominal and len(spec.nominal) != len(spec.targets or (name,)):
        raise _fail(f"{where} '{name}': 'nominal' needs one value per target", file, "nominal")
    if spec.nominal and (k := next((k for k, v in enumerate(spec.values) if not _is_number(v)), None)) is not None:
        raise _fail(f"{where} '{name}': values[{k}] = {_toml_text(spec.values[k])} is {_what(spec.values[k])}; with "
                    "'nominal' each value is a factor: a finite number", file, "values")
    for target in spec.targets or (name,):
        if target.startswith("simulation."):
            _check_sim_target(spec, target, where, file)
        elif "." not in target:
            raise _fail(f"{where} '{name}': target '{target}' must be 'component.variable' or one of "
                        f"{', '.join(SIM_TARGETS)}", file, target, suggest(target, SIM_TARGETS))
    return spec


def _check_sim_target(spec: ParameterSpec, target: str, where: str, file: str) -> None:
    """A ``simulation.*`` target: one of :data:`SIM_TARGETS`, with values of its type.

    ``simulation.seed`` is refused (each run's seed goes there through ``run_seed_to``). Enumerated
    values are checked here; sampled ones, run by run, before any worker starts (:func:`check_runs`).
    """
    name = spec.name
    if target == "simulation.seed":
        raise _fail(f"{where} '{name}': 'simulation.seed' receives each run's own seed (run_seed_to), it cannot be "
                    f"a parameter; a parameter may vary {', '.join(SIM_TARGETS)}", file, target)
    if target not in SIM_TARGETS:
        raise _fail(f"{where} '{name}': target '{target}' is not an experiment setting a sweep can vary (expected "
                    f"one of {', '.join(SIM_TARGETS)})", file, target, suggest(target, SIM_TARGETS))
    if target == "simulation.algorithm":
        from .scenario import normalize_algorithm

        if spec.kind != "list" or spec.nominal:
            raise _fail(f"{where} '{name}': 'simulation.algorithm' takes kind = \"list\" of algorithm names "
                        "(no 'nominal')", file, target)
        for value in spec.values:
            normalize_algorithm(value, file)
        return
    if spec.kind == "list":
        for value in spec.values:
            if not _is_number(value):
                raise _fail(f"{where} '{name}': {target} values must be finite numbers (s), got {value!r}", file,
                            target)


def _sweep_target(sw: Mapping[str, Any], path: Path | None, file: str) -> tuple[Path, list[str | None], str]:
    """The ``[sweep]`` table's base scenario (resolved), its variants (None: the base) and the sweep's name."""
    base = path.parent if path else Path.cwd()
    scenario = (base / sw["scenario"]).resolve()
    if not scenario.is_file():
        if not (scenario.exists() or scenario.is_symlink()):
            raise _fail(f"[sweep]: scenario file not found: {scenario}", file, "scenario")
        why = not_a_regular_file(scenario, "scenario", a_kind="a scenario", folder="a sweep names its TOML file")
        raise _fail(f"[sweep]: scenario {scenario} {why}", file, "scenario")
    if "variants" in sw and "variant" in sw:
        raise _fail("[sweep]: give 'variants' (a list) or 'variant', not both", file, "variants")
    variants: list[str | None] = [None]
    if "variants" in sw:
        variants = list(_str_list(sw["variants"], "[sweep]: 'variants'", file, "variants",
                                  example='["eso_mpc", "baseline"]'))
        if not variants:
            raise _fail("[sweep]: 'variants' must name at least one variant (or leave it out: the base scenario)",
                        file, "variants")
        if len(set(variants)) != len(variants):
            raise _fail(f"[sweep]: 'variants' names a variant twice: {variants}", file, "variants")
    elif "variant" in sw:
        if not isinstance(sw["variant"], str) or not sw["variant"].strip():
            raise _fail(f"[sweep]: 'variant' must be the name of a variant, got {sw['variant']!r}", file, "variant")
        variants = [sw["variant"]]
    name = sw.get("name", path.stem if path else "sweep")
    if not isinstance(name, str) or not name.strip() or any(c in name for c in '/\\\0') or name in (".", ".."):
        raise _fail(f"[sweep]: 'name' must be a plain name (no '/', '\\'), it names the output folder "
                    f"results/sweeps/NAME; got {name!r}", file, "name")
    if len(name.encode()) > 100:
        raise _fail(f"[sweep]: 'name' must be at most 100 bytes long, got {len(name.encode())}", file, "name")
    return scenario, variants, name


def _check_design_size(params: Sequence[ParameterSpec], variants: Sequence[str | None], samples: int,
                       file: str) -> None:
    """Refuse a design of more than :data:`MAX_RUNS` runs, before anything is expanded."""
    size = design_size(params, len(variants), samples)
    if size > MAX_RUNS:
        raise _fail(f"the design has {size:.4g} runs ({len(variants)} variant(s) x "
                    + " x ".join([str(len(p.values) if p.kind == "list" else p.num) for p in params if not p.is_random]
                                 + ([f"{samples} samples"] if any(p.is_random for p in params) else []))
                    + f"); a sweep may have at most {MAX_RUNS} runs", file,
                    "samples" if any(p.is_random for p in params) and samples > MAX_RUNS else "parameters")


def parse_sweep(data: Mapping[str, Any], path: Path | None = None) -> SweepSpec:
    """Build a :class:`SweepSpec` from the TOML table of a sweep file (keys checked)."""
    file = str(path) if path else "<sweep>"
    _check_keys(data, ("sweep", "parameters"), "top level", file)
    sw = data.get("sweep")
    if not isinstance(sw, Mapping):
        raise _fail("a [sweep] table is required", file, "sweep")
    _check_keys(sw, _SWEEP_KEYS, "[sweep]", file)
    if "scenario" not in sw:
        raise _fail("[sweep]: 'scenario' (the base scenario file) is required", file, "scenario")
    if not isinstance(sw["scenario"], str) or not sw["scenario"].strip():
        raise _fail(f"[sweep]: 'scenario' must be the path of a scenario file, got {sw['scenario']!r}", file,
                    "scenario")
    scenario, variants, name = _sweep_target(sw, path, file)
    method = sw.get("method", "lhs")
    if method not in METHODS:
        raise _fail(f"[sweep]: method must be one of {', '.join(METHODS)}, got {method!r}", file, "method",
                    suggest(str(method), METHODS))
    samples = sw.get("samples", 1)
    if not _is_count(samples):
        raise _fail(f"[sweep]: 'samples' must be an integer >= 1, got {samples!r}", file, "samples")
    seed = sw.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise _fail(f"[sweep]: 'seed' must be an integer >= 0, got {seed!r}", file, "seed")
    run_seed_to = _str_list(sw.get("run_seed_to", ["simulation.seed"]), "[sweep]: 'run_seed_to'", file,
                            "run_seed_to", example='["simulation.seed"]')
    for target in run_seed_to:
        if target != "simulation.seed" and ("." not in target or target.startswith("simulation.")):
            raise _fail(f"[sweep]: 'run_seed_to' entry '{target}' must be 'simulation.seed' or "
                        "'component.variable'", file, target, suggest(target, ["simulation.seed"]))
    metrics = _str_list(sw["metrics"], "[sweep]: 'metrics'", file, "metrics",
                        example='["rms_position_error"]') if "metrics" in sw else None
    algorithm = sw.get("algorithm")
    if algorithm is not None:
        from .scenario import normalize_algorithm

        normalize_algorithm(algorithm, file)
    for key in ("description",):
        if key in sw and not isinstance(sw[key], str):
            raise _fail(f"[sweep]: '{key}' must be a string, got {sw[key]!r}", file, key)
    tables = data.get("parameters", [])
    if not isinstance(tables, list):
        raise _fail("[sweep]: parameters must be given as [[parameters]] tables (an array of tables)", file,
                    "parameters")
    params = [_parse_parameter(i + 1, t, file) for i, t in enumerate(tables)]
    names = [p.name for p in params]
    dup = {n for n in names if names.count(n) > 1}
    if dup:
        raise _fail(f"parameter(s) given twice: {', '.join(sorted(dup))}", file, sorted(dup)[0])
    run_timeout = sw.get("run_timeout")
    if run_timeout is not None and not is_positive_number(run_timeout):
        raise _fail(f"[sweep]: 'run_timeout' must be a positive number of seconds, got {run_timeout!r}", file,
                    "run_timeout")
    for key in ("stop", "step"):
        value = sw.get(key)
        if value is not None and not is_positive_number(value):
            raise _fail(f"[sweep]: '{key}' must be a finite number > 0, got {value!r}", file, key)
    _check_design_size(params, variants, samples, file)
    return SweepSpec(
        path=path, name=name, scenario=scenario, variants=variants,
        parameters=params, method=method, samples=samples, seed=seed, run_seed_to=run_seed_to, metrics=metrics,
        stop=sw.get("stop"), step=sw.get("step"), algorithm=algorithm,
        run_timeout=float(run_timeout) if run_timeout is not None else None,
    )


def design_size(params: Sequence[ParameterSpec], variants: int, samples: int) -> int:
    """Runs of a design: variants x the grid and list points x the samples (when a parameter is random)."""
    points = math.prod(len(p.values) if p.kind == "list" else (p.num or 1) for p in params if not p.is_random)
    return variants * points * (samples if any(p.is_random for p in params) else 1)


def load_sweep(path: str | Path) -> SweepSpec:
    """Read and check a sweep TOML file."""
    p = Path(path).expanduser().resolve()
    if not p.is_file():
        raise _fail(not_a_regular_file(p, "sweep", a_kind="a sweep", folder="give the sweep's TOML file"), str(p))
    from .scenario import loads_toml

    try:
        data = loads_toml(p.read_text(encoding="utf-8").removeprefix("\ufeff"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise _fail(f"not valid TOML: {exc}", str(p)) from exc
    return parse_sweep(data, p)


def _unit_samples(method: str, n: int, d: int, seed: int) -> np.ndarray:
    """(n, d) samples in the open unit cube by the design method."""
    if d == 0:
        return np.zeros((n, 0))
    if method == "random":
        return np.random.default_rng(seed).uniform(size=(n, d))
    from scipy.stats import qmc

    sampler = qmc.LatinHypercube(d=d, seed=seed) if method == "lhs" else qmc.Sobol(d=d, scramble=True, seed=seed)
    u = sampler.random(n)
    # keep Φ^-1 finite for normal parameters
    return np.clip(u, 1e-12, 1 - 1e-12)


def _run_id(scenario_sha: str, variant: str | None, values: Mapping[str, Any], seed: int,
            spec: SweepSpec) -> str:
    key = json.dumps({"scenario": scenario_sha, "variant": variant, "values": values, "seed": seed,
                      "stop": spec.stop, "step": spec.step, "algorithm": spec.algorithm,
                      "seed_to": spec.run_seed_to}, sort_keys=True, default=str)
    return hashlib.sha256(key.encode()).hexdigest()[:16]


def expand_runs(spec: SweepSpec) -> list[RunSpec]:
    """Every run of the sweep, in a deterministic order (variant, grid point, sample)."""
    grid = [p for p in spec.parameters if not p.is_random]
    rand = [p for p in spec.parameters if p.is_random]
    n_samples = spec.samples if rand else 1
    unit = _unit_samples(spec.method, n_samples, len(rand), spec.seed)
    seeds = np.random.SeedSequence(spec.seed).generate_state(n_samples * max(1, math.prod(len(p.points())
                                                                                          for p in grid)))
    scenario_sha = hashlib.sha256(spec.scenario.read_bytes()).hexdigest()
    runs: list[RunSpec] = []
    design = []
    for g_index, point in enumerate(itertools.product(*(p.points() for p in grid))):
        for s in range(n_samples):
            values: dict[str, Any] = {p.name: v for p, v in zip(grid, point, strict=True)}
            values.update({p.name: p.from_unit(unit[s, j]) for j, p in enumerate(rand)})
            # FMI Integer is int32: keep seeds in [0, 2^31)
            design.append((values, int(seeds[g_index * n_samples + s]) & 0x7FFFFFFF))
    for variant in spec.variants:
        for values, seed in design:
            assignments: dict[str, Any] = {}
            for p in spec.parameters:
                assignments.update(p.assignments(values[p.name]))
            runs.append(RunSpec(
                run_id=_run_id(scenario_sha, variant, values, seed, spec), index=len(runs),
                scenario=str(spec.scenario), variant=variant, values=values, assignments=assignments,
                seed=seed, run_seed_to=tuple(spec.run_seed_to),
                metrics=tuple(spec.metrics) if spec.metrics is not None else None,
                stop=spec.stop, step=spec.step, algorithm=spec.algorithm,
            ))
    return runs


def _load_run(run: RunSpec) -> Any:
    """The scenario of one run: the base file, its variant and the run's values and seed."""
    from .scenario import apply_overrides, load_scenario

    set_values = {k: v for k, v in run.assignments.items() if not k.startswith("simulation.")}
    seed = run.seed if "simulation.seed" in run.run_seed_to else None
    for target in run.run_seed_to:
        if target != "simulation.seed":
            set_values[target] = run.seed
    sim = _run_simulation(run)
    # the experiment's settings after the start values: start, stop and step checked together, once
    return apply_overrides(load_scenario(run.scenario, run.variant, set_values=set_values), in_place=True,
                           step=sim.get("step"), stop=sim.get("stop"), start=sim.get("start"),
                           algorithm=sim.get("algorithm"), seed=seed)


def _run_simulation(run: RunSpec) -> dict[str, Any]:
    """The experiment settings a run overrides: the sweep's ``stop``/``step``/``algorithm``, then its parameters'
    ``simulation.*`` values (:data:`SIM_TARGETS`), by setting name (``stop``)."""
    sim = {k: v for k, v in (("stop", run.stop), ("step", run.step), ("algorithm", run.algorithm)) if v is not None}
    sim.update({k.split(".", 1)[1]: v for k, v in run.assignments.items() if k.startswith("simulation.")})
    return sim


def _row_head(run: RunSpec) -> dict[str, Any]:
    return {"run_id": run.run_id, "index": run.index, "variant": run.variant or "", "seed": run.seed,
            **{f"param:{k}": v for k, v in run.values.items()}}


def _failed_row(run: RunSpec, error: str, wall_time: float = float("nan")) -> dict[str, Any]:
    return {**_row_head(run), "status": "failed", "error": error, "wall_time": wall_time}


def execute_run(run: RunSpec) -> dict[str, Any]:
    """Run one co-simulation in this process and return its result row; never raises.

    The row holds the run's identity, its parameter values and seed, one column per metric,
    ``status`` ('ok' or 'failed'), ``error`` (the message, empty when ok) and ``wall_time`` (s).
    """
    from .execution import run as run_scenario

    start = time.perf_counter()
    row: dict[str, Any] = _row_head(run)
    try:
        metrics = run_scenario(_load_run(run), raise_on_fault=True).metrics
        wanted = run.metrics if run.metrics is not None else tuple(metrics)
        missing = [m for m in wanted if m not in metrics]
        if missing:
            raise ScenarioError(f"sweep asks for unknown metric(s) {missing}", file=run.scenario,
                                variable=missing[0], suggestions=suggest(missing[0], metrics))
        row.update({f"metric:{m}": float(metrics[m]) for m in wanted})
        row.update(status="ok", error="")
    except Exception as exc:  # a failed run is a row with its error, never a lost sweep
        row.update(status="failed", error=f"{type(exc).__name__}: {exc}",
                   traceback="".join(traceback.format_exception(exc))[-4000:])
    row["wall_time"] = time.perf_counter() - start
    return row


def execute_run_process(run: RunSpec, timeout: float | None = None, tmp_root: str | None = None) -> dict[str, Any]:
    """Run one co-simulation in a process of its own (``python -m orchestration.sweep``); never raises.

    The row is :func:`execute_run`'s. The process gets a private temporary folder (its FMU
    extractions), removed afterwards whatever happened; it ends with the command line's exit policy
    (:func:`orchestration.process_exit.exit_process`), so a Dask worker never loads an FMU and never
    meets pythonfmu 0.7's teardown defect. A run that exceeds ``timeout`` (s, wall clock) is killed
    and is a failed row; so is a run whose process crashes (signal or exit status).
    """
    import os
    import shutil
    import subprocess
    import sys
    import tempfile

    from .process_exit import end_process_group
    from .program import BLAS_THREAD_VARIABLES

    start = time.perf_counter()
    root = tmp_root if tmp_root and Path(tmp_root).is_dir() else None
    tmp = Path(tempfile.mkdtemp(prefix=f"run-{run.run_id}-", dir=root))
    try:
        spec_file, row_file, log_file = tmp / "run.json", tmp / "row.json", tmp / "run.log"
        spec_file.write_text(json.dumps(asdict(run), default=str), encoding="utf-8")
        env = dict(os.environ, TMPDIR=str(tmp))
        # one BLAS thread per run (unless the user chose): the workers already fill the cores, and OpenBLAS's
        # own threads spin on the MPC's small products (+25 % CPU per S1 run, issue 13)
        if not any(var in env for var in BLAS_THREAD_VARIABLES):
            env.update(dict.fromkeys(BLAS_THREAD_VARIABLES, "1"))
        with log_file.open("wb") as log:
            proc = subprocess.Popen([sys.executable, "-m", "orchestration.sweep", "--run", str(spec_file),
                                     str(row_file)], env=env, stdin=subprocess.DEVNULL, stdout=log, stderr=log,
                                    start_new_session=True)
            try:
                code = proc.wait(timeout=timeout)
                end_process_group(proc.pid)  # what its FMUs started and left running (the group's pid stays theirs)
            except BaseException as exc:  # the time limit, or the worker itself is being stopped
                end_process_group(proc.pid)
                proc.wait()
                if not isinstance(exc, subprocess.TimeoutExpired):
                    raise
                return _failed_row(run, f"RunTimeout: the run exceeded its time limit of {timeout:g} s "
                                        "and was killed", time.perf_counter() - start)
        if row_file.is_file():
            return json.loads(row_file.read_text(encoding="utf-8"))
        tail = log_file.read_text(encoding="utf-8", errors="replace").strip().splitlines()[-5:]
        how = f"was killed by signal {-code} ({signal_name(-code)})" if code < 0 else f"ended with exit status {code}"
        return _failed_row(run, f"RunCrashed: the run's process {how} before reporting"
                                + (": " + " | ".join(tail) if tail else ""), time.perf_counter() - start)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def _child_main(spec_file: str, row_file: str) -> None:
    """Entry of a run's own process: run the spec, write the row, end with the CLI's exit policy."""
    import signal

    from .isolation_worker import _die_with_parent
    from .process_exit import exit_process

    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the sweep decides what an interrupt means
    _die_with_parent()
    data = json.loads(Path(spec_file).read_text(encoding="utf-8"))
    data["run_seed_to"] = tuple(data["run_seed_to"])
    data["metrics"] = tuple(data["metrics"]) if data["metrics"] is not None else None
    row = execute_run(RunSpec(**data))
    part = Path(row_file + ".part")
    part.write_text(json.dumps(row, default=float), encoding="utf-8")
    part.replace(row_file)
    exit_process(0)


@dataclass
class _Variant:
    """What :func:`check_runs` resolves once per variant, to check each of its runs without building a system."""

    interfaces: dict[str, Any]
    base: Any
    """The variant's experiment before any sweep override (its :class:`~orchestration.scenario.SimulationSpec`)."""
    recorded: int
    """Signals a run records (what its recorder keeps in memory, as :func:`execute_run` runs it)."""
    multiples: tuple[tuple[str, int], ...]
    """(component, step_multiple) of the components whose FMU cannot change its communication step."""
    refs: dict[str, list[Any]] = field(default_factory=dict)
    grids: set[tuple[Any, ...]] = field(default_factory=set)


def check_runs(spec: SweepSpec, runs: Sequence[RunSpec]) -> None:
    """Check, before any worker starts, what every run would check: variants, parameter names and values.

    For each variant, every parameter's targets (and ``run_seed_to``'s) are resolved against its
    scenario and FMUs, naming the sweep file's entry (``parameters[0].name``), and every value of a
    list parameter is checked against its variable's type (:func:`_check_names_and_types`); then
    the variant's first run is loaded and resolved against the FMUs' model descriptions (names,
    types, ranges of the start values); the metrics asked for must exist. Then every run's values
    are checked against the ``min``/``max`` its FMU declares and its FMI integer type's range
    (:func:`_check_run_values`, no system built per run), so an out-of-range sample anywhere in
    the design refuses the sweep, whatever the sampling order; and every run's time grid, the
    memory its recorder needs (:func:`orchestration.checks.check_memory`, as ``run`` refuses
    ``--step 1e-12``) and its components' step multiples (:func:`_check_run_grid`). A value at an
    inclusive bound (``m = 0`` where ``min = 0``) passes: only the FMU refuses it, at
    initialisation, and that run is a failed row with the FMU's own message.

    Raises
    ------
    ScenarioError
        Naming the sweep file and the first bad variant, parameter, value (with its run) or metric.
    """
    from .checks import available_memory

    variants: dict[str | None, _Variant] = {}
    memory = available_memory()
    for run in runs:
        if run.variant not in variants:
            variants[run.variant] = _check_variant(spec, run)
        _check_run_grid(spec, run, variants[run.variant], memory)
        _check_run_values(spec, run, variants[run.variant])


def _check_variant(spec: SweepSpec, run: RunSpec) -> _Variant:
    """The checks of a variant, made with its first run ``run``; returns what its other runs are checked with."""
    from .scenario import load_scenario
    from .system import build_system

    try:
        scenario = load_scenario(run.scenario, run.variant)
    except ScenarioError as exc:
        raise ScenarioError(f"{_run_where(run)}: {exc}", file=spec.file) from exc
    _check_names_and_types(spec, scenario)
    try:
        sc = _load_run(run)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            system = build_system(sc)
    except ScenarioError as exc:
        raise ScenarioError(f"{_run_where(run)} with the sweep's values: {exc}", file=spec.file) from exc
    if run.metrics is not None:
        names = [m.name for m, _ in system.metrics]
        for m in run.metrics:
            if m not in names:
                raise _fail(f"[sweep]: metric '{m}' is not a metric of the scenario", spec.file, m, suggest(m, names))
    multiples = tuple((n, inst.step_multiple) for n, inst in system.instances.items()
                      if inst.step_multiple > 1 and not inst.interface.can_handle_variable_step)
    return _Variant({n: inst.interface for n, inst in system.instances.items()}, scenario.simulation,
                    len(system.recorded), multiples)


def _check_names_and_types(spec: SweepSpec, scenario: Any) -> None:
    """Every ``component.variable`` target of the sweep resolved against ``scenario`` (a variant's) and its FMUs,
    and every value of a list parameter checked against its variables' types (:func:`_check_values_fit`).

    A name that does not resolve is named by its entry in the sweep file (``parameters[0].name``,
    ``parameters[1].targets[2]``, ``sweep.run_seed_to[0]``), with the nearest valid names: it was
    reported as a ``--set`` no one had given.
    """
    from .interface import load_interface
    from .names import resolve_names, split_name

    loaded: dict[str, Any] = {}

    def refs_of(target: str, where: str) -> list[Any] | None:
        try:
            comp, _ = split_name(target, scenario.components, spec.file, where)
        except ScenarioError as exc:
            names = ", ".join(scenario.components) or "none"
            raise ScenarioError(f"{exc.detail} (the scenario's components: {names})", file=spec.file,
                                component=exc.component, variable=exc.variable,
                                suggestions=exc.suggestions) from exc
        if comp not in loaded:
            try:
                loaded[comp] = load_interface(scenario.components[comp].fmu)
            except ScenarioError:
                return None  # an FMU that cannot be read: building the first run says so, naming the component
        return resolve_names(target, {comp: loaded[comp]}, file=spec.file, where=where)

    for i, p in enumerate(spec.parameters):
        for j, target in enumerate(p.targets or (p.name,)):
            if not target.startswith("simulation."):
                refs = refs_of(target, f"parameters[{i}].targets[{j}]" if p.targets else f"parameters[{i}].name")
                if refs is not None:
                    _check_values_fit(spec, i, p, target, refs, loaded[refs[0].component])
    for j, target in enumerate(spec.run_seed_to):
        if target != "simulation.seed":
            refs_of(target, f"sweep.run_seed_to[{j}]")


def _check_values_fit(spec: SweepSpec, i: int, p: ParameterSpec, target: str, refs: Sequence[Any], itf: Any) -> None:
    """The values parameter ``i`` gives ``target``, its variables ``refs`` (of the FMU ``itf``), are of their types.

    A list's values one by one, by index (Real: numbers, not booleans; Integer and Enumeration:
    integers within the FMI type's range; Boolean: booleans; String: strings; a list value, one
    element per variable of a vector target); a grid, a random parameter or a parameter with
    ``nominal`` gives real numbers, which only Real variables take.
    """
    from .checks import check_integer_value

    for ref in refs:
        v = ref.variable
        if v.kind not in _EXPECTED:
            raise ScenarioError(f"parameters[{i}].name '{p.name}': variables of type {v.type} cannot be given start "
                                "values", file=spec.file, component=ref.component, variable=v.name)
        if (p.kind != "list" or p.nominal) and v.kind != "real":
            how = "kind 'list' with 'nominal'" if p.kind == "list" else f"kind '{p.kind}'"
            raise ScenarioError(f"parameters[{i}] '{p.name}' ({how}) gives real numbers, and the {v.type} variable "
                                f"takes {_EXPECTED[v.kind]}" + (": give its values as a list" if p.kind != "list"
                                                                else ""), file=spec.file, component=ref.component,
                                variable=v.name)
    if p.kind != "list" or p.nominal:
        return
    for k, value in enumerate(p.values):
        where = f"parameters[{i}].values[{k}]"
        if isinstance(value, list) and len(value) != len(refs):
            raise ScenarioError(f"{where} = {_toml_text(value)} has {len(value)} elements, '{target}' names "
                                f"{len(refs)} variable{'s' if len(refs) > 1 else ''}", file=spec.file,
                                component=refs[0].component, variable=refs[0].variable.name)
        for ref, elem in zip(refs, value if isinstance(value, list) else [value] * len(refs), strict=True):
            v = ref.variable
            if not _fits(v.kind, elem):
                raise ScenarioError(f"{where} = {_toml_text(elem)} is {_what(elem)}; the {v.type} variable takes "
                                    f"{_EXPECTED[v.kind]}", file=spec.file, component=ref.component, variable=v.name)
            if v.kind == "integer":
                check_integer_value(v, elem, file=spec.file, component=ref.component, fmi_version=itf.fmi_version,
                                    what=f"{where} =")


def _run_where(run: RunSpec) -> str:
    """``run 3 (variant 'heavy')``: a run named for messages."""
    return f"run {run.index} (" + (f"variant '{run.variant}'" if run.variant else "the base scenario") + ")"


def _check_run_grid(spec: SweepSpec, run: RunSpec, variant: _Variant, memory: int | None) -> None:
    """Refuse a run whose experiment is not one ``run`` would start: its ``simulation.*`` values with the
    variant's (start, stop, step) must make a valid time grid (:func:`~orchestration.scenario.step_count`), of a
    number of base steps each component's step multiple divides (for an FMU that cannot change its communication
    step), whose recorder fits in the ``memory`` available (:func:`~orchestration.checks.check_memory`, which each
    run applies; a sampled step or stop anywhere in the design is refused up front). Each distinct experiment is
    checked once."""
    from .checks import check_memory
    from .scenario import normalize_algorithm, step_count

    base = variant.base
    sim = {"start": base.start, "stop": base.stop, "step": base.step, **_run_simulation(run)}
    key = tuple(sim.items())
    if key in variant.grids:
        return
    try:
        if not all(_is_number(sim[k]) for k in ("start", "stop", "step")):
            bad = next(k for k in ("start", "stop", "step") if not _is_number(sim[k]))
            raise ScenarioError(f"simulation.{bad} must be a finite number (s), got {sim[bad]!r}",
                                variable=f"simulation.{bad}")
        n_steps = step_count(sim["start"], sim["stop"], sim["step"], spec.file)
        if "algorithm" in sim:
            normalize_algorithm(sim["algorithm"], spec.file)
        for comp, multiple in variant.multiples:
            if n_steps % multiple:
                raise ScenarioError(
                    f"the run has {n_steps} base steps, not a multiple of step_multiple = {multiple}, and the FMU "
                    "cannot change its communication step (canHandleVariableCommunicationStepSize=false); choose a "
                    f"stop time that is a multiple of {multiple * sim['step']:g} s", component=comp,
                    variable="step_multiple")
        check_memory(n_steps, variant.recorded, file=spec.file, available=memory)
    except ScenarioError as exc:
        raise ScenarioError(f"{_run_where(run)} with {', '.join(f'simulation.{k} = {v!r}' for k, v in sim.items())}"
                            f": {exc.detail}", file=spec.file, component=exc.component, variable=exc.variable) from exc
    variant.grids.add(key)


def _check_run_values(spec: SweepSpec, run: RunSpec, variant: _Variant) -> None:
    """Refuse a run whose start values lie outside their FMU's declared bounds or FMI integer range.

    ``variant`` holds the components' interfaces of the run's variant (resolved once per variant
    by :func:`check_runs`); the declared bounds are read once per FMU file, each target's names
    resolved once per variant.
    """
    from .checks import check_start_value, declared_bounds
    from .names import resolve_names

    interfaces = variant.interfaces
    targets = {k: v for k, v in run.assignments.items() if not k.startswith("simulation.")}
    targets.update({t: run.seed for t in run.run_seed_to if t != "simulation.seed"})
    for target, value in targets.items():
        refs = variant.refs.get(target)
        if refs is None:
            refs = variant.refs[target] = resolve_names(target, interfaces, file=spec.file, where="parameters")
        values = value if isinstance(value, list) else [value] * len(refs)
        for ref, val in zip(refs, values, strict=False):  # a length mismatch was refused with the first run
            itf = interfaces[ref.component]
            try:
                check_start_value(ref.variable, val, declared_bounds(itf), fmi_version=itf.fmi_version,
                                  file=spec.file, component=ref.component)
            except ScenarioError as exc:
                raise ScenarioError(f"{_run_where(run)}: {exc.detail}", file=spec.file, component=exc.component,
                                    variable=exc.variable) from exc


def _read_journal(path: Path) -> dict[str, dict[str, Any]]:
    """The journal's rows by run id; a line cut by a crash, or one that is no row (no table with a ``run_id``),
    is left out: that run is simply done again."""
    rows: dict[str, dict[str, Any]] = {}
    if path.is_file():
        for line in path.read_text(encoding="utf-8", errors="replace").splitlines():
            if line.strip():
                try:
                    row = json.loads(line)
                except json.JSONDecodeError:
                    continue
                if isinstance(row, dict) and isinstance(row.get("run_id"), str):
                    rows[row["run_id"]] = row
    return rows


def _family(value: Any) -> str | None:
    """The kind of a table cell's value: ``number``, ``bool``, ``str``, ``list``, ...; None for a missing one."""
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return None
    if isinstance(value, bool):
        return "bool"
    if isinstance(value, int | float | np.integer | np.floating):
        return "number"
    if isinstance(value, list | tuple):
        families = {_family(v) for v in value} - {None}
        return "list" if families <= {"number"} or families in ({"bool"}, {"str"}) else "mixed list"
    return type(value).__name__


def _cell_text(value: Any) -> Any:
    """A cell of a column of mixed kinds as text: a string as it is, anything else as JSON (``true``, ``1.5``,
    ``[1, "x"]``); a missing value stays missing."""
    if _family(value) is None:
        return None
    return value if isinstance(value, str) else json.dumps(value, default=str)


def _table(rows: Sequence[Mapping[str, Any]]) -> Any:
    """The runs' rows as a DataFrame sorted by index, every column of one kind: a column whose values are of
    several kinds (1.0, "x" and true from an old journal; a list next to a number) is written as text, which
    the Parquet writer takes (it refused the whole table: ``ArrowInvalid``)."""
    import pandas as pd

    frame = pd.DataFrame(list(rows))
    if "index" in frame:
        frame = frame.sort_values("index", kind="stable")
    frame = frame.reset_index(drop=True)
    for col in frame.columns:
        if frame[col].dtype == object:
            families = {_family(v) for v in frame[col]} - {None}
            if len(families) > 1 or "mixed list" in families:
                frame[col] = frame[col].map(_cell_text)
    return frame


def write_tables(rows: Sequence[Mapping[str, Any]], out_dir: Path) -> Any:
    """Write results.parquet and results.csv (one row per run, sorted by index); returns the DataFrame.

    Whatever the rows hold, both tables are written: a column of mixed kinds is text (:func:`_table`),
    and should the Parquet writer still refuse a column, every column of Python objects is.
    """
    import pyarrow as pa

    frame = _table(rows)
    frame.to_csv(out_dir / "results.csv", index=False)
    try:
        frame.to_parquet(out_dir / "results.parquet", index=False)
    except (pa.ArrowException, ValueError, TypeError):
        for col in frame.columns:
            if frame[col].dtype == object:
                frame[col] = frame[col].map(_cell_text)
        frame.to_parquet(out_dir / "results.parquet", index=False)
    return frame


class SweepInterrupted(KeyboardInterrupt):
    """The sweep was stopped (SIGINT/SIGTERM/SIGHUP); the journal holds every run finished before."""

    def __init__(self, done: int, total: int, out_dir: Path) -> None:
        self.done, self.total, self.out_dir = done, total, out_dir
        journal = out_dir / "runs.jsonl"
        where = f" in {journal}" if journal.is_file() else ""  # none yet: no journal file to point at
        super().__init__(f"sweep interrupted: {done} of {total} runs recorded{where}; the same command resumes it")


def run_sweep(
    spec: SweepSpec,
    out_dir: str | Path,
    *,
    scheduler: str | None = None,
    workers: int = 2,
    retry_failed: bool = False,
    progress: bool = True,
    executor: Callable[..., dict[str, Any]] | None = None,
    run_timeout: float | None = None,
) -> Any:
    """Run every missing run of the sweep on Dask and return the results table (a pandas DataFrame).

    Before any worker starts, every variant and parameter is checked (:func:`check_runs`). Each run
    is made in a process of its own (:func:`execute_run_process`) with the time limit
    ``run_timeout`` (s; default the sweep file's ``run_timeout``, else none): a run that hangs or
    crashes is a failed row with its reason, and the sweep goes on. Each finished run is appended
    at once to the journal. On SIGINT (or SIGTERM, see :mod:`orchestration.signals`) the runs in
    flight are stopped, the cluster is closed, the tables are written from the journal and
    :class:`SweepInterrupted` is raised; the same call later resumes. The sweep's own SIGINT handler
    is in place meanwhile (:class:`_Interrupts`), whatever the process inherited.

    Parameters
    ----------
    spec : SweepSpec
    out_dir : path
        Output folder: runs.jsonl (journal), results.parquet, results.csv, summary.png, sweep.json.
        Locked for the sweep (:func:`orchestration.outdir.claim`, ``resume=True``).
    scheduler : str, optional
        Address of an existing Dask scheduler; without it a local cluster of ``workers`` worker
        processes (one thread each) is started and closed.
    workers : int
        Worker processes of the local cluster.
    retry_failed : bool
        Also run again the runs recorded as failed.
    executor : callable, optional
        ``(run, timeout, tmp_root) -> row`` run on the workers (default :func:`execute_run_process`).
    run_timeout : float, optional
        Wall-clock limit of one run, s.
    """
    with _Interrupts() as stop:
        return _run_sweep(spec, out_dir, stop, scheduler=scheduler, workers=workers, retry_failed=retry_failed,
                          progress=progress, executor=executor, run_timeout=run_timeout)


def _run_sweep(spec: SweepSpec, out_dir: str | Path, stop: _Interrupts, *, scheduler: str | None, workers: int,
               retry_failed: bool, progress: bool, executor: Callable[..., dict[str, Any]] | None,
               run_timeout: float | None) -> Any:
    """:func:`run_sweep` with its interrupt handler in place."""
    import shutil
    import tempfile

    from .outdir import claim

    if scheduler is None and (isinstance(workers, bool) or not isinstance(workers, int) or workers < 1):
        # a local cluster of no worker never runs anything: the sweep waited forever
        raise ScenarioError(f"--workers must be an integer >= 1, got {workers!r}", file=spec.file, variable="--workers")
    cpus = os.cpu_count() or 1
    if scheduler is None and workers > MAX_WORKERS_PER_CPU * cpus:  # (100000 started processes until killed)
        raise ScenarioError(f"--workers must be at most {MAX_WORKERS_PER_CPU * cpus} on this machine "
                            f"({MAX_WORKERS_PER_CPU} per CPU, {cpus} CPUs), got {workers}", file=spec.file,
                            variable="--workers")
    if scheduler is not None:
        _check_scheduler_address(scheduler, spec.file)
    runs = expand_runs(spec)
    check_runs(spec, runs)
    limit = run_timeout if run_timeout is not None else spec.run_timeout
    # from here on an interrupt is a request, honoured where the journal and the cluster stay whole
    stop.deferred = True
    with claim(out_dir, resume=True) as folder:
        out = folder.path
        journal = out / "runs.jsonl"
        done = _read_journal(journal)
        keep = {rid: r for rid, r in done.items() if r.get("status") == "ok" or not retry_failed}
        todo = [r for r in runs if r.run_id not in keep]
        (out / "sweep.json").write_text(json.dumps({
            "sweep": spec.file, "scenario": str(spec.scenario), "variants": spec.variants, "method": spec.method,
            "samples": spec.samples, "seed": spec.seed, "runs": len(runs), "already_done": len(runs) - len(todo),
            "run_timeout": limit, "parameters": [asdict(p) for p in spec.parameters]}, indent=2, default=str))
        if todo and not stop.requested:
            tmp_root = tempfile.mkdtemp(prefix=f"uuv-cosim-sweep-{spec.name}-")
            try:
                _run_on_dask(todo, keep, journal, tmp_root, stop, scheduler=scheduler, workers=workers,
                             progress=progress, name=spec.name, limit=limit, executor=executor or execute_run_process,
                             file=spec.file)
            finally:
                shutil.rmtree(tmp_root, ignore_errors=True)
        # each row's identity and values are its run's (the journal's may be a resumed design's older index)
        rows = [{**keep[r.run_id], **_row_head(r)} for r in runs if r.run_id in keep]
        frame = write_tables(rows, out) if rows else None
    if stop.requested:
        raise SweepInterrupted(len(rows), len(runs), out)
    return frame


class _Interrupts:
    """The sweep's SIGINT handler, in place for the whole sweep (main thread only).

    It is installed whatever handled SIGINT before, an inherited ``SIG_IGN`` included: a command
    started in the background of a non-interactive shell (``setsid uuv-cosim sweep ... &``) inherits
    SIGINT ignored, and :mod:`orchestration.signals` hands the guard's forwarded SIGINT and SIGTERM to
    the SIGINT handler in place, so under ``SIG_IGN`` both were dropped and the sweep ran to its end.
    While ``deferred`` is false (expanding and checking the design) an interrupt raises
    ``KeyboardInterrupt``; then it only sets ``requested``, which the sweep polls: no journal line cut,
    no cluster left half started.
    """

    def __init__(self) -> None:
        self.requested = False
        self.deferred = False
        self._old: dict[int, Any] = {}

    def __enter__(self) -> _Interrupts:
        import threading

        if threading.current_thread() is threading.main_thread():
            self._old[signal.SIGINT] = signal.signal(signal.SIGINT, self._on_interrupt)
        return self

    def __exit__(self, *exc: object) -> None:
        for signum, handler in self._old.items():
            signal.signal(signum, handler)
        self._old.clear()

    def _on_interrupt(self, signum: int, frame: Any) -> None:
        # SIGTERM and the forwarded SIGINT are recorded by orchestration.signals before they reach here
        self.requested = True
        if not self.deferred:
            raise KeyboardInterrupt

    def _on_deferred(self, signum: int, frame: Any) -> None:
        from . import signals

        signals.note(signals.stands_for(signum))
        self.requested = True

    @contextlib.contextmanager
    def children_ignore_sigint(self) -> Any:
        """SIGINT ignored while the local cluster starts its processes, which inherit it (no tracebacks).

        Meanwhile SIGTERM, SIGHUP and the guard's forwarded SIGINT (whose handlers would find SIGINT ignored)
        are recorded and set ``requested``.
        """
        from .signals import FORWARDED

        if signal.SIGINT not in self._old:  # not the main thread: no handler of ours, none to change
            yield
            return
        saved = {s: signal.getsignal(s) for s in (signal.SIGTERM, signal.SIGHUP, *FORWARDED.values())}
        for s, handler in saved.items():
            if callable(handler):  # installed by orchestration.signals: keep their meaning
                signal.signal(s, self._on_deferred)
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        try:
            yield
        finally:
            signal.signal(signal.SIGINT, self._on_interrupt)
            for s, handler in saved.items():
                if callable(handler):
                    signal.signal(s, handler)


_POLL = 0.2
"""s between two looks at an interrupt request while the sweep waits for its runs."""


def _check_scheduler_address(address: str, file: str) -> None:
    """Refuse a ``--scheduler`` that is not a Dask scheduler's address, before anything starts (it was an internal
    error: ``missing port number in address 'nonsense'``)."""
    from distributed.comm.addressing import parse_address, parse_host_port

    try:
        scheme, location = parse_address(address)
        if scheme in ("tcp", "tls", "ws", "wss"):
            port = int(parse_host_port(location)[1])
            if not 0 < port < 65536:
                raise ValueError(f"port {port} is not in 1-65535")
    except (ValueError, TypeError) as exc:
        raise ScenarioError(f"--scheduler {address!r} is not a Dask scheduler's address ({exc}); expected "
                            "tcp://HOST:PORT", file=file, variable="--scheduler") from exc


def _run_on_dask(todo: list[RunSpec], keep: dict[str, dict[str, Any]], journal: Path, tmp_root: str,
                 stop: _Interrupts, *, scheduler: str | None, workers: int, progress: bool, name: str,
                 limit: float | None, executor: Callable[..., dict[str, Any]], file: str | None = None) -> None:
    """Run ``todo`` and journal each row as it finishes, until done or ``stop.requested``; ``file``: the sweep's,
    for messages."""
    import logging

    import dask
    from dask.distributed import Client, LocalCluster, wait

    cluster = client = None
    bar = _NoBar()
    futures: dict[Any, RunSpec] = {}
    try:
        if scheduler is None:
            # every scratch folder of the cluster under tmp_root, removed with it
            with stop.children_ignore_sigint(), dask.config.set({"temporary-directory": tmp_root}):
                cluster = LocalCluster(n_workers=min(workers, len(todo)), threads_per_worker=1, processes=True,
                                       dashboard_address=None, local_directory=tmp_root,
                                       silence_logs=logging.ERROR)
        if stop.requested:
            return
        try:
            client = Client(cluster if cluster is not None else scheduler)
        except (OSError, TimeoutError) as exc:  # (an internal error before)
            if cluster is not None:
                raise
            raise ScenarioError(f"cannot reach the Dask scheduler at {scheduler} ({exc})", file=file,
                                variable="--scheduler") from exc
        if cluster is not None:
            from .dask_quiet import quiet_workers

            quiet_workers(client)
        for run in todo:
            if stop.requested:
                return
            futures[client.submit(executor, run, limit, tmp_root, key=f"run-{run.run_id}", pure=False)] = run
        bar = _progress(len(todo), progress, name)
        pending = set(futures)
        with journal.open("a", encoding="utf-8") as fh:
            while pending and not stop.requested:
                try:
                    done, pending = wait(pending, timeout=_POLL, return_when="FIRST_COMPLETED")
                except TimeoutError:  # none finished yet: look at the interrupt request again
                    continue
                for future in sorted(done, key=lambda f: futures[f].index):
                    run = futures[future]
                    try:
                        row = future.result()
                    except Exception as exc:  # the worker process died (KilledWorker) or the task failed
                        row = _failed_row(run, f"worker lost: {type(exc).__name__}: {exc}")
                    fh.write(json.dumps(row, default=float) + "\n")
                    fh.flush()
                    keep[run.run_id] = row
                    bar.update(1)
    finally:
        bar.close()
        _shutdown(client, cluster, list(futures))


def _shutdown(client: Any, cluster: Any, futures: list[Any]) -> None:
    """Cancel what is left and close the client and the local cluster, quietly (it may be half started)."""
    from .dask_quiet import quiet_master

    with quiet_master():
        for step in (lambda: client.cancel(futures, force=True) if client is not None and futures else None,
                     lambda: client.close(timeout=10) if client is not None else None,
                     lambda: cluster.close(timeout=20) if cluster is not None else None):
            with contextlib.suppress(BaseException):
                step()


class _NoBar:
    def update(self, n: int) -> None:
        pass

    def close(self) -> None:
        pass


def _progress(total: int, enabled: bool, name: str) -> Any:
    """The sweep's progress bar: on a terminal only (never carriage returns into a log file or a CI log)."""
    from .execution import stderr_is_terminal

    if not enabled or not stderr_is_terminal():
        return _NoBar()
    from tqdm import tqdm

    return tqdm(total=total, desc=f"sweep {name}", unit="run")


if __name__ == "__main__":
    if len(sys.argv) == 4 and sys.argv[1] == "--run":
        _child_main(sys.argv[2], sys.argv[3])
    sys.exit("usage: python -m orchestration.sweep --run RUN.json ROW.json (started by run_sweep, not by hand)")

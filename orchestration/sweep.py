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
    name = "plant.m"                   # "comp.variable", or "simulation.step"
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

Grid and list parameters form a Cartesian product; the random parameters (uniform, normal) are
drawn ``samples`` times with ``scipy.stats.qmc`` (Latin hypercube, scrambled Sobol) or a seeded
``numpy`` generator, the same draws for every grid point. Every run is identified by a hash of its
scenario, variant, values and seed, so a second invocation skips the runs already recorded
(resume). Each finished run is appended at once to ``runs.jsonl`` in the output folder (nothing is
lost when the sweep dies); ``results.parquet`` and ``results.csv`` are rebuilt from it.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import time
import tomllib
import traceback
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .errors import ScenarioError, suggest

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
               "metrics", "stop", "step", "algorithm", "description")
_PARAM_KEYS = ("name", "kind", "low", "high", "num", "values", "mean", "std", "targets", "nominal")


@dataclass(frozen=True)
class ParameterSpec:
    """One varied parameter: its distribution or values, and where its value goes.

    ``targets`` are ``comp.variable`` names (or ``simulation.step``); with ``nominal`` each target
    receives ``value * nominal[i]``, otherwise ``value`` itself.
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
        return np.linspace(self.low, self.high, self.num).tolist()

    def from_unit(self, u: float) -> float:
        """Map a uniform sample u in (0, 1) to this parameter's distribution."""
        if self.kind == "uniform":
            # x = low + u (high - low)
            return float(self.low + u * (self.high - self.low))
        from scipy.stats import norm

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
    spec = ParameterSpec(
        name=name, kind=kind, low=t.get("low"), high=t.get("high"), num=t.get("num"),
        values=tuple(t.get("values", ())), mean=t.get("mean"), std=t.get("std"),
        targets=tuple(t.get("targets", ())), nominal=tuple(float(v) for v in t.get("nominal", ())),
    )
    if kind in ("grid", "uniform") and not (math.isfinite(spec.low) and math.isfinite(spec.high)
                                            and spec.high >= spec.low):
        raise _fail(f"{where} '{name}': need finite low <= high, got [{spec.low}, {spec.high}]", file, "low")
    if kind == "grid" and not (isinstance(spec.num, int) and spec.num >= 1):
        raise _fail(f"{where} '{name}': 'num' must be an integer >= 1, got {spec.num!r}", file, "num")
    if kind == "normal" and not (math.isfinite(spec.std) and spec.std >= 0):
        raise _fail(f"{where} '{name}': 'std' must be finite and >= 0, got {spec.std!r}", file, "std")
    if kind == "list" and not spec.values:
        raise _fail(f"{where} '{name}': 'values' must not be empty", file, "values")
    if spec.nominal and len(spec.nominal) != len(spec.targets or (name,)):
        raise _fail(f"{where} '{name}': 'nominal' needs one value per target", file, "nominal")
    for target in spec.targets or (name,):
        if "." not in target:
            raise _fail(f"{where} '{name}': target '{target}' must be 'component.variable' or 'simulation.step'",
                        file, target)
    return spec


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
    base = path.parent if path else Path.cwd()
    scenario = (base / sw["scenario"]).resolve()
    if not scenario.is_file():
        raise _fail(f"[sweep]: scenario file not found: {scenario}", file, "scenario")
    if "variants" in sw and "variant" in sw:
        raise _fail("[sweep]: give 'variants' (a list) or 'variant', not both", file, "variants")
    variants: list[str | None] = list(sw.get("variants", [sw["variant"]] if "variant" in sw else [None]))
    method = sw.get("method", "lhs")
    if method not in METHODS:
        raise _fail(f"[sweep]: method must be one of {', '.join(METHODS)}, got {method!r}", file, "method",
                    suggest(str(method), METHODS))
    samples = sw.get("samples", 1)
    if not (isinstance(samples, int) and samples >= 1):
        raise _fail(f"[sweep]: 'samples' must be an integer >= 1, got {samples!r}", file, "samples")
    params = [_parse_parameter(i + 1, t, file) for i, t in enumerate(data.get("parameters", []))]
    names = [p.name for p in params]
    dup = {n for n in names if names.count(n) > 1}
    if dup:
        raise _fail(f"parameter(s) given twice: {', '.join(sorted(dup))}", file, sorted(dup)[0])
    return SweepSpec(
        path=path, name=sw.get("name", path.stem if path else "sweep"), scenario=scenario, variants=variants,
        parameters=params, method=method, samples=samples, seed=int(sw.get("seed", 0)),
        run_seed_to=list(sw.get("run_seed_to", ["simulation.seed"])),
        metrics=list(sw["metrics"]) if "metrics" in sw else None,
        stop=sw.get("stop"), step=sw.get("step"), algorithm=sw.get("algorithm"),
    )


def load_sweep(path: str | Path) -> SweepSpec:
    """Read and check a sweep TOML file."""
    p = Path(path).expanduser().resolve()
    if not p.is_file():
        raise _fail("sweep file not found", str(p))
    try:
        data = tomllib.loads(p.read_text())
    except tomllib.TOMLDecodeError as exc:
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


def execute_run(run: RunSpec) -> dict[str, Any]:
    """Run one co-simulation (in a worker process) and return its result row; never raises.

    The row holds the run's identity, its parameter values and seed, one column per metric,
    ``status`` ('ok' or 'failed'), ``error`` (the message, empty when ok) and ``wall_time`` (s).
    """
    from .execution import run as run_scenario
    from .scenario import load_scenario

    start = time.perf_counter()
    row: dict[str, Any] = {"run_id": run.run_id, "index": run.index, "variant": run.variant or "", "seed": run.seed,
                           **{f"param:{k}": v for k, v in run.values.items()}}
    try:
        set_values = {k: v for k, v in run.assignments.items() if not k.startswith("simulation.")}
        step = run.assignments.get("simulation.step", run.step)
        seed = run.seed if "simulation.seed" in run.run_seed_to else None
        for target in run.run_seed_to:
            if target != "simulation.seed":
                set_values[target] = run.seed
        scenario = load_scenario(run.scenario, run.variant, set_values=set_values, step=step, stop=run.stop,
                                 algorithm=run.algorithm, seed=seed)
        metrics = run_scenario(scenario, raise_on_fault=True).metrics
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


def _read_journal(path: Path) -> dict[str, dict[str, Any]]:
    rows: dict[str, dict[str, Any]] = {}
    if path.is_file():
        for line in path.read_text().splitlines():
            if line.strip():
                try:
                    row = json.loads(line)
                except json.JSONDecodeError:
                    continue  # a line cut by a crash: that run is simply done again
                rows[row["run_id"]] = row
    return rows


def write_tables(rows: Sequence[Mapping[str, Any]], out_dir: Path) -> Any:
    """Write results.parquet and results.csv (one row per run, sorted by index); returns the DataFrame."""
    import pandas as pd

    frame = pd.DataFrame(list(rows)).sort_values("index").reset_index(drop=True)
    frame.to_parquet(out_dir / "results.parquet", index=False)
    frame.to_csv(out_dir / "results.csv", index=False)
    return frame


def run_sweep(
    spec: SweepSpec,
    out_dir: str | Path,
    *,
    scheduler: str | None = None,
    workers: int = 2,
    retry_failed: bool = False,
    progress: bool = True,
    executor: Callable[[RunSpec], dict[str, Any]] = execute_run,
) -> Any:
    """Run every missing run of the sweep on Dask and return the results table (a pandas DataFrame).

    Parameters
    ----------
    spec : SweepSpec
    out_dir : path
        Output folder: runs.jsonl (journal), results.parquet, results.csv, summary.png, sweep.json.
    scheduler : str, optional
        Address of an existing Dask scheduler; without it a local cluster of ``workers`` worker
        processes (one thread each) is started and closed.
    workers : int
        Worker processes of the local cluster.
    retry_failed : bool
        Also run again the runs recorded as failed.
    """
    from dask.distributed import Client, LocalCluster, as_completed

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    journal = out / "runs.jsonl"
    runs = expand_runs(spec)
    done = _read_journal(journal)
    keep = {rid: r for rid, r in done.items() if r.get("status") == "ok" or not retry_failed}
    todo = [r for r in runs if r.run_id not in keep]
    (out / "sweep.json").write_text(json.dumps({
        "sweep": spec.file, "scenario": str(spec.scenario), "variants": spec.variants, "method": spec.method,
        "samples": spec.samples, "seed": spec.seed, "runs": len(runs), "already_done": len(runs) - len(todo),
        "parameters": [asdict(p) for p in spec.parameters]}, indent=2, default=str))
    if todo:
        cluster = None
        if scheduler is None:
            cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                                   dashboard_address=None)
            client = Client(cluster)
        else:
            client = Client(scheduler)
        try:
            futures = {client.submit(executor, run, key=f"run-{run.run_id}", pure=False): run for run in todo}
            bar = _progress(len(todo), progress, spec.name)
            with journal.open("a") as fh:
                for future in as_completed(futures):
                    run = futures[future]
                    try:
                        row = future.result()
                    except Exception as exc:  # the worker process died (crash, KilledWorker)
                        row = {"run_id": run.run_id, "index": run.index, "variant": run.variant or "",
                               "seed": run.seed, **{f"param:{k}": v for k, v in run.values.items()},
                               "status": "failed", "error": f"worker lost: {type(exc).__name__}: {exc}",
                               "wall_time": float("nan")}
                    fh.write(json.dumps(row, default=float) + "\n")
                    fh.flush()
                    keep[run.run_id] = row
                    bar.update(1)
            bar.close()
        finally:
            client.close()
            if cluster is not None:
                cluster.close()
    frame = write_tables([keep[r.run_id] for r in runs if r.run_id in keep], out)
    return frame


class _NoBar:
    def update(self, n: int) -> None:
        pass

    def close(self) -> None:
        pass


def _progress(total: int, enabled: bool, name: str) -> Any:
    if not enabled:
        return _NoBar()
    from tqdm import tqdm

    return tqdm(total=total, desc=f"sweep {name}", unit="run")


def summary_figure(frame: Any, out_file: str | Path) -> Path | None:
    """The sweep's summary as a PNG: each metric per variant.

    With exactly one enumerated (grid or list) parameter and no random one, each metric is drawn
    against that parameter (one line per variant, log axes when the values span a decade);
    otherwise the distribution of each metric over the successful runs (histograms per variant).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    metric_cols = [c for c in frame.columns if c.startswith("metric:")]
    param_cols = [c for c in frame.columns if c.startswith("param:")]
    ok = frame[frame["status"] == "ok"] if "status" in frame else frame
    if not metric_cols or ok.empty:
        return None
    fig, axes = plt.subplots(len(metric_cols), 1, figsize=(7, 2.6 * len(metric_cols)), squeeze=False)
    curve = len(param_cols) == 1 and ok[param_cols[0]].nunique() == len(ok) / max(1, ok["variant"].nunique())
    for ax, col in zip(axes[:, 0], metric_cols, strict=True):
        if curve:
            x = param_cols[0]
            for variant, group in ok.groupby("variant"):
                g = group.sort_values(x)
                ax.plot(g[x].astype(float), g[col].astype(float), "o-", label=variant or "base")
            xs = ok[x].astype(float)
            if xs.min() > 0 and xs.max() / xs.min() >= 10:
                ax.set_xscale("log")
            ys = ok[col].astype(float)
            if ys.min() > 0 and ys.max() / ys.min() >= 10:
                ax.set_yscale("log")
            ax.set_xlabel(x.removeprefix("param:"))
            ax.set_ylabel(col.removeprefix("metric:"), fontsize=8)
            ax.grid(True, alpha=0.3, which="both")
        else:
            values = ok[col].astype(float)
            finite = values[np.isfinite(values)]
            bins = np.histogram_bin_edges(finite, bins=20) if len(finite) else 10
            for variant, group in ok.groupby("variant"):
                data = group[col].astype(float)
                ax.hist(data[np.isfinite(data)], bins=bins, alpha=0.6, label=f"{variant or 'base'} (n={len(data)})")
            ax.set_xlabel(col.removeprefix("metric:"))
            ax.set_ylabel("runs")
        ax.legend(fontsize=8)
    failed = int((frame["status"] != "ok").sum()) if "status" in frame else 0
    fig.suptitle(f"{len(ok)} successful runs, {failed} failed")
    fig.tight_layout()
    out = Path(out_file)
    fig.savefig(out, dpi=120)
    plt.close(fig)
    return out


def add_cli(subparsers: Any) -> None:
    """Register ``uuv-cosim sweep SWEEP [--scheduler ADDRESS] [--workers N] [--out DIR]``."""
    p = subparsers.add_parser("sweep", help="run a parameter sweep / Monte-Carlo study on Dask")
    p.add_argument("sweep", type=Path, help="sweep TOML file")
    p.add_argument("--scheduler", help="address of an existing Dask scheduler (default: a local cluster)")
    p.add_argument("--workers", type=int, default=2, help="worker processes of the local cluster (default 2)")
    p.add_argument("--out", type=Path, default=None, help="output folder (default results/sweeps/NAME)")
    p.add_argument("--retry-failed", action="store_true", help="run the failed runs again")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(handler=cli_sweep)


def cli_sweep(args: Any) -> int:
    """Handler of ``uuv-cosim sweep``: exit status 0 when every run succeeded, 1 otherwise."""
    spec = load_sweep(args.sweep)
    out = args.out or Path("results") / "sweeps" / spec.name
    frame = run_sweep(spec, out, scheduler=args.scheduler, workers=args.workers, retry_failed=args.retry_failed,
                      progress=not args.no_progress)
    summary_figure(frame, Path(out) / "summary.png")
    failed = frame[frame["status"] != "ok"]
    print(f"{len(frame)} runs ({len(failed)} failed) -> {out}/results.parquet, results.csv, summary.png")
    for _, row in failed.head(10).iterrows():
        print(f"  failed run {row['run_id']} ({row['variant']}): {str(row['error']).splitlines()[0]}")
    return 0 if failed.empty else 1

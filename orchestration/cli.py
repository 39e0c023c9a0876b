"""Command line ``uuv-cosim``: ``run``, ``inspect``, ``validate``.

Exit status: 0 success; 1 the run stopped on a fault (results up to the fault are written);
2 invalid scenario, FMU or arguments; 130 interrupted (SIGINT).

Examples::

    uuv-cosim run scenarios/s1_setpoint.toml --variant baseline --step 0.005 --out results/s1
    uuv-cosim run s.toml --set plant.m=1.2 --replace controller=fmus/build/PID.fmu --algorithm jacobi
    uuv-cosim inspect fmus/build/UUVPlant.fmu
    uuv-cosim validate scenarios/s1_setpoint.toml
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
import warnings
from collections.abc import Sequence
from pathlib import Path

from .errors import ScenarioError, ScenarioWarning
from .scenario import load_scenario, parse_assignment
from .system import build_system, compress_names, load_interface

__all__ = ["main"]

EXIT_OK, EXIT_FAULT, EXIT_INVALID, EXIT_INTERRUPTED = 0, 1, 2, 130
# modules of the package that add sub-commands through add_cli(subparsers) (handler in the defaults)
PLUGINS = ("compare", "ssp", "sweep")


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="uuv-cosim", description="FMI co-simulation master on fmpy")
    sub = p.add_subparsers(dest="command", required=True)
    r = sub.add_parser("run", help="run a scenario")
    r.add_argument("scenario", type=Path)
    r.add_argument("--variant", help="apply a [variants.NAME] table")
    r.add_argument("--step", type=float, help="base communication step, s")
    r.add_argument("--algorithm", help="gauss-seidel or jacobi")
    r.add_argument("--stop", type=float, help="stop time, s")
    r.add_argument("--seed", type=int, help="seed (manifest and simulation.seed_to parameters)")
    r.add_argument("--set", action="append", default=[], metavar="COMP.VAR=VALUE",
                   help="start value override (repeatable)")
    r.add_argument("--replace", action="append", default=[], metavar="COMP=FMU",
                   help="substitute a component's FMU (repeatable)")
    r.add_argument("--out", type=Path, help="output folder (default results/<scenario>[_<variant>])")
    r.add_argument("--no-progress", action="store_true", help="never show a progress bar")
    i = sub.add_parser("inspect", help="table of an FMU's variables")
    i.add_argument("fmu", type=Path)
    v = sub.add_parser("validate", help="check a scenario (all load-time checks) or an FMU")
    v.add_argument("path", type=Path)
    v.add_argument("--variant")
    v.add_argument("--strict", action="store_true", help="FMU: fail on any problem fmpy's validator reports")
    for name in PLUGINS:
        try:
            module = importlib.import_module(f"{__package__}.{name}")
        except ImportError:  # an optional dependency of that command is missing
            continue
        add = getattr(module, "add_cli", None)
        if add is not None:
            add(sub)
    return p


def _load(path: Path, variant: str | None, **overrides):
    """A scenario TOML file, or an SSP when the interop module is present."""
    try:
        from .ssp import load_any
    except ImportError:
        return load_scenario(path, variant=variant, **overrides)
    return load_any(path, variant, **overrides)


def _inspect(path: Path) -> int:
    itf = load_interface(path)
    print(f"{path}\n  model {itf.model_name}  FMI {itf.fmi_version}  GUID {itf.guid}  tool {itf.generation_tool}")
    print(f"  direct-feedthrough dependencies declared: {'yes' if itf.declares_dependencies else 'no (assumed)'}")
    rows = [("name", "vr", "causality", "variability", "type", "unit", "start", "description")]
    for v in itf.variables.values():
        rows.append((v.name, str(v.value_reference), v.causality, v.variability, v.type, v.unit or "",
                     "" if v.start is None else str(v.start), v.description))
    widths = [min(max(len(r[c]) for r in rows), 40) for c in range(len(rows[0]) - 1)]
    for n, row in enumerate(rows):
        print("  " + "  ".join(col.ljust(w) for col, w in zip(row[:-1], widths, strict=False)) + "  " + row[-1])
        if n == 0:
            print("  " + "  ".join("-" * w for w in widths) + "  " + "-" * 11)
    for out, deps in itf.dependencies.items():
        if deps:
            print(f"  {out} depends on {', '.join(compress_names(sorted(deps)))}")
    try:
        from .preflight import inspect_lines
    except ImportError:
        return EXIT_OK
    try:
        lines = inspect_lines(path)
    except Exception as exc:  # the run-time report is extra information; the table above stands
        lines = [f"  run time: not determined ({type(exc).__name__}: {exc})"]
    print("\n".join(lines))
    return EXIT_OK


def _validate(path: Path, variant: str | None, strict: bool = False) -> int:
    if path.suffix.lower() == ".fmu":
        from fmpy.validation import validate_fmu

        problems = validate_fmu(str(path))
        itf = load_interface(path)
        for pr in problems:
            print(f"{'error' if strict else 'warning'}: {path}: fmpy validation: {pr}")
        print(f"{path}: {itf.model_name}, FMI {itf.fmi_version}, {len(itf.names('input'))} inputs, "
              f"{len(itf.names('output'))} outputs, {len(itf.names('parameter'))} parameters"
              + ("" if itf.declares_dependencies else "; output dependencies not declared (feedthrough assumed)"))
        return EXIT_INVALID if problems and strict else EXIT_OK
    sc = _load(path, variant)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ScenarioWarning)
        system = build_system(sc, emit_warnings=False)
    for w in system.warnings:
        print(f"warning: {w}")
    print(f"{sc.file}: OK: {len(system.instances)} components, {len(system.connections)} scalar connections, "
          f"{len(system.recorded)} recorded signals")
    print(f"  Gauss-Seidel order: {' -> '.join(system.order)}")
    if system.delayed:
        print("  connections delayed by one step under Gauss-Seidel: " + ", ".join(str(c) for c in system.delayed))
    return EXIT_OK


def _run(args: argparse.Namespace) -> int:
    from .execution import run

    set_values = dict(parse_assignment(s) for s in args.set)
    replace = {}
    for item in args.replace:
        comp, eq, fmu = item.partition("=")
        if not eq or not comp or not fmu:
            raise ScenarioError(f"--replace expects COMP=FMU, got '{item}'", variable=item)
        replace[comp.strip()] = fmu.strip()
    sc = _load(args.scenario, args.variant, set_values=set_values, replace=replace, step=args.step,
               stop=args.stop, algorithm=args.algorithm, seed=args.seed)
    system = build_system(sc)
    out = args.out
    if out is None:
        stem = sc.path.stem if sc.path is not None else "scenario"
        out = Path("results") / (stem + (f"_{args.variant}" if args.variant else ""))
    result = run(system, out, progress=False if args.no_progress else None)
    m = result.metrics
    print(f"{sc.name}: {result.status}, {result.steps_done}/{result.n_steps} steps "
          f"({system.scenario.simulation.algorithm}, h={system.scenario.simulation.step:g} s) "
          f"in {result.wall_time:.3g} s -> {out}")
    for k, v in m.items():
        print(f"  {k} = {v:.6g}")
    if result.fault is not None:
        print(f"error: {result.fault}", file=sys.stderr)
        return EXIT_INTERRUPTED if result.status == "interrupted" else EXIT_FAULT
    return EXIT_OK


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``uuv-cosim``; returns the exit status."""
    args = _parser().parse_args(argv)
    try:
        if args.command == "inspect":
            return _inspect(args.fmu)
        if args.command == "validate":
            return _validate(args.path, args.variant, args.strict)
        if args.command == "run":
            return _run(args)
        return int(args.handler(args))
    except ScenarioError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_INVALID


def entry() -> None:
    """The ``uuv-cosim`` program: :func:`main`, then a hard exit with its status.

    The interpreter's finalisation is skipped (after flushing): with pythonfmu 0.7.0 FMUs loaded,
    and above all after failed FMU calls, tearing the interpreter down can abort the process
    (``corrupted double-linked list``, seen in 25-65 % of such test processes) after all the work
    is done and written, which would turn the run's exit status into a signal.
    """
    status = main()
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(status)


if __name__ == "__main__":
    entry()

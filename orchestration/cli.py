"""Command line ``uuv-cosim``: every sub-command.

=============  ====================================================================
``run``        run a scenario (TOML or SSP)
``inspect``    table of an FMU's variables and what it needs at run time
``validate``   every load-time check of a scenario, or fmpy's checks of an FMU
``export-ssp`` write a scenario (with a variant) as an SSP 1.0 archive (and OSP XML)
``compare``    run every variant of a scenario and write a comparison report
``sweep``      run a parameter sweep / Monte-Carlo study on Dask
=============  ====================================================================

Each sub-command is one ``_add_<name>(subparsers)`` function that declares its options and sets
its handler (``handler(args) -> exit status``); :func:`main` dispatches.

Exit status: 0 success; 1 the run stopped on a fault (results up to the fault are written), a figure
could not be drawn, or a variant or sweep run failed; 2 invalid scenario, FMU or arguments; 130
interrupted (SIGINT).

Examples::

    uuv-cosim run scenarios/s1_setpoint.toml --variant baseline --step 0.005 --out results/s1
    uuv-cosim run s.toml --set plant.m=1.2 --replace controller=fmus/build/PID.fmu --algorithm jacobi
    uuv-cosim inspect fmus/build/UUVPlant.fmu
    uuv-cosim validate scenarios/s1_setpoint.toml
    uuv-cosim export-ssp scenarios/s1_setpoint.toml --variant baseline --out results/s1.ssp
"""

from __future__ import annotations

import argparse
import contextlib
import math
import os
import sys
import warnings
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, TextIO

# compare, osp, plots, preflight, report, ssp and sweep are imported by the commands that use them (issue 13:
# a run's start-up pays only for what it runs)
from . import checks, guard, isolation, observers, outdir, placement, plot_worker, program, realtime, signals
from .errors import ScenarioError, ScenarioWarning, machine_limit, printable, terminal_safe, unusable_path
from .interface import binary_name, load_interface
from .names import compress_names
from .process_exit import exit_process
from .scenario import Scenario, load_any, parse_assignment
from .system import build_system, check_binaries

__all__ = ["EXIT_FAULT", "EXIT_INTERRUPTED", "EXIT_INVALID", "EXIT_OK", "entry", "main"]

EXIT_OK, EXIT_FAULT, EXIT_INVALID, EXIT_INTERRUPTED = 0, 1, 2, 130


# --------------------------------------------------------------------------- shared options

def _add_time_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--step", type=float, help="base communication step, s")
    p.add_argument("--stop", type=float, help="stop time, s")


def _add_value_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--seed", type=int, help="seed (manifest and simulation.seed_to parameters)")
    p.add_argument("--set", action="append", default=[], metavar="COMP.VAR=VALUE",
                   help="start value override (repeatable)")


def _add_loop_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--algorithm", help="gauss-seidel or jacobi")
    p.add_argument("--delay-input", action="append", default=[], metavar="COMP.INPUT",
                   help="Gauss-Seidel: the connections into these inputs carry the previous step's value and break "
                        "any algebraic loop through them (repeatable, ranges allowed)")
    p.add_argument("--no-feedthrough", action="append", default=[], metavar="COMP",
                   help="assert that no output of COMP depends directly on an input (repeatable)")


def _loop_overrides(args: argparse.Namespace) -> dict[str, Any]:
    return {"algorithm": args.algorithm, "delay_inputs": args.delay_input, "no_feedthrough": args.no_feedthrough}


def _assignments(args: argparse.Namespace) -> dict[str, Any]:
    """The ``--set component.variable=value`` options; a malformed one names the scenario file and ``--set``."""
    try:
        return dict(parse_assignment(s) for s in args.set)
    except ScenarioError as exc:
        raise ScenarioError(f"--set: {exc.detail}", file=str(args.scenario), variable="--set") from exc


def _replacements(items: Sequence[str]) -> dict[str, str]:
    out = {}
    for item in items:
        comp, eq, fmu = item.partition("=")
        if not eq or not comp or not fmu:
            raise ScenarioError(f"--replace expects COMP=FMU, got '{item}'", variable=item)
        out[comp.strip()] = fmu.strip()
    return out


def _default_out(sc: Scenario, variant: str | None) -> Path:
    stem = sc.path.stem if sc.path is not None else "scenario"
    return Path("results") / (stem + (f"_{variant}" if variant else ""))


# --------------------------------------------------------------------------- run

def _add_run(sub: Any) -> None:
    r = sub.add_parser("run", help="run a scenario (TOML, or SSP: .ssp, .ssd or a folder)")
    r.add_argument("scenario", type=Path)
    r.add_argument("--variant", help="apply a [variants.NAME] table")
    _add_time_options(r)
    _add_loop_options(r)
    _add_value_options(r)
    r.add_argument("--replace", action="append", default=[], metavar="COMP=FMU",
                   help="substitute a component's FMU (repeatable)")
    r.add_argument("--out", type=Path, help="output folder (default results/<scenario>[_<variant>])")
    r.add_argument("--overwrite", action="store_true",
                   help="replace an earlier run's results in --out (only the files the project wrote)")
    r.add_argument("--isolate", action="append", default=[], metavar="NAME[:WORKER]|auto",
                   help="host the component's FMU in a worker process of its own, or in worker group WORKER's "
                        "(shared by the components given it); NAME may be a pattern ('*_2', 'all') (repeatable: "
                        "a later one overrides an earlier one for the components it names); "
                        "'all:w' hosts every FMU in one worker process, the cheapest way to isolate them all; "
                        "'auto' (Jacobi): the system's independent parts, e.g. a fleet's vehicles, spread over "
                        "worker groups, one per CPU")
    r.add_argument("--timeout", type=float, metavar="S",
                   help="time limit of each FMI call, s: an isolated FMU over it is killed (a fault); "
                        "in-process, a warning says to isolate it")
    r.add_argument("--no-progress", action="store_true", help="never show a progress bar")
    r.add_argument("--format", default="csv", metavar="csv[,parquet]",
                   help="result formats: signals.csv always, 'parquet' adds signals.parquet (default csv)")
    r.add_argument("--no-plots", action="store_true",
                   help="write neither the scenario's figures nor report.html (signals, metrics and manifest only)")
    r.add_argument("--real-time", nargs="?", const=1.0, type=realtime.factor_argument, metavar="FACTOR",
                   help="pace the run to the wall clock, FACTOR times faster than real time (default 1)")
    r.set_defaults(handler=_run)


def _run(args: argparse.Namespace) -> int:
    from .results_io import parse_formats, row_writer

    try:
        formats = parse_formats(args.format)
    except ValueError as exc:
        raise ScenarioError(str(exc), variable="--format") from exc
    # the figures are drawn in a process of their own, forked before any FMU is loaded: it imports matplotlib
    # while the run goes on and draws while the signals, metrics, manifest and report are written (issue 13);
    # without figures, a process of its own imports pyarrow meanwhile and appends the CSV's last rows
    with plot_worker.started(enabled=not args.no_plots) as figures, row_writer(enabled=args.no_plots) as rows:
        return _run_with(args, formats, figures, rows)


def _run_with(args: argparse.Namespace, formats: Sequence[str], figures: Any, rows: Any = None) -> int:
    """``run`` with its plotting process ``figures`` (None: figures drawn here, or none) and its CSV's row
    writer ``rows`` (:class:`~orchestration.results_io.RowWriter`; None: the rows written here)."""
    sc = load_any(args.scenario, args.variant, set_values=_assignments(args),
                  replace=_replacements(args.replace), step=args.step, stop=args.stop, seed=args.seed,
                  **_loop_overrides(args))
    _isolate(sc, args.isolate, args.timeout)
    # absolute from here on: an in-process FMU that changes the working folder (os.chdir) cannot move the results
    out = Path(args.out if args.out is not None else _default_out(sc, args.variant)).absolute()
    pacer = realtime.RealTimePacer(args.real_time) if args.real_time is not None else None
    # the output folder is checked, created and locked before any FMU is loaded; the default
    # folder of a scenario holds only its latest run
    with outdir.claim(out, overwrite=args.overwrite or args.out is None), realtime.warnings_as_lines():
        system = build_system(sc)
        check_binaries(system)
        if figures is not None and not system.plots:  # report.html only: no figure to draw
            figures.close()
            figures = None
        checks.check_disk(system.n_steps, len(system.recorded), out)
        with observers.hand_rows_to(rows):
            result = _execute(system, out, progress=False if args.no_progress else None, pacer=pacer,
                              formats=formats, plots=not args.no_plots, figures=figures)
        if rows is not None and (unwritten := rows.wait()) is not None:
            lost = f"{Path(out) / 'signals.csv'}: {unwritten}"
            _record_write_error(result, lost)
            print(f"error: {lost}", file=sys.stderr)
            return EXIT_FAULT
        print(f"{sc.name}: {result.status}, {result.steps_done}/{result.n_steps} steps "
              f"({system.algorithm}, h={system.h:g} s) in {result.wall_time:.3g} s -> {out}")
        _warn_logged_errors(result)
        written = result.status != "write_error"  # (the folder removed, the disk full: no report into it)
        try:
            unwritten = _report_written(result, Path(out) / "report.html") if written and not args.no_plots else None
            problem = _figures_written(result, figures) or unwritten
        except KeyboardInterrupt:  # SIGINT, SIGTERM while the report or the figures are written
            print(f"error: {_outputs_interrupted(result, figures, Path(out))}", file=sys.stderr)
            return signals.exit_status()
    for k, v in result.metrics.items():
        print(f"  {k} = {v:.6g}")
    if result.fault is not None:
        print(f"error: {result.fault}", file=sys.stderr)
        return signals.exit_status() if result.status == "interrupted" else EXIT_FAULT
    _warn_undefined_metrics(result.metrics)
    if problem is not None:
        print(f"error: {problem}", file=sys.stderr)
        return EXIT_FAULT
    return EXIT_OK


def _warn_undefined_metrics(metrics: Mapping[str, float]) -> None:
    """One warning line per metric of a complete run that is not a finite number (it was written as null without a
    word: an expression dividing by zero, a window holding no sample, a signal that is not finite)."""
    for name, value in metrics.items():
        if not math.isfinite(value):
            print(f"warning: metric '{printable(name)}' = {value} (written as null): its expression divides by zero "
                  "or is not finite, or its window holds no sample", file=sys.stderr)


def _warn_logged_errors(result: Any) -> None:
    """One warning line per component whose FMU logged errors in a run that went on (its calls returned OK)."""
    if result.fault is not None:
        return  # the fault's message quotes the FMU's log
    for name, errors in result.manifest.get("fmu_logged_errors", {}).items():
        print(f"warning: component '{name}': its FMU logged {errors['count']} error message(s) while its calls "
              f"returned OK (manifest.json, fmu_logged_errors); the first: {printable(errors['first'])}",
              file=sys.stderr)


def _record_write_error(result: Any, problem: str) -> None:
    """The run's CSV could not be completed (its row writer failed: a full disk, a file-size limit): the manifest
    says so (status ``write_error``), if it can still be written, instead of ``ok`` over a truncated file."""
    from .observers import write_json

    result.manifest["status"] = "write_error"
    result.manifest["fault"] = problem
    if result.out_dir is not None:
        with contextlib.suppress(OSError):
            write_json(Path(result.out_dir) / "manifest.json", result.manifest)


def _report_written(result: Any, path: Path) -> str | None:
    """Write ``report.html`` and list it in the manifest; on a failure (a full disk) remove what was written, say
    why in the manifest (``report_error``) and return the one-line failure."""
    from . import report

    try:
        print(f"  interactive report: {report.write_report(result, path)}")
    except OSError as exc:
        with contextlib.suppress(OSError):
            path.unlink()
        problem = f"{path}: cannot write the report: {exc.strerror or exc}"
        result.manifest["report_error"] = problem
        from .observers import write_json

        with contextlib.suppress(OSError):
            write_json(path.parent / "manifest.json", result.manifest)
        return problem
    _list_in_manifest(result, path.name)
    return None


def _list_in_manifest(result: Any, name: str) -> None:
    """Add the file ``name`` of the run's folder, written after the manifest, to the manifest's ``files``."""
    files = result.manifest.setdefault("files", [])
    if name in files or result.out_dir is None:
        return
    from .observers import write_json

    files.append(name)
    write_json(Path(result.out_dir) / "manifest.json", result.manifest)


def _figures_written(result: Any, figures: Any) -> str | None:
    """Wait for the plotting process's figures; on a failure, the manifest lists only the files written and says
    why (``figures_error``). Returns the one-line failure or None."""
    if figures is None or not figures.submitted:
        return None
    done, problem = figures.wait()
    if problem is None:
        return None
    from .observers import write_json

    missing = {p.name for p in figures.submitted} - {p.name for p in done}
    manifest = result.manifest
    manifest["files"] = [f for f in manifest.get("files", []) if f not in missing]
    manifest["figures_error"] = problem
    result.files = [f for f in result.files if f.name not in missing]
    if result.out_dir is not None:
        write_json(Path(result.out_dir) / "manifest.json", manifest)
    return problem


_PNG_END = b"\x00\x00\x00\x00IEND\xaeB`\x82"
"""The last 12 bytes of every complete PNG file (its IEND chunk)."""


def _outputs_interrupted(result: Any, figures: Any, out: Path) -> str:
    """An interrupt after the run, while its report and figures were written: the plotting process ended, the
    figures it had not finished and the report (which lists them) removed, the manifest listing only the files
    there and saying why (``outputs_interrupted``). Returns the one line to print. The run's results (signals,
    metrics) were complete before: they stay."""
    from .observers import write_json

    submitted = list(figures.submitted) if figures is not None else []
    if figures is not None:
        with contextlib.suppress(Exception):
            figures.close()
    drawn = []
    for path in submitted:
        try:
            with open(path, "rb") as f:
                f.seek(-len(_PNG_END), os.SEEK_END)
                complete = f.read() == _PNG_END
        except OSError:
            complete = False
        if complete:
            drawn.append(path.name)
        else:
            with contextlib.suppress(OSError):
                path.unlink()
    with contextlib.suppress(OSError):
        (out / "report.html").unlink()
    gone = {p.name for p in submitted} - set(drawn) | {"report.html"}
    why = (f"interrupted ({signals.signal_name()}) after the run, while its report and figures were written: "
           f"{len(drawn)} of {len(submitted)} figures written, no report.html; the run's results are complete")
    result.manifest["files"] = [f for f in result.manifest.get("files", []) if f not in gone]
    result.manifest["outputs_interrupted"] = why
    with contextlib.suppress(OSError):
        write_json(out / "manifest.json", result.manifest)
    return f"{why} in {out}"


def _isolate(sc: Scenario, names: Sequence[str], timeout: float | None) -> None:
    """Apply ``--isolate`` and ``--timeout`` to the scenario's components (and check the isolation's environment)."""
    from .checks import is_positive_number

    isolation.check_environment()
    if timeout is not None:
        if not is_positive_number(timeout):
            raise ScenarioError(f"--timeout must be a positive number of seconds, got {timeout}", variable="--timeout")
        sc.simulation.call_timeout = timeout
    for item in names:
        if item == "auto":
            groups, why = isolation.automatic_groups(sc)
            if why is not None:
                print(f"warning: {why}", file=sys.stderr)
            pairs: Sequence[tuple[str, str | None]] = list(groups.items())
        else:
            pairs = isolation.isolate_option(item, sc.components, sc.file)
        for target, worker in pairs:
            sc.components[target].isolation = "process"
            sc.components[target].worker = worker


def _execute(system: Any, out: Path, progress: bool | None, pacer: Any = None, **options: Any) -> Any:
    """Run ``system`` (its isolated components in worker processes), watching in-process calls on a time limit."""
    from .execution import Execution, default_slave_factory

    factory = isolation.factory_for_system(system, default_slave_factory) or default_slave_factory
    execution = Execution(system, slave_factory=guard.traced(factory), progress=progress, pacer=pacer, **options)
    limit = system.scenario.simulation.call_timeout
    if limit is None or all(spec.isolation == "process" for spec in system.scenario.components.values()):
        return execution.run(out)
    with isolation.InProcessWatchdog(execution, limit):
        return execution.run(out)


# --------------------------------------------------------------------------- inspect, validate

def _add_inspect(sub: Any) -> None:
    i = sub.add_parser("inspect", help="table of an FMU's variables")
    i.add_argument("fmu", type=Path)
    i.set_defaults(handler=lambda args: _inspect(args.fmu))


def _binary_problem(path: Path, itf: Any) -> str | None:
    """Why the FMU cannot run here: no co-simulation interface, or what :func:`checks.archive_problem` finds."""
    if not itf.cosimulation:
        return "no co-simulation interface: the orchestrator runs co-simulation FMUs"
    return checks.archive_problem(path, itf.fmi_version, itf.model_identifier)


def _inspect(path: Path) -> int:
    itf = load_interface(path, cosimulation=False)
    print(f"{path}\n  model {itf.model_name}  FMI {itf.fmi_version}  GUID {itf.guid}  tool {itf.generation_tool}")
    problem = _binary_problem(path, itf)
    here = binary_name(itf.fmi_version, itf.model_identifier)
    print(f"  cannot run here: {problem}" if problem else f"  runs here: {here}")
    print(f"  direct-feedthrough dependencies declared: {'yes' if itf.declares_dependencies else 'no (assumed)'}")
    if itf.duplicate_names:
        print(f"  declared more than once (the last declaration listed and used): {', '.join(itf.duplicate_names)}")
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
        from . import preflight

        lines = preflight.inspect_lines(path)
    except Exception as exc:  # the run-time report is extra information; the table above stands
        lines = [f"  run time: not determined ({type(exc).__name__}: {exc})"]
    print("\n".join(lines))
    return EXIT_OK


def _add_validate(sub: Any) -> None:
    v = sub.add_parser("validate", help="check a scenario (all load-time checks) or an FMU")
    v.add_argument("path", type=Path)
    v.add_argument("--variant")
    v.add_argument("--strict", action="store_true",
                   help="FMU: fail on any problem fmpy's validator reports, or if it cannot run on this machine")
    _add_time_options(v)
    _add_loop_options(v)
    v.set_defaults(handler=lambda args: _validate(args.path, args.variant, args.strict, step=args.step,
                                                  stop=args.stop, **_loop_overrides(args)))


def _validate_fmu(path: Path, strict: bool) -> int:
    from fmpy.validation import validate_fmu

    checks.check_fmu_archive(path)
    itf = load_interface(path, cosimulation=False)
    problems = [f"fmpy validation: {pr}" for pr in validate_fmu(str(path))]
    if (problem := _binary_problem(path, itf)) is not None:
        # a valid FMU that cannot run on this machine (`run` refuses it): a warning, an error with --strict
        problems = [*problems, f"cannot run here: {problem}"]
    for pr in problems:
        print(f"{'error' if strict else 'warning'}: {path}: {pr}")
    print(f"{path}: {itf.model_name}, FMI {itf.fmi_version}, {len(itf.names('input'))} inputs, "
          f"{len(itf.names('output'))} outputs, {len(itf.names('parameter'))} parameters"
          + ("" if itf.declares_dependencies else "; output dependencies not declared (feedthrough assumed)"))
    return EXIT_INVALID if problems and strict else EXIT_OK


def _validate(path: Path, variant: str | None, strict: bool = False, **overrides: Any) -> int:
    if path.suffix.lower() == ".fmu":
        return _validate_fmu(path, strict)
    sc = load_any(path, variant, **overrides)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ScenarioWarning)
        system = build_system(sc, emit_warnings=False)
    variants = list(sc.variants) if variant is None else []  # without --variant: every variant too
    if variants:
        _validate_variants(path, variants, overrides)
    for w in system.warnings:
        print(f"warning: {printable(w)}")
    print(f"{sc.file}: OK: {len(system.instances)} components, {len(system.connections)} scalar connections, "
          f"{len(system.recorded)} recorded signals")
    print(f"  algorithm {system.algorithm}; Gauss-Seidel order: {' -> '.join(system.order)}")
    if system.delayed:
        print("  connections delayed by one step under Gauss-Seidel: " + ", ".join(str(c) for c in system.delayed))
    if variants:
        print(f"  variants checked: {', '.join(variants)}")
    return EXIT_OK


def _validate_variants(path: Path, variants: Sequence[str], overrides: Mapping[str, Any]) -> None:
    """Every variant of the scenario through the checks of a run (``validate`` without ``--variant``: a variant
    that does not load was found only by ``run --variant`` or ``compare``); the first failure is the error."""
    for v in variants:
        try:
            sc = load_any(path, v, **overrides)
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", ScenarioWarning)
                build_system(sc, emit_warnings=False)
        except ScenarioError as exc:
            raise ScenarioError(f"variant '{v}': {exc.detail}", file=exc.file or str(path), component=exc.component,
                                variable=exc.variable, suggestions=exc.suggestions) from exc


# --------------------------------------------------------------------------- export-ssp

def _add_export_ssp(sub: Any) -> None:
    e = sub.add_parser("export-ssp", help="export a scenario (with a variant) as an SSP 1.0 archive")
    e.add_argument("scenario", type=Path, help="scenario TOML, or SSP (.ssp, .ssd, a folder) or OSP XML as run takes")
    e.add_argument("--variant", help="apply a [variants.NAME] table first")
    _add_time_options(e)
    _add_value_options(e)
    e.add_argument("--out", type=Path, help="the .ssp file (default results/<scenario>[_<variant>].ssp)")
    e.add_argument("--ssv", action="store_true", help="parameter values in resources/<component>.ssv files")
    e.add_argument("--parameter-set", default="default", help="name of the parameter sets (default: default)")
    e.add_argument("--osp", type=Path, metavar="DIR",
                   help="also write DIR/OspSystemStructure.xml (libcosim) with the FMUs copied beside it")
    e.add_argument("--overwrite", action="store_true",
                   help="replace an existing --out file (and the files --osp writes) instead of refusing")
    e.set_defaults(handler=_export_ssp)


def _export_ssp(args: argparse.Namespace) -> int:
    sc = load_any(args.scenario, args.variant, set_values=_assignments(args),
                  step=args.step, stop=args.stop, seed=args.seed)
    out = args.out or _default_out(sc, args.variant).with_suffix(".ssp")
    from . import osp, ssp

    # both destinations are checked before any FMU is loaded and before anything is written
    ssp.check_ssp_destination(out, overwrite=args.overwrite)
    if args.osp is not None:
        osp.check_osp_destination(args.osp, sc, copy_fmus=True, overwrite=args.overwrite)
    system = build_system(sc, emit_warnings=False)
    exported = ssp.export_ssp(system, out, parameter_set=args.parameter_set, parameter_files=args.ssv,
                              overwrite=args.overwrite)
    print(f"{sc.name}: {len(system.instances)} components, {len(system.connections)} connections, step "
          f"{system.h:g} s, {system.t0:g}..{system.stop:g} s -> {exported.path}")
    print(f"  parameter set '{exported.parameter_set}' (ecos: --parameterSet {exported.parameter_set}); "
          "libcosim applies it by default")
    if args.osp is not None:
        print(f"  OSP system structure -> {osp.export_osp(system, args.osp, copy_fmus=True, overwrite=args.overwrite)}")
    return EXIT_OK


# --------------------------------------------------------------------------- compare, sweep

def _add_compare(sub: Any) -> None:
    p = sub.add_parser("compare", help="run every variant of a scenario and write a comparison report")
    p.add_argument("scenario", type=Path, help="scenario TOML, or SSP (.ssp, .ssd, a folder) or OSP XML as run takes")
    p.add_argument("--variants", help="comma-separated variant names (default: all of the file)")
    p.add_argument("--out", type=Path, default=None, help="output folder (default results/compare/NAME)")
    p.add_argument("--overwrite", action="store_true",
                   help="replace an earlier comparison's results in --out (only the files the project wrote)")
    _add_time_options(p)
    p.set_defaults(handler=_compare)


def _compare(args: argparse.Namespace) -> int:
    variants = [v.strip() for v in args.variants.split(",")] if args.variants is not None else None
    from . import compare

    # the output folder is checked, created and locked before any FMU is loaded (as run's); warnings are
    # printed as run prints them, one 'warning: ...' line each
    with realtime.warnings_as_lines():
        c = compare.compare_variants(args.scenario, variants, args.out, step=args.step, stop=args.stop,
                                     progress=None, overwrite=args.overwrite)
    print(f"report: {c.report}, {c.html}")
    for label, r in c.results.items():
        summary = ", ".join(f"{k}={compare.fmt_number(v)}" for k, v in r.metrics.items())
        print(f"  {label}: {r.status}; {summary}")
    return EXIT_OK if c.ok else EXIT_FAULT


def _add_sweep(sub: Any) -> None:
    p = sub.add_parser("sweep", help="run a parameter sweep / Monte-Carlo study on Dask")
    p.add_argument("sweep", type=Path, help="sweep TOML file")
    p.add_argument("--scheduler", help="address of an existing Dask scheduler (default: a local cluster)")
    p.add_argument("--workers", type=int, default=2, help="worker processes of the local cluster (default 2)")
    p.add_argument("--out", type=Path, default=None, help="output folder (default results/sweeps/NAME)")
    p.add_argument("--retry-failed", action="store_true", help="run the failed runs again")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--run-timeout", type=float, metavar="S",
                   help="wall-clock limit of one run, s: a run over it is killed and recorded as failed")
    p.set_defaults(handler=_sweep)


def _sweep(args: argparse.Namespace) -> int:
    from .checks import is_positive_number

    if args.run_timeout is not None and not is_positive_number(args.run_timeout):
        raise ScenarioError(f"--run-timeout must be a positive number of seconds, got {args.run_timeout}",
                            variable="--run-timeout")
    from . import plots, sweep

    spec = sweep.load_sweep(args.sweep)
    out = args.out or Path("results") / "sweeps" / spec.name
    try:
        frame = sweep.run_sweep(spec, out, scheduler=args.scheduler, workers=args.workers,
                                retry_failed=args.retry_failed, progress=not args.no_progress,
                                run_timeout=args.run_timeout)
    except sweep.SweepInterrupted as exc:
        print(f"error: {exc}", file=sys.stderr)
        return signals.exit_status()
    plots.sweep_summary_figure(frame, Path(out) / "summary.png")
    failed = frame[frame["status"] != "ok"]
    print(f"{len(frame)} runs ({len(failed)} failed) -> {out}/results.parquet, results.csv, summary.png")
    for _, row in failed.head(10).iterrows():
        print(f"  failed run {row['run_id']} ({row['variant']}): {str(row['error']).splitlines()[0]}")
    return EXIT_OK if failed.empty else EXIT_FAULT


# --------------------------------------------------------------------------- entry points

SUBCOMMANDS = (_add_run, _add_inspect, _add_validate, _add_export_ssp, _add_compare, _add_sweep)
COMMAND_NAMES = ("run", "inspect", "validate", "export-ssp", "compare", "sweep")
"""The name of each of :data:`SUBCOMMANDS`, in order."""


def parser(command: str | None = None) -> argparse.ArgumentParser:
    """The ``uuv-cosim`` argument parser with every sub-command, or with ``command``'s alone when it names one
    (what :func:`main` builds for a command line that starts with it: a run's start declares no other
    sub-command's options, ~2 ms; issue 13)."""
    p = argparse.ArgumentParser(prog="uuv-cosim", description="FMI co-simulation master on fmpy")
    alone = command in COMMAND_NAMES
    # alone, the usage line names every sub-command still, as argparse writes it for the full parser
    sub = p.add_subparsers(dest="command", required=True,
                           **({"metavar": "{" + ",".join(COMMAND_NAMES) + "}"} if alone else {}))
    for name, add in zip(COMMAND_NAMES, SUBCOMMANDS, strict=True):
        if not alone or name == command:
            add(sub)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``uuv-cosim``; returns the exit status (an invalid input prints one line, status 2)."""
    words = sys.argv[1:] if argv is None else list(argv)
    # the top-level parser has no option but -h: a command line naming a sub-command starts with its name
    args = parser(words[0] if words else None).parse_args(words)
    signals.install()  # SIGTERM (batch schedulers, timeout) is handled like SIGINT by every command
    try:
        with realtime.warnings_as_lines():  # every command's warnings one line each, loading included
            return int(args.handler(args))
    except ScenarioError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_INVALID
    except (OSError, RuntimeError) as exc:  # a path given that cannot be looked up: too long, a loop of links
        line = unusable_path(exc)
        if line is None:
            raise
        print(f"error: {line}", file=sys.stderr)
        return EXIT_INVALID


TRACEBACK_VARIABLE = "UUV_COSIM_TRACEBACK"
"""``UUV_COSIM_TRACEBACK=1``: an internal error prints its traceback before its one line."""


def _main_status() -> int:
    try:
        return main()
    except SystemExit as exc:  # argparse: --help (0) or a usage error (2)
        return exc.code if isinstance(exc.code, int) else EXIT_INVALID
    except KeyboardInterrupt:
        print(f"interrupted ({signals.signal_name()})", file=sys.stderr)
        return signals.exit_status()
    except Exception as exc:  # a defect of the command: one line (the traceback with UUV_COSIM_TRACEBACK=1)
        if os.environ.get(TRACEBACK_VARIABLE) == "1":
            import traceback

            traceback.print_exc()
        limit = machine_limit(exc)
        if limit is not None:
            print(f"error: {limit}", file=sys.stderr)
            return EXIT_FAULT
        text = " ".join(str(exc).split())[:500]
        print(f"error: internal error, {type(exc).__name__}{': ' + text if text else ''} (a defect of uuv-cosim; "
              f"{TRACEBACK_VARIABLE}=1 shows where)", file=sys.stderr)
        return EXIT_FAULT


class _ReaderMayLeave:
    """A standard stream whose reader may leave early (``uuv-cosim run ... | head -1``): the first write or flush
    that finds the pipe closed (``BrokenPipeError``; Python ignores SIGPIPE) points the descriptor at /dev/null,
    and the command goes on as if nothing happened: a run completes, writes its results and exits with its own
    status. Without this the summary's next line ended a finished run as an internal error (exit 1); the same for
    a descriptor an in-process FMU closed (``os.close(1)``: EBADF). What it
    writes is :func:`~orchestration.errors.terminal_safe` (an FMU's text cannot drive the terminal)."""

    def __init__(self, stream: TextIO) -> None:
        self._stream = stream
        self._gone = False
        self._identity = self._descriptor()

    def _descriptor(self) -> tuple[int, int] | None:
        """(device, inode) of the stream's descriptor now; None when closed."""
        try:
            st = os.fstat(self._stream.fileno())
        except (OSError, ValueError):
            return None
        return st.st_dev, st.st_ino

    def _elsewhere(self) -> bool:
        """The descriptor was closed under the stream, and maybe reused by a file the command opened since (an
        in-process FMU's ``os.close(1)``; the results' CSV took descriptor 1): write nothing more to it."""
        if self._gone or self._descriptor() != self._identity:
            self._gone = True
        return self._gone

    def write(self, text: str) -> int:
        if self._elsewhere():
            return len(text)
        try:
            return self._stream.write(terminal_safe(text))
        except OSError as exc:
            self._reader_gone(exc)
            return len(text)

    def flush(self) -> None:
        if self._elsewhere():
            return
        try:
            self._stream.flush()
        except OSError as exc:
            self._reader_gone(exc)

    def _reader_gone(self, exc: OSError) -> None:
        """The reader left (EPIPE), or an in-process FMU closed the descriptor (EBADF): /dev/null from now on."""
        import errno

        if not isinstance(exc, BrokenPipeError) and exc.errno != errno.EBADF:
            raise exc
        null = os.open(os.devnull, os.O_WRONLY)  # the descriptor kept taken: no file the command opens gets it
        try:
            os.dup2(null, self._stream.fileno())
        finally:
            os.close(null)
        with contextlib.suppress(OSError, ValueError):
            self._stream.flush()  # what was buffered goes to /dev/null now
        self._gone = True

    def __getattr__(self, name: str) -> Any:
        return getattr(self._stream, name)


def _standard_descriptors() -> None:
    """Open /dev/null on any of descriptors 0-2 the command was started without (``uuv-cosim run ... >&-``), so
    that no file the command opens later becomes its standard output and nothing it prints fails; and let the
    readers of standard output and error leave early (:class:`_ReaderMayLeave`)."""
    for fd in (0, 1, 2):
        try:
            os.fstat(fd)
        except OSError:
            os.open(os.devnull, os.O_RDWR)  # the lowest free descriptor: this one
    # Python set the streams of closed descriptors to None; they write to /dev/null now
    if sys.stdout is None:
        sys.stdout = open(1, "w", closefd=False)  # noqa: SIM115 (the process's stream, never closed)
    if sys.stderr is None:
        sys.stderr = open(2, "w", closefd=False)  # noqa: SIM115
    for stream in (sys.stdout, sys.stderr):  # a terminal that cannot show a name (PYTHONIOENCODING=ascii): escaped
        with contextlib.suppress(AttributeError, ValueError, OSError):
            stream.reconfigure(errors="backslashreplace")  # type: ignore[union-attr]
    if not isinstance(sys.stdout, _ReaderMayLeave):
        sys.stdout = _ReaderMayLeave(sys.stdout)
    if not isinstance(sys.stderr, _ReaderMayLeave):
        sys.stderr = _ReaderMayLeave(sys.stderr)


def _in_utf8_mode() -> None:
    """Start again in Python's UTF-8 mode (``-X utf8``) under a locale that is not UTF-8 (``PYTHONUTF8=0 LC_ALL=C``,
    ``LANG=en_US.ISO-8859-1``): the project's files are UTF-8 whatever the locale, and so must be the names of
    files and arguments (a non-ASCII component name wrote no results, ``--set véhicule.x=1`` was refused).
    Python's own UTF-8 mode covers the plain C and POSIX locales already; nothing happens in a UTF-8 locale."""
    import locale

    if sys.flags.utf8_mode or locale.getencoding().lower().replace("-", "") == "utf8":
        return
    os.environ["PYTHONUTF8"] = "1"  # and so the processes it starts (a sweep's runs, exec-started workers)
    with contextlib.suppress(OSError, AttributeError, ValueError):  # no way to start again: on as it is
        os.execv(sys.executable, [sys.executable, "-X", "utf8", *sys.orig_argv[1:]])


def entry() -> None:
    """The ``uuv-cosim`` program: :func:`main` under the guard (:mod:`orchestration.guard`: a run killed
    by an in-process FMU is reported, naming it), then :func:`~orchestration.process_exit.exit_process`."""
    _in_utf8_mode()
    _one_blas_thread()
    _matplotlib_home()
    _standard_descriptors()
    status = EXIT_INVALID
    try:
        problem = _startup_problem()
        if problem is not None:
            print(f"error: {problem}", file=sys.stderr)
        else:
            status = guard.run_guarded(_main_status, exit_process)
    finally:
        exit_process(status, hosted_fmus=not guard.guarding())


def _one_blas_thread() -> None:
    """One BLAS thread unless the user chose, as in a sweep's runs (issue 13; :mod:`.program`, which sets it before
    numpy loads when ``uuv-cosim`` starts). Here, after numpy, for ``python -m orchestration.cli`` and callers of
    :func:`entry`: the variables reach the BLAS loaded from now on (scipy's), threadpoolctl the loaded one."""
    if program.one_blas_thread_by_default():
        placement.one_blas_thread()


def _matplotlib_home() -> None:
    """A home for matplotlib's configuration and font cache when the user's cannot be written (HOME unset, read-only
    or missing: containers, CI): a folder of this user's in the temporary folder, kept between commands. Otherwise
    matplotlib printed two lines without ``warning:`` on every run and rebuilt its font cache each time (+0.9 s)."""
    if os.environ.get("MPLCONFIGDIR"):
        return
    xdg = os.environ.get("XDG_CONFIG_HOME")
    try:
        home = Path(xdg) if xdg else Path.home()
        config = (home if xdg else home / ".config") / "matplotlib"
        if home.is_dir():  # (a home that does not exist is never created)
            config.mkdir(parents=True, exist_ok=True)  # as matplotlib would
            if os.access(config, os.W_OK | os.X_OK):
                return
    except (OSError, RuntimeError):  # (no home to be found)
        pass
    import tempfile

    home = Path(tempfile.gettempdir()) / f"uuv-cosim-matplotlib-{os.getuid()}"
    try:
        home.mkdir(mode=0o700, exist_ok=True)
        st = home.lstat()
        if st.st_uid == os.getuid() and not st.st_mode & 0o022 and home.is_dir() and not home.is_symlink():
            os.environ["MPLCONFIGDIR"] = str(home)  # (another user's, or open to others: matplotlib's own way)
    except OSError:
        pass


def _startup_problem() -> str | None:
    """What stops every command before it starts, in one line: the current directory deleted (fmpy and relative
    paths need it: every FMU then failed to load, naming no file), a project switch in the environment with a
    value not one of its own (:func:`orchestration.guard.check_environment`)."""
    try:
        os.getcwd()
    except OSError as exc:
        return (f"the current directory cannot be used ({os.strerror(exc.errno or 0)}: deleted while the shell was "
                "in it?); change to another directory")
    try:
        guard.check_environment()
    except ScenarioError as exc:
        return str(exc)
    return None


if __name__ == "__main__":
    entry()

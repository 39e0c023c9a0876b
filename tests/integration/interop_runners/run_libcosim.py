"""Run an SSP (or an OspSystemStructure.xml) in libcosim through libcosimpy and write the trajectory as CSV.

usage: python run_libcosim.py CONFIG STEP STOP OUT.csv comp.var [comp.var ...]

CONFIG is an ``.ssp`` archive, an ``.ssd`` file, a folder holding ``SystemStructure.ssd`` or an
``OspSystemStructure.xml``. The base step (s) is passed to libcosim explicitly (it overrides the
OSP annotation). A time-series observer records every named Real or Integer variable at every
communication point from ``t = 0`` (after initialisation, step 0) to STOP (a simulator with a
step size hint of ``m`` base steps is sampled every ``m`` steps and held in between); the CSV has a
header ``time,comp.var,...`` and one row per base step. Runs in its own process (started by the tests)
so that the FMUs' environment and any crash of the native library stay outside pytest.
Exit status 0 on success, 3 when libcosim reports a failure.
"""

from __future__ import annotations

import csv
import sys
from pathlib import Path

from _scratch import exit_clean, scratch

NS_PER_S = 1_000_000_000


def _samples(observer: object, index: int, vr: int, count: int, integer: bool = False
             ) -> tuple[list[int], list[int], list[float]]:
    """(times in ns, step numbers, values) of the first ``count`` samples of a time-series observer.

    Calls ``cosim_observer_slave_get_real_samples`` directly: libcosimpy 0.0.6's wrapper trims
    its result by the number of step numbers equal to 0, and the initial sample has step 0, so it
    drops the last sample.
    """
    from ctypes import POINTER, c_double, c_int, c_int64, c_size_t, c_uint32

    from libcosimpy._internal import libcosimc, wrap_function
    from libcosimpy.CosimObserver import CosimObserver

    ctype = c_int if integer else c_double
    times, steps, values = (c_int64 * count)(), (c_int64 * count)(), (ctype * count)()
    kind = "integer" if integer else "real"
    get = wrap_function(lib=libcosimc(), funcname=f"cosim_observer_slave_get_{kind}_samples",
                        argtypes=[POINTER(CosimObserver), c_int, c_uint32, c_int64, c_size_t, ctype * count,
                                  c_int64 * count, c_int64 * count], restype=c_int64)
    n = get(observer.ptr(), index, vr, 0, count, values, steps, times)
    if n < 0:
        raise RuntimeError(f"cosim_observer_slave_get_real_samples failed for slave {index}, reference {vr}")
    return list(times[:n]), list(steps[:n]), list(values[:n])


def main(argv: list[str]) -> int:
    with scratch() as folder:  # libcosim's FMU copies go there and are removed with it
        status = run(argv)
        exit_clean(folder, status)
    return status


def run(argv: list[str]) -> int:
    """The run (see the module docstring); returns the exit status."""
    config, step, stop, out, names = argv[0], float(argv[1]), float(argv[2]), argv[3], argv[4:]
    from libcosimpy.CosimEnums import CosimVariableType
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    log_output_level(CosimLogLevel.WARNING)
    step_ns = round(step * NS_PER_S)
    n_steps = round(stop / step)
    if Path(config).name.endswith(".xml"):
        execution = CosimExecution.from_osp_config_file(str(config))
    else:
        execution = CosimExecution.from_ssp_file(str(config), step_size=step_ns)
    slaves = {info.name.decode(): info.index for info in execution.slave_infos()}
    observer = CosimObserver.create_time_series(buffer_size=n_steps + 10)
    execution.add_observer(observer)
    refs = []
    for name in names:
        comp, _, var = name.partition(".")
        index = slaves[comp]
        desc = {v.name.decode(): v for v in execution.slave_variables(index)}[var]
        kind = CosimVariableType(desc.type)
        if kind not in (CosimVariableType.REAL, CosimVariableType.INTEGER):
            print(f"{name}: only Real and Integer variables can be recorded, it is {kind.name}", file=sys.stderr)
            return 3
        refs.append((index, desc.reference, kind is CosimVariableType.INTEGER))
        observer.start_time_series(index, desc.reference, kind)
    if not execution.simulate_until(n_steps * step_ns):
        print(f"libcosim failed: {execution.status()}", file=sys.stderr)
        return 3
    columns = []
    for index, vr, integer in refs:
        _t_ns, steps, values = _samples(observer, index, vr, n_steps + 1, integer)
        if not steps or steps[0] != 0 or steps != sorted(steps) or steps[-1] != n_steps:
            print(f"libcosim returned steps {steps[:3]}...{steps[-3:]} for {index}:{vr}, expected 0..{n_steps}",
                  file=sys.stderr)
            return 3
        # a simulator with a step size hint of m base steps is sampled every m steps; between its
        # samples its output is held: fill every base step with the last sample at or before it
        at = dict(zip(steps, values, strict=True))
        column, last = [], values[0]
        for k in range(n_steps + 1):
            last = at.get(k, last)
            column.append(last)
        columns.append(column)
    times = [k * step_ns / NS_PER_S for k in range(n_steps + 1)]
    with open(out, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["time", *names])
        for i, t in enumerate(times):
            w.writerow([repr(t), *(repr(col[i]) for col in columns)])
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))

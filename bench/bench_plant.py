"""Cost of one 10 ms plant step: in process (PlantSimulator.step) and through FMI (UUVPlant.fmu via fmpy).

Usage: python bench/bench_plant.py [--steps N] [--repeats R]

Both paths integrate the same 10 ms with 10 RK4 sub-steps (max_step 1 ms) from a hover state with
slightly varying rotor commands. The FMI path does what a master does per step: one batched setReal
(10 inputs), doStep, one batched getReal (16 outputs). Reported: medians over repeated runs of the
time per step, and their difference, the FMI overhead. Writes the "Plant step" section of
docs/benchmarks.md (between <!-- bench:plant --> markers), leaving the other sections alone.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np
from _report import machine, write_section
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

from components.integrators import PlantSimulator
from components.params import vehicle_params
from components.plant import hover_state
from fmus.build import build_fmu

H = 0.01
INPUTS = [f"omega[{i}]" for i in range(1, 5)] + [f"force[{i}]" for i in range(1, 4)] + \
         [f"torque[{i}]" for i in range(1, 4)]
OUTPUTS = ["x", "y", "z", "phi", "theta", "psi", "u", "v", "w", "p", "q", "r"] + \
          [f"omega_applied[{i}]" for i in range(1, 5)]


def command_table(steps: int) -> np.ndarray:
    """(steps, 10) inputs: hover ± 0.05 rad/s on the rotors, no external force or torque (seeded)."""
    rng = np.random.default_rng(0)
    table = np.zeros((steps, 10))
    table[:, 0:4] = vehicle_params().hover_omega + rng.uniform(-0.05, 0.05, (steps, 4))
    return table


def in_process(table: np.ndarray) -> float:
    """Seconds per step of PlantSimulator.step over the whole table."""
    sim = PlantSimulator(vehicle_params(), None, x0=hover_state(), max_step=1e-3)
    start = time.perf_counter()
    for u in table:
        sim.step(H, u[0:4], u[4:7], u[7:10])
    return (time.perf_counter() - start) / len(table)


def through_fmi(fmu: FMU2Slave, in_vrs: list[int], out_vrs: list[int], table: np.ndarray) -> float:
    """Seconds per step of setReal + doStep + getReal over the whole table (fresh initialised instance)."""
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    rows = table.tolist()
    start = time.perf_counter()
    for k, u in enumerate(rows):
        fmu.setReal(in_vrs, u)
        fmu.doStep(k * H, H)
        fmu.getReal(out_vrs)
    elapsed = (time.perf_counter() - start) / len(rows)
    fmu.terminate()
    fmu.freeInstance()
    return elapsed


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=500, help="steps per run (default 500)")
    parser.add_argument("--repeats", type=int, default=7, help="runs per path (default 7)")
    args = parser.parse_args()

    path = build_fmu("UUVPlant")
    unzip = extract(str(path))
    md = read_model_description(unzip)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    in_vrs, out_vrs = [vr[n] for n in INPUTS], [vr[n] for n in OUTPUTS]
    table = command_table(args.steps)

    in_process(table[:20])  # warm-up of both paths
    through_fmi(FMU2Slave(guid=md.guid, unzipDirectory=unzip, modelIdentifier="UUVPlant", instanceName="warm"),
                in_vrs, out_vrs, table[:20])
    direct, fmi = [], []
    for r in range(args.repeats):
        direct.append(in_process(table))
        fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzip, modelIdentifier="UUVPlant", instanceName=f"bench{r}")
        fmi.append(through_fmi(fmu, in_vrs, out_vrs, table))
    t_direct, t_fmi = statistics.median(direct), statistics.median(fmi)

    body = "\n".join([
        "## Plant step",
        "",
        "`bench/bench_plant.py`: one 10 ms step of the plant (10 RK4 sub-steps, table1, rigid body),",
        f"median of {args.repeats} runs of {args.steps} steps each.",
        f"Machine: {machine()}.",
        "",
        "| path | time per 10 ms step | ratio |",
        "|---|---|---|",
        f"| in process: `PlantSimulator.step` | {t_direct * 1e6:.0f} µs | 1.00 |",
        f"| through FMI: fmpy `setReal` (10) + `doStep` + `getReal` (16) on UUVPlant.fmu "
        f"| {t_fmi * 1e6:.0f} µs | {t_fmi / t_direct:.2f} |",
        f"| FMI overhead (difference) | {(t_fmi - t_direct) * 1e6:.0f} µs | |",
        "",
        f"Spread (min-max over runs): in process {min(direct) * 1e6:.0f}-{max(direct) * 1e6:.0f} µs, "
        f"FMI {min(fmi) * 1e6:.0f}-{max(fmi) * 1e6:.0f} µs.",
    ])
    write_section("plant", body)
    print(body)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""Monte Carlo campaign throughput: the same encounters serially and on a 2-worker Dask
LocalCluster (one process per core), and whether the rows are identical.

    .venv/bin/python benchmarks/montecarlo.py [--runs 48]

Last line: ``serial_encounters_per_s=<f> dask_encounters_per_s=<f> speedup=<f>
identical=<true|false>`` (target: speedup ≥ 1.6 on 2 cores, identical = true). The cluster
is started before the clock (≈ 2 s, printed); loading the solver and kernels on each
worker is inside it.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from dask.distributed import LocalCluster

from spherical_vpc_ros.sim.encounters import EncounterModel
from spherical_vpc_ros.sim.montecarlo import run_campaign, same_outcomes
from spherical_vpc_ros.sim.report import default_encounter_model


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--runs", type=int, default=48)
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    model = EncounterModel.from_yaml(default_encounter_model())
    with tempfile.TemporaryDirectory() as tmp:
        start = time.perf_counter()
        serial = run_campaign(
            model, args.runs, Path(tmp) / "serial", scheduler="serial", progress=False
        )
        serial_s = time.perf_counter() - start
        start = time.perf_counter()
        with LocalCluster(
            n_workers=args.workers, threads_per_worker=1, dashboard_address=None
        ) as cluster:
            print(
                f"LocalCluster with {args.workers} workers up in "
                f"{time.perf_counter() - start:.1f} s"
            )
            start = time.perf_counter()
            parallel = run_campaign(
                model,
                args.runs,
                Path(tmp) / "dask",
                scheduler=cluster.scheduler_address,
                batch_size=4,
                progress=False,
            )
            dask_s = time.perf_counter() - start
    identical = same_outcomes(serial, parallel)
    serial_rate, dask_rate = args.runs / serial_s, args.runs / dask_s
    print(f"serial: {args.runs} encounters in {serial_s:.1f} s; dask: in {dask_s:.1f} s")
    print(
        f"serial_encounters_per_s={serial_rate:.2f} dask_encounters_per_s={dask_rate:.2f} "
        f"speedup={dask_rate / serial_rate:.2f} identical={str(identical).lower()}"
    )


if __name__ == "__main__":
    main()

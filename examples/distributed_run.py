"""A distributed run: the night of 2026-12-24 on two local dask workers, in chunks; the same
stack, bit for bit, as a run in one process.

    .venv/bin/python examples/distributed_run.py [--out DIR] [--small]
"""
import pathlib

import numpy as np

import geoillum
from geoillum import distributed
from geoillum.config import validate_mapping
from geoillum.pipeline.job import run_job

from _common import arguments, dem_spec

args = arguments(__doc__.splitlines()[0])
out = pathlib.Path(args.out).resolve()


def config(name):
    return validate_mapping({"dem": dem_spec(args.small), "times": {"night_of": "2026-12-24", "step": "3h"},
                             "scene": {"preset": "planning"}, "output": {"path": str(out / name)}})


if __name__ == "__main__":
    with distributed.local_cluster(2) as cluster:
        from dask.distributed import Client

        with Client(cluster) as client:
            distributed.run_distributed(config("distributed.exr"), scheduler=client, chunk=64, progress=False)
    run_job(config("in_process.exr"), progress=False)
    a, b = geoillum.open_stack(out / "distributed.exr"), geoillum.open_stack(out / "in_process.exr")
    same = all(np.array_equal(a[v].values, b[v].values, equal_nan=True) for v in a.data_vars)
    print(f"two workers, {a.sizes['time']} timesteps: {'bit-identical to' if same else 'DIFFERENT from'} one process")

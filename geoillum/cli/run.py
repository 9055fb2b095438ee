"""``geoillum run`` and ``geoillum validate``: the batch raster job from a YAML config."""
from __future__ import annotations



def add_parser(sub):
    p = sub.add_parser("run", help="run a batch job from a YAML config",
                       description="Light a DEM at every timestep of a YAML config; write an EXR stack.")
    p.add_argument("config", metavar="CONFIG.yaml")
    p.add_argument("--dry-run", action="store_true", help="print the stage plan per timestep and stop")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--scheduler", default=None, help="run on dask.distributed: local:N or tcp://HOST:PORT")
    p.set_defaults(func=run)
    v = sub.add_parser("validate", help="check a YAML config without running it",
                       description="Report every problem of a config at once (key path and line), then stop.")
    v.add_argument("config", metavar="CONFIG.yaml")
    v.set_defaults(func=validate)
    return p


def run(args) -> int:
    from ..config import load_config
    from ..pipeline.job import run_job

    cfg = load_config(args.config)
    if args.scheduler:
        from ..distributed import run_distributed

        summary = run_distributed(cfg, scheduler=args.scheduler, progress=not args.no_progress,
                                  dry_run=args.dry_run)
    else:
        summary = run_job(cfg, dry_run=args.dry_run, progress=not args.no_progress)
    if args.dry_run:
        print(summary.plan.describe())
        return 0
    print(summary.text())
    return 0


def validate(args) -> int:
    from ..config import describe, load_config

    from ..io import safety

    cfg = load_config(args.config)
    print(describe(cfg))
    # the file-safety rule on the paths known without the DEM (a run checks every file it writes)
    for note in safety.check_targets(cfg, safety.run_targets(cfg)):
        print(f"note: {note}")
    print(f"{args.config}: OK")
    return 0

"""What accuracy costs in time: the air-mass and atmosphere knobs against their references,
beside their time, measured here and now (the full study: `geoillum accuracy`).

    .venv/bin/python examples/accuracy_tradeoff.py [--out DIR] [--small]
"""
import pathlib

from geoillum.accuracy import markdown, run_study

from _common import arguments

args = arguments(__doc__.splitlines()[0])
out = pathlib.Path(args.out).resolve()
out.mkdir(parents=True, exist_ok=True)
study = run_study(quick=True, families=["air mass"] if args.small else ["air mass", "atmosphere", "moon"])
text = markdown(study)
(out / "accuracy_tradeoff.md").write_text(text)
for r in study.rows:
    print(f"{r.family:10s} {r.knob:40s} {r.metric} {r.error:.3g} {r.error_unit}  {r.seconds:.3g} s per {r.time_unit}")

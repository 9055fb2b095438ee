"""The night summary's darkest windows and dark-part statistics, checked against the stack's own
timesteps read back and worked out here cell by cell in plain Python (the longest run of
consecutive timesteps below each threshold; min/mean/max over the timesteps with the Sun below
−18° at the tile centre)."""
from __future__ import annotations

import numpy as np

import geoillum
from geoillum.config import validate_mapping
from geoillum.pipeline.job import durations_h, run_job


def test_darkest_windows_and_the_dark_part(tmp_path):
    cfg = validate_mapping({
        "dem": {"path": "builtin:jacksboro", "bbox": [-84.30, 36.55, -84.27, 36.58]},
        "times": {"start": "2026-12-24T22:00:00Z", "end": "2026-12-25T12:00:00Z", "step": "1h"},
        "scene": {"preset": "planning", "terrain": {"shadows": True}},
        "output": {"path": str(tmp_path / "n.exr"), "summary": {"thresholds_lux": [0.01, 0.1]}}})
    run_job(cfg, progress=False)
    ds = geoillum.open_stack(tmp_path / "n.exr")
    total = ds["total.lux"].values.astype(np.float64)  # (time, y, x)
    minutes = (ds["julian_date"].values - ds["julian_date"].values[0]) * 1440.0
    hours = durations_h(ds["julian_date"].values)
    dark = ds["sun_altitude_deg"].values < -18.0
    assert dark.any() and not dark.all()
    dmean = (total[dark] * hours[dark, None, None]).sum(axis=0) / hours[dark].sum()
    np.testing.assert_allclose(ds["summary.total.lux.dark_mean"].values, dmean, rtol=1e-5)
    np.testing.assert_allclose(ds["summary.total.lux.dark_min"].values, total[dark].min(axis=0), rtol=1e-6)
    np.testing.assert_allclose(ds["summary.total.lux.dark_max"].values, total[dark].max(axis=0), rtol=1e-6)
    from geoillum.io.cf import units_for

    assert np.isfinite(ds["summary.darkest_below_0.1lux.hours"].values).any()
    assert [units_for(n) for n in ("summary.total.lux.dark_min", "summary.darkest_below_0.1lux.hours",
                                   "summary.darkest_below_0.1lux.start_min")] == ["lux", "h", "min"]
    for thr in (0.01, 0.1):
        name = f"summary.darkest_below_{thr:g}lux"
        ny, nx = total.shape[1:]
        for i in range(0, ny, 7):
            for j in range(0, nx, 7):
                best, run, start = (0.0, None, None), 0.0, None
                for k in range(total.shape[0]):
                    if total[k, i, j] < thr:
                        start = minutes[k] if start is None else start
                        run += hours[k]
                        if run > best[0]:
                            best = (run, start, minutes[k])
                    else:
                        run, start = 0.0, None
                got = (ds[f"{name}.hours"].values[i, j], ds[f"{name}.start_min"].values[i, j],
                       ds[f"{name}.end_min"].values[i, j])
                if best[1] is None:
                    assert np.all(np.isnan(got)), (thr, i, j, got)
                else:
                    np.testing.assert_allclose(got, best, rtol=1e-5, atol=1e-3, err_msg=f"{thr} {i} {j}")

"""The almanac (geoillum.astro.almanac, ``geoillum almanac``) against Skyfield's almanac with JPL
DE421: 1 200 random place-days 1960–2040, 10 % of them at |lat| 60–89° (polar days and nights,
grazing Suns and Moons), the reference built by ``tests/build_almanac_reference.py``.

* every event Skyfield finds is found, and no other (same kind, within 30 min);
* Sun events within 1 min, Moon events within 2 min at the 99th percentile;
* every event, grazing ones included, within the model's own position accuracy: at Skyfield's
  instant the body's altitude is within 0.03° (Sun) / 0.3° (Moon) of the event's level (a grazing
  event's time is ill-conditioned: a small altitude error moves it by minutes).

Run as a script for the figures: ``.venv/bin/python tests/test_almanac.py``.
"""
from __future__ import annotations

import json
import pathlib

import numpy as np
import pytest

from geoillum.astro import almanac as al

DATA = pathlib.Path(__file__).resolve().parent / "data" / "almanac_reference.npz"
P99_MIN = {"sun": 1.0, "moon": 2.0}  #: the issue's accuracy per body [min]
LEVEL_DEG = {"sun": 0.03, "moon": 0.3}  #: the ephemeris's accuracy (test_ephemeris_de421: p99 0.014° / 0.14°)
MATCH_MIN = 30.0


def compare():
    z = np.load(DATA)
    kinds = [k for k in z.files if "." in k]
    errs = {k: [] for k in kinds}
    level = {k: [] for k in kinds}
    missing, extra = {k: 0 for k in kinds}, {k: 0 for k in kinds}
    for i in range(len(z["jd0"])):
        lat, lon, jd0 = float(z["lat"][i]), float(z["lon"][i]), float(z["jd0"][i])
        ours = al.find_events(lat, lon, jd0 - 0.05, jd0 + 1.05)
        for k in kinds:
            ref = z[k][i][np.isfinite(z[k][i])]
            o = ours[k]
            for r in ref:
                d = np.min(np.abs(o - r)) * 1440.0 if o.size else np.inf
                if d > MATCH_MIN:
                    missing[k] += 1
                else:
                    errs[k].append(d)
            if ref.size:
                level[k] += list(np.abs(al._value(k, al._tracks(ref, lat, lon, 0.0))))
            inside = o[(o >= jd0 + 0.01) & (o < jd0 + 0.99)]
            extra[k] += int(sum(ref.size == 0 or np.min(np.abs(ref - t)) * 1440.0 > MATCH_MIN for t in inside))
    return kinds, errs, level, missing, extra


@pytest.fixture(scope="module")
def compared():
    return compare()


def test_every_event_found_and_no_other(compared):
    kinds, _, _, missing, extra = compared
    assert sum(missing.values()) == 0 and sum(extra.values()) == 0, (missing, extra)


@pytest.mark.parametrize("body", ["sun", "moon"])
def test_event_times_within_a_minute_for_the_sun_two_for_the_moon(compared, body):
    kinds, errs, level, _, _ = compared
    for k in (k for k in kinds if k.startswith(body)):
        e = np.array(errs[k])
        assert e.size > 900, k
        assert np.percentile(e, 99) <= P99_MIN[body], (k, np.percentile(e, [50, 99]), e.max())
        # transits are well conditioned everywhere: within the limit at every place-day
        if k.endswith("transit"):
            assert e.max() <= P99_MIN[body], (k, e.max())
        # grazing events too, in the altitude they are defined by
        assert max(level[k]) <= LEVEL_DEG[body], (k, max(level[k]))


def test_polar_day_and_night_are_flagged():
    summer = al.events(78.2, 15.6, 2461212.5, days=1)[0]  # Longyearbyen, 2026-06-21
    winter = al.events(78.2, 15.6, 2461395.5, days=1)[0]  # 2026-12-21
    assert summer.sun_always_up and not summer.events["sun.rise"] and not summer.events["sun.set"]
    assert winter.sun_always_down and not winter.events["sun.civil_begin"]
    assert summer.events["sun.transit"] and winter.events["sun.transit"]  # the Sun transits all the same


def test_the_cli_prints_json_with_utc_and_local_times(capsys):
    from geoillum.cli import main

    assert main(["almanac", "--lat", "36.6", "--lon", "-84.2", "--date", "2026-12-24", "--days", "2",
                 "--utc-offset", "-5", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert [d["date"] for d in doc["days"]] == ["2026-12-24", "2026-12-25"]
    rise = doc["days"][0]["events"]["sun.rise"][0]
    assert rise["utc"].startswith("2026-12-24T12:") and rise["local"].startswith("2026-12-24T07:")
    # the same instant as the library gives for that local day
    jd = al.events(36.6, -84.2, 2461398.5 + 5 / 24, days=1)[0].events["sun.rise"][0]
    from geoillum.astro.timescale import jd_to_iso

    assert rise["utc"] == jd_to_iso(jd)


@pytest.mark.parametrize("argv, key", [(["--lat", "91"], "--lat"), (["--lon", "400"], "--lon"),
                                       (["--date", "2026-13-01"], "--date"), (["--days", "0"], "--days")])
def test_bad_arguments_exit_2_naming_the_argument(argv, key, capsys):
    from geoillum.cli import main

    args = {"--lat": "10", "--lon": "10", "--date": "2026-01-01"}
    args.update(dict(zip(argv[::2], argv[1::2])))
    rc = main(["almanac", *[x for kv in args.items() for x in kv]])
    assert rc == 2 and key in capsys.readouterr().err


if __name__ == "__main__":
    kinds, errs, level, missing, extra = compare()
    for k in kinds:
        e = np.array(errs[k])
        print(f"{k:24s} n={e.size:5d}  p50 {np.percentile(e, 50):.3f}  p99 {np.percentile(e, 99):.3f}  "
              f"max {e.max():.3f} min;  altitude at the reference time ≤ {max(level[k]):.4f}°;  "
              f"missing {missing[k]}, extra {extra[k]}")

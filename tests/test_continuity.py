"""Every light term is continuous across its model's breakpoints (issue 13, deliverable 5).

A model may end at an altitude (urban2013's twilight at −18°, the Sun's direct beam at the
horizon) or switch pieces there (the Explanatory Supplement's log-cubic rows, the day sky /
twilight junction at 0°, Allen's phase-law table), but the total on the ground must not
jump there.  A jump does not shrink with the step; a continuous term's change does.  So at
each breakpoint b the relative change of the horizontal ``total_horizontal_lux`` of
:func:`geoillum.pipeline.point.evaluate` between b − δ and b + δ is measured at δ = 1e-5 and at
δ = 1e-8 (degrees of altitude, or of phase angle): a continuous total changes ~1000× less
at the small step (and at most :data:`SHRINK` times as much); a step does not shrink at
all.  The old urban2013 twilight (6.4e-4 lx → 0 at −18°: ``total.lux`` ×1.8 with the
airglow background) changed by 44 % at both steps; its rows met with steps of 0.001–0.004
dex at −12°, −5°, −0.8°, and the twilight met the Circular's day sky with a 0.0011 dex
step at 0°.

The breakpoints are read from the models' own tables (:data:`geoillum.light.usno.SUN_LOG_POLYNOMIALS`,
:data:`~geoillum.light.usno.MOON_LOG_POLYNOMIALS`, Allen's phase-law nodes in
:mod:`geoillum.light.moonmag`), plus −18° (the twilight's end), −1° (Kasten's m = 500 below it),
−5/6° (Circular 171's REFR switch), 0° (the horizon) and the phase angles of Eq. 13
(O_ef at 7°) and the clamps of Eq. 11–12.  :mod:`geoillum.light.nightsky` has no breakpoint: its
models are constants in altitude (its Gauss–Legendre nodes are quadrature abscissae).

The altitudes are set directly (the directions of :func:`geoillum.pipeline.point.local_sky` replaced by
the test's), so the sweep reaches 1e-8°; everything else — the scene's models, the Moon's
phase (replaced too for the phase sweep), the total — is the point chain's own.  Each preset
× twilight × Sun × Moon × stars model, random atmospheres and dates 1950–2050.
"""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from geoillum.light import moonmag, usno
from geoillum.pipeline import point
from geoillum.astro.ephemeris import LocalSky, SourceDirection, compute_ephemeris
from geoillum.config.scene import resolve_scene
from geoillum.astro.timescale import julian_date

JD_1950 = float(julian_date(1950, 1, 1))
JD_2050 = float(julian_date(2050, 12, 31))
STEPS = (1e-5, 1e-8)  #: δ, the half-distance between the neighbouring altitudes [deg]
#: a continuous total changes at δ = 1e-8 by at most this fraction of its change at 1e-5
#: (1e-3 where it is differentiable; a square-root cusp would give 0.03; a step gives 1)
SHRINK = 0.1
NOISE = 1e-9  #: relative change below which a total counts as unchanged (float64 rounding)
#: ... and at the new-Moon clamp of Eq. 11–12 (φ = π − 1e-4 rad): F(φ) = 1 − sin(φ/2)·tan(φ/2)·
#: ln(1/tan(φ/4)) is ~1e-9 there, the difference of two numbers near 1 with tan(φ/2) ≈ 2e4
#: ill-conditioned: the paper's Moon carries a rounding noise of up to ~1e-7 of itself, at any step
NEW_MOON_NOISE = 1e-6

def _inside(breaks):
    return sorted(b for b in breaks if abs(b) < 90.0)  # ±90° ends no model: nothing lies beyond


SUN_BREAKS = _inside({-18.0, -1.0, -5.0 / 6.0, 0.0} | {float(b) for row in usno.SUN_LOG_POLYNOMIALS for b in row[:2]})
MOON_BREAKS = _inside({-1.0, -5.0 / 6.0, 0.0} | {float(b) for row in usno.MOON_LOG_POLYNOMIALS for b in row[:2]})
PHASE_BREAKS = sorted({float(p) for p in moonmag._ALLEN_PHASE_DEG} | {moonmag.OPPOSITION_LIMIT_DEG, 7.0}
                      | {float(np.degrees(1e-4)), float(180.0 - np.degrees(1e-4)), 90.0})


def _direction(alt_deg, az_deg, distance_km=None):
    a, z = np.radians(alt_deg), np.radians(az_deg)
    return SourceDirection(enu=(np.cos(a) * np.sin(z), np.cos(a) * np.cos(z), np.sin(a)),
                           altitude_deg=np.asarray(alt_deg, dtype=np.float64),
                           true_altitude_deg=np.asarray(alt_deg, dtype=np.float64),
                           azimuth_deg=np.asarray(az_deg, dtype=np.float64), distance_km=distance_km)


def totals(scene, jd, sun_alt, moon_alt, phase_deg=None):
    """``total_horizontal_lux`` of the point chain with the Sun and Moon at these apparent altitudes."""
    jd = np.broadcast_to(np.float64(jd), np.shape(sun_alt)).copy()

    def ephemeris(j, *, delta_t=False):
        e = compute_ephemeris(j, delta_t=delta_t)
        if phase_deg is None:
            return e
        phi = np.radians(np.asarray(phase_deg, dtype=np.float64))
        return dataclasses.replace(e, phase_angle_rad=phi, illuminated_fraction=(1 + np.cos(phi)) / 2)

    def sky(eph, lat, lon, elev, *, parallax=False, refraction="none"):
        return LocalSky(sun=_direction(sun_alt, np.full(np.shape(sun_alt), 120.0)),
                        moon=_direction(moon_alt, np.full(np.shape(moon_alt), 250.0), eph.moon_distance_km))

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(point, "compute_ephemeris", ephemeris)
        mp.setattr(point, "local_sky", sky)
        z = np.zeros(np.shape(sun_alt))
        return point.evaluate(scene, jd, z + 40.0, z + 10.0, z)["total_horizontal_lux"]


def relative_changes(scene, jd, sweep, at, other, which):
    """The relative change of the total across ``at`` for each step of :data:`STEPS`."""
    x = np.array([at + s * d for d in STEPS for s in (-1.0, 1.0)])
    o = np.full(x.shape, other)
    if which == "sun":
        t = totals(scene, jd, x, o)
    elif which == "moon":
        t = totals(scene, jd, o, x)
    else:  # the phase angle, with the Moon at ``other`` and the Sun at ``sweep``
        t = totals(scene, jd, np.full(x.shape, sweep), o, phase_deg=np.clip(x, 0.0, 180.0))
    t = t.reshape(len(STEPS), 2)
    return np.abs(t[:, 1] - t[:, 0]) / np.maximum(np.max(t, axis=1), 1e-300)


def _away_from(breaks, rng, lo=-90.0, hi=90.0):
    while True:
        v = float(rng.uniform(lo, hi))
        if min(abs(v - b) for b in breaks) > 0.01:
            return v


def assert_continuous(change, where, noise=NOISE):
    big, small = change
    assert small <= SHRINK * big + noise, (
        f"total.lux jumps across {where}: relative change {big:.3g} at δ = {STEPS[0]:g}, "
        f"{small:.3g} at δ = {STEPS[1]:g} (a continuous total shrinks with the step)")


SCENES = st.fixed_dictionaries({
    "preset": st.sampled_from(("undeger2009", "planning")),
    "twilight.enabled": st.booleans(),
    "twilight.model": st.sampled_from(("circular171", "urban2013")),
    "sun.model": st.sampled_from(("undeger2009", "circular171")),
    "moon.model": st.sampled_from(("undeger2009", "krisciunas1991", "allen1973", "circular171")),
    "stars.model": st.sampled_from(("undeger2009", "airglow")),
    "atmosphere.model": st.sampled_from(("simple", "turbidity")),
    "atmosphere.sky": st.sampled_from(("clear", "partly-cloudy")),
    "atmosphere.airmass": st.sampled_from(("paper", "eq16", "kasten1966", "kastenyoung1989")),
    "sun.distance": st.sampled_from(("eq9", "eq10", "inverse_square")),
})
SETTINGS = settings(max_examples=300, derandomize=True, database=None, deadline=None,
                    suppress_health_check=list(HealthCheck))


def _scene(options):
    options = dict(options)
    return resolve_scene(options.pop("preset"), options)


@SETTINGS
@given(options=SCENES, which=st.sampled_from(("sun", "moon", "phase")), seed=st.integers(0, 2**32 - 1))
def test_total_is_continuous_across_every_breakpoint(options, which, seed):
    """300 examples × every breakpoint of the swept source (≈ 5 000 sweeps)."""
    scene = _scene(options)
    rng = np.random.default_rng(seed)
    jd = rng.uniform(JD_1950, JD_2050)
    if which == "sun":
        for b in SUN_BREAKS:
            moon = _away_from(MOON_BREAKS, rng)
            assert_continuous(relative_changes(scene, jd, None, b, moon, "sun"),
                              f"the Sun at {b}° (Moon at {moon:.2f}°), {options}")
    elif which == "moon":
        for b in MOON_BREAKS:
            sun = _away_from(SUN_BREAKS, rng, -90.0, -19.0) if rng.random() < 0.7 else _away_from(SUN_BREAKS, rng)
            assert_continuous(relative_changes(scene, jd, None, b, sun, "moon"),
                              f"the Moon at {b}° (Sun at {sun:.2f}°), {options}")
    else:
        sun = _away_from(SUN_BREAKS, rng, -90.0, -19.0)  # a dark sky: the Moon's light counts
        moon = _away_from(MOON_BREAKS, rng, 1.0, 90.0)
        for b in PHASE_BREAKS:
            noise = NEW_MOON_NOISE if b > 179.99 and scene["moon.model"] == "undeger2009" else NOISE
            assert_continuous(relative_changes(scene, jd, sun, b, moon, "phase"),
                              f"the Moon's phase angle at {b}° (Moon at {moon:.2f}°), {options}", noise)


def test_polar_night_noon_has_no_step_at_minus_18():
    """The example that showed the step: configs/polar_night.yaml's scene (planning, shadows)
    at 2026-06-21 13:00 UTC over the Venable Ice Shelf, the Sun swept through −18°."""
    scene = resolve_scene("planning", {"terrain.shadows": True})
    jd = float(julian_date(2026, 6, 21, 13))
    below, above = totals(scene, jd, np.array([-18.0 - 1e-8, -18.0 + 1e-8]), np.array([-30.0, -30.0]))
    assert abs(above - below) / above <= 1e-6, (below, above)


def test_sweeps_include_the_tables_nodes():
    """The breakpoints come from the tables themselves: a node added to a table is swept too."""
    assert {-18.0, -12.0, -5.0, -0.8, 0.0, 5.0, 20.0} <= set(SUN_BREAKS)
    assert {-0.8, 5.0, 20.0} <= set(MOON_BREAKS)
    assert {0.0, 5.0, 10.0, 150.0, 160.0} <= set(PHASE_BREAKS)

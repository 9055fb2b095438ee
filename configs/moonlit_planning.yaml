# A moonlit-night mission-planning layer: the White Mountains (New Hampshire) under the
# full Moon of 24 December 2026 (01:28 UTC), from sunset to sunrise.
name: moonlit-planning
description: >
  Presidential Range, night of 23 to 24 December 2026, every 30 minutes, with the planning
  preset (parallax, refraction, magnitude-based Moon, twilight, airglow, Delta T), terrain
  shadows and the sky-view factor; a night summary of hours below 1, 10 and 100 mlx, and per cell
  when the Moon first and last lights it over the terrain (summary.moon.first_direct_min ...).
dem:
  path: ../../shared/dem/N44W072.hgt
  bbox: [-71.45, 44.15, -71.15, 44.40]
times:
  night_of: 2026-12-23               # the local evening date
  step: 30min
  timezone: America/New_York
scene:
  preset: planning
  terrain: {shadows: true, sky_view: true, max_distance_km: 15}
output:
  path: ../outputs/moonlit_planning.exr
  pixel_type: half                   # night levels are far below the half-float maximum
  layers: [moon.lux, stars.lux, sky.lux, total.lux, luminance, moon.shadow, sky_view]
  netcdf: true                       # ../outputs/moonlit_planning.nc
  summary:
    thresholds_lux: [0.001, 0.01, 0.1]
    events: true                     # when the Moon first and last lights each cell, with the terrain
  previews: {times: [2026-12-24T01:30:00Z]}

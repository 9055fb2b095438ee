# An Alpine daytime terrain map: the Uri Alps and the Gotthard on the summer solstice.
name: alps-day
description: >
  Daylight on the Uri Alps (Reuss valley to the Gotthard), every hour from 06:00 to 20:00
  Swiss summer time, with terrain shadows and the sky-view factor.  The planning preset: its
  sky light lights the cells in cast shadow (the paper's undeger2009 leaves them to starlight).
dem:
  path: ../../shared/dem/N46E008.tif
  bbox: [8.45, 46.55, 8.75, 46.75]   # west, south, east, north [deg]
times:
  start: 2026-06-21T06:00:00
  end: 2026-06-21T20:00:00
  step: 1h
  timezone: Europe/Zurich            # applies to the times above (they carry no offset)
scene:
  preset: planning
  atmosphere: {model: turbidity, visibility_km: 30}
  terrain: {shadows: true, sky_view: true}
output:
  path: ../outputs/alps_day.exr
  pixel_type: float                  # daylight exceeds the half-float maximum (65504 lux)
  compression: zip
  layers: [sun.lux, sky.lux, total.lux, luminance, sun.shadow, sky_view]
  geotiff: true                      # ../outputs/alps_day_geotiff/
  previews:
    times: [2026-06-21T07:00:00+02:00, 2026-06-21T12:00:00+02:00, 2026-06-21T19:00:00+02:00]
    vertical_exaggeration: 1.5

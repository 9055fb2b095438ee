"""Time and the sky: Julian dates and ΔT (:mod:`.timescale`), the Sun (:mod:`.sun`) and the Moon
(:mod:`.moon`), coordinates, parallax and refraction (:mod:`.coordinates`), and the per-timestep
ephemeris shared by points and rasters (:mod:`.ephemeris`).  Pure physics: no I/O."""

"""Light: at the top of the atmosphere (:mod:`.sources`, Eq. 9-14; :mod:`.moonmag`, :mod:`.usno`,
:mod:`.nightsky` beyond the paper), through it (:mod:`.atmosphere`, Eq. 15-19) and on a surface
(:mod:`.surface`, Eq. 20-21).  Pure physics: no I/O."""

"""THE registry of scene options, model names and presets.

Every accuracy knob and every beyond-paper effect is one :class:`Option` here.  Validation
(the pydantic scene model, CLI ``--option`` parsing), the docs table
(:func:`markdown_table`), the JSON Schema of the config and the accuracy study all derive
from this one dict, so no name list is kept in sync by hand.

The preset ``undeger2009`` is the paper as fixed by MODEL-NOTES.md and nothing else: every
beyond-paper option is off.  ``planning`` turns on what night mission planning needs.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any


@dataclass(frozen=True)
class Option:
    """One scene option: a dotted key (``moon.parallax``), its type and its default."""

    key: str
    kind: str  # "bool" | "choice" | "float" | "int" | "albedo"
    default: Any
    doc: str
    choices: tuple = ()
    gt: float | None = None
    ge: float | None = None
    le: float | None = None
    paper: bool = True  #: False: a beyond-paper effect (must be off/neutral in undeger2009)
    reference: str = ""
    choice_docs: dict = field(default_factory=dict)


_OPTS = [
    Option("sun.enabled", "bool", True, "Simulate the Sun."),
    Option("sun.distance", "choice", "eq9", "Solar illuminance above the atmosphere.",
           choices=("eq9", "eq10", "inverse_square"),
           choice_docs={"eq9": "Eq. 9 with the day of year (paper)", "eq10": "Eq. 10 approximation (paper)",
                        "inverse_square": "E_SC/τ² from Eq. 1's distance (beyond paper)"}),
    Option("sun.model", "choice", "undeger2009", "Solar light model.",
           choices=("undeger2009", "circular171"),
           choice_docs={"undeger2009": "Eq. 9 + Eq. 15 extinction (paper)",
                        "circular171": "USNO Circular 171 direct term (Janiczek & DeYoung 1987)"},
           reference="Janiczek & DeYoung 1987, USNO Circular 171"),
    Option("moon.enabled", "bool", True, "Simulate the Moon."),
    Option("moon.parallax", "bool", False, "Topocentric lunar parallax (up to ~1° lower Moon).",
           paper=False, reference="Meeus 1998, ch. 40"),
    Option("moon.model", "choice", "undeger2009", "Lunar light model.",
           choices=("undeger2009", "krisciunas1991", "allen1973", "circular171"),
           choice_docs={"undeger2009": "Eq. 11–13 (paper; ~1.1 lux full Moon, biased high)",
                        "krisciunas1991": "Allen's phase law as fitted by Krisciunas & Schaefer 1991 (Eq. 20)",
                        "allen1973": "Allen's phase-law table (Astrophysical Quantities), interpolated",
                        "circular171": "USNO Circular 171 (Janiczek & DeYoung 1987)"},
           reference="Krisciunas & Schaefer 1991, PASP 103, 1033"),
    Option("stars.enabled", "bool", True, "Simulate starlight / the night sky background."),
    Option("stars.model", "choice", "undeger2009", "Starlight model.",
           choices=("undeger2009", "airglow"),
           choice_docs={"undeger2009": "Eq. 14, 0.00022 lux at the ground (paper)",
                        "airglow": "night background with airglow, ~1 mlx (beyond paper)"}),
    Option("twilight.enabled", "bool", False, "Twilight and sky light (diffuse) from the Sun and the Moon.",
           paper=False, reference="Janiczek & DeYoung 1987, USNO Circular 171"),
    Option("twilight.model", "choice", "circular171", "Twilight model below the horizon (the day sky is Circular 171's).",
           choices=("circular171", "urban2013"),
           choice_docs={"circular171": "ATMOS sky term of USNO Circular 171 (too dark at −12°)",
                        "urban2013": "Explanatory Supplement (2013) twilight tables"}),
    Option("atmosphere.model", "choice", "simple", "Extinction model.",
           choices=("simple", "turbidity"),
           choice_docs={"simple": "Table 1 C + Eq. 16 air mass", "turbidity": "Eq. 17–19 C + Eq. 18 Kasten air mass"}),
    Option("atmosphere.sky", "choice", "clear", "Sky condition of the simple model (Table 1).",
           choices=("clear", "partly-cloudy")),
    Option("atmosphere.visibility_km", "float", 20.0, "Meteorological range of the turbidity model [km].", gt=0.0),
    Option("atmosphere.airmass", "choice", "paper", "Air-mass formula.",
           choices=("paper", "eq16", "kasten1966", "kastenyoung1989"),
           choice_docs={"paper": "Eq. 16 for simple, Eq. 18 (Kasten 1966) for turbidity",
                        "kastenyoung1989": "Kasten & Young 1989 (reference, beyond paper)"}),
    Option("refraction", "choice", "none", "Atmospheric refraction of source altitudes.",
           choices=("none", "bennett", "saemundsson"), paper=False,
           reference="Bennett 1982; Sæmundsson 1986"),
    Option("delta_t", "bool", False, "Evaluate the ephemeris in TT = UT + ΔT.", paper=False,
           reference="Espenak & Meeus 2006"),
    Option("directions", "choice", "per_cell", "Where source directions are evaluated on a raster.",
           choices=("per_cell", "per_tile", "coarse_grid")),
    Option("directions_grid_step", "int", 16, "Cell stride of the coarse direction grid.", ge=2),
    Option("skip_negligible", "bool", True,
           "Skip a source that cannot change the total above float32 precision (starlight at noon)."),
    Option("terrain.normals", "choice", "horn", "Surface-normal stencil.", choices=("horn", "zevenbergen_thorne")),
    Option("terrain.shadows", "bool", False, "Cast terrain shadows for the Sun and the Moon.", paper=False),
    Option("terrain.shadow_method", "choice", "sectors", "Shadow algorithm.", choices=("sectors", "sweep"),
           choice_docs={"sectors": "horizons precomputed for K sectors, interpolated",
                        "sweep": "exact sweep along the source azimuth per timestep"}),
    Option("terrain.sectors", "int", 32, "Number of horizon azimuth sectors K.", ge=4),
    Option("terrain.max_distance_km", "float", 20.0, "Horizon search distance D [km].", gt=0.0),
    Option("terrain.sky_view", "bool", False, "Weight diffuse sources by the sky-view factor.", paper=False),
    Option("surface.albedo", "albedo", 1.0, "K_norm: a constant in (0, 1] or a raster path.", gt=0.0, le=1.0),
]

#: dotted key -> Option
OPTIONS: dict[str, Option] = {o.key: o for o in _OPTS}

#: preset name -> overrides of the registry defaults
PRESETS: dict[str, dict[str, Any]] = {
    "undeger2009": {},
    "planning": {
        "moon.parallax": True,
        "refraction": "bennett",
        "moon.model": "krisciunas1991",
        "twilight.enabled": True,
        "twilight.model": "urban2013",
        "stars.model": "airglow",
        "delta_t": True,
        "sun.distance": "inverse_square",
    },
}


def defaults_for(preset: str) -> dict[str, Any]:
    """Resolved option values of a preset (registry defaults + preset overrides)."""
    values = {k: o.default for k, o in OPTIONS.items()}
    values.update(PRESETS[preset])
    return values


def markdown_table() -> str:
    """The options table for the README, generated from the registry."""
    rows = ["| option | values | `undeger2009` | `planning` | meaning |", "|---|---|---|---|---|"]
    plan = defaults_for("planning")
    for k, o in OPTIONS.items():
        vals = " / ".join(f"`{c}`" for c in o.choices) if o.choices else o.kind
        rows.append(f"| `{k}` | {vals} | `{o.default}` | `{plan[k]}` | {o.doc} |")
    return "\n".join(rows)

"""``geoillum presets [--json]``: every preset and scene option, with its values and defaults."""
from __future__ import annotations

import json


def add_parser(subparsers):
    p = subparsers.add_parser(
        "presets", help="list the presets and every scene option with its values and defaults",
        description="The scene presets and every option of the registry: its type or choices, its value "
                    "in each preset, and what it means (the same registry validates configs and --option).")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=run)
    return p


def run(args) -> int:
    from ..config.options import OPTIONS, PRESETS, defaults_for

    values = {name: defaults_for(name) for name in PRESETS}
    if args.json:
        print(json.dumps({"presets": {name: {"overrides": PRESETS[name]} for name in PRESETS},
                          "options": {k: {"kind": o.kind, "choices": list(o.choices), "doc": o.doc,
                                          "paper": o.paper, "reference": o.reference,
                                          "values": {p: values[p][k] for p in PRESETS}}
                                      for k, o in OPTIONS.items()}}, indent=2, default=str))
        return 0
    names = list(PRESETS)
    rows = [["option", "values", *names, "meaning"]]
    for k, o in OPTIONS.items():
        kind = "/".join(o.choices) if o.choices else o.kind
        rows.append([k, kind, *(str(values[p][k]) for p in names), o.doc])
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]) - 1)]
    for i, r in enumerate(rows):
        print("  ".join(c.ljust(w) for c, w in zip(r[:-1], widths)) + "  " + r[-1])
        if i == 0:
            print("  ".join("-" * w for w in widths) + "  " + "-" * 7)
    print("\nundeger2009: the paper as MODEL-NOTES.md fixes it, nothing else (no sky light or twilight: a cell "
          "in a cast shadow at noon gets only starlight).\nplanning: adds the sky light and twilight, a validated "
          "Moon, parallax, refraction, the airglow night sky and ΔT — for maps and planning.")
    return 0

"""Shared by the examples: the DEM (the matplotlib sample, or a crop of it) and a plan-map figure."""
from __future__ import annotations

import argparse
import math
import pathlib

#: the built-in USGS DEM near Jacksboro, Tennessee (36.45–36.73°N, 84.41–84.08°W), and a small crop
FULL_BBOX = None
SMALL_BBOX = [-84.30, 36.55, -84.24, 36.60]


def arguments(description: str) -> argparse.Namespace:
    ap = argparse.ArgumentParser(description=description)
    ap.add_argument("--out", default="outputs/examples", help="output folder (default outputs/examples)")
    ap.add_argument("--small", action="store_true", help="a small crop of the DEM (the tests use it)")
    return ap.parse_args()


def dem_spec(small: bool):
    return {"path": "builtin:jacksboro", "bbox": SMALL_BBOX} if small else "builtin:jacksboro"


def plan_map(values, ds, path, *, title: str, units: str, log: bool = True):
    """A georeferenced 2-D map of one layer: one colour scale with its units, a graticule, a north
    arrow and a scale bar; nothing drawn that the data does not hold."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np
    from matplotlib.colors import LogNorm

    x, y = np.asarray(ds["x"].values), np.asarray(ds["y"].values)
    v = np.asarray(values, dtype=float)
    fig, ax = plt.subplots(figsize=(7, 6), dpi=110)
    norm = LogNorm(vmin=max(np.nanmin(v[v > 0]), 1e-6), vmax=np.nanmax(v)) if log and np.any(v > 0) else None
    im = ax.pcolormesh(x, y, v, norm=norm, cmap="magma", shading="nearest")
    ax.set_aspect(1.0 / math.cos(math.radians(float(np.mean(y)))))  # degrees: equal ground distances
    ax.set_xlabel("longitude [°]")
    ax.set_ylabel("latitude [°]")
    ax.grid(color="white", alpha=0.3, linewidth=0.5)
    fig.colorbar(im, ax=ax, label=units)
    ax.set_title(title, fontsize=10)
    ax.annotate("N", xy=(0.93, 0.93), xytext=(0.93, 0.80), xycoords="axes fraction", color="white", ha="center",
                arrowprops=dict(arrowstyle="-|>", color="white"), fontsize=11, weight="bold")
    km_per_deg = 111.32 * math.cos(math.radians(float(np.mean(y))))
    bar_km = max(1, round((x.max() - x.min()) * km_per_deg / 5))
    x0, y0 = x.min() + 0.05 * (x.max() - x.min()), y.min() + 0.05 * (y.max() - y.min())
    ax.plot([x0, x0 + bar_km / km_per_deg], [y0, y0], color="white", linewidth=3)
    ax.text(x0, y0 + 0.02 * (y.max() - y.min()), f"{bar_km} km", color="white", fontsize=9)
    pathlib.Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, bbox_inches="tight")
    plt.close(fig)
    return pathlib.Path(path)

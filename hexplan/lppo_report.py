"""What ``hexplan lppo`` reports about an arena's locations where planning pays off: one row per cell
(:func:`lppo_rows`), the scale of the derivative product (:func:`product_scale`) and the figure
(:func:`plot_lppo`). The LPPOs themselves are computed by :mod:`hexplan.world.lppo`.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np


def lppo_rows(world: Any, cells: Any = None) -> list[dict[str, Any]]:
    """One row per cell of ``cells`` (default: the LPPOs): id, doubled coordinates, centrality, derivative
    product, options count, whether it is an LPPO or an endpoint, and the options added to keep a way
    forward from it (:func:`hexplan.world.lppo.forward_options`)."""
    added: dict[int, list[int]] = {}
    for c, o in world.forward_options.tolist():
        added.setdefault(int(c), []).append(int(o))
    is_lppo = world.is_lppo
    rows = []
    for c in (world.lppo if cells is None else cells).tolist():
        x, y = world.grid.coordinates[c].tolist()
        rows.append({
            "cell": c, "x": x, "y": y,
            "centrality": float(world.centrality[c]),
            "product": float(world.derivative_product[c]),
            "lppo": bool(is_lppo[c]),
            "options": int(world.options_ptr[c + 1] - world.options_ptr[c]),
            "forward_added": added.get(int(c), []),
            "endpoint": c in (world.start, world.goal),
        })
    return rows


def product_scale(world: Any) -> dict[str, float]:
    """Quantiles of the free cells' derivative products: the scale a threshold must be chosen on."""
    p = world.derivative_product[world.free]
    if len(p) == 0:
        return {}
    qs = (0.0, 0.5, 0.75, 0.9, 0.95, 0.99, 1.0)
    out = {f"q{int(q * 100):02d}": float(v) for q, v in zip(qs, np.quantile(p, qs))}
    out["nonzero"] = int((p != 0).sum())
    return out


def plot_lppo(arena: Any, world: Any, path: Path) -> None:
    """The paper's Fig. 2b/2d for ``arena``: obstacles and LPPO cells, beside the centrality and the
    derivative-product maps, each cell drawn as its hexagonal tile."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.collections import PolyCollection
    from matplotlib.colors import LogNorm, Normalize

    grid = world.grid
    centres = grid.positions / grid.spacing
    t = np.radians(60.0 * np.arange(6))
    tile = np.column_stack((np.sin(t), np.cos(t))) / math.sqrt(3.0)  # pointy-top, as the layout
    polys = centres[:, None, :] + tile[None, :, :]
    free = world.free
    dark, pale, masked = "#303030", "#f2f2f2", "#9a9a9a"  # obstacles; free cells; obstacles on the maps

    fig, axes = plt.subplots(1, 3, figsize=(15, 5.2), constrained_layout=True)

    def panel(ax, values, cmap, norm, title, label):
        coll = PolyCollection(polys, edgecolors="white", linewidths=0.3)
        if values is None:
            face = np.where(free, pale, dark)
            coll.set_facecolor(list(face))
        else:
            shown = np.where(free, values, np.nan)
            coll.set_array(np.ma.masked_invalid(shown))
            coll.set_cmap(matplotlib.colormaps[cmap].copy())
            coll.set_norm(norm)
            coll.cmap.set_bad(masked)
        ax.add_collection(coll)
        ax.set_xlim(centres[:, 0].min() - 1, centres[:, 0].max() + 1)
        ax.set_ylim(centres[:, 1].min() - 1, centres[:, 1].max() + 1)
        ax.set_aspect("equal")
        ax.set_axis_off()
        ax.set_title(title)
        if values is not None:
            fig.colorbar(coll, ax=ax, shrink=0.7, label=label)

    panel(axes[0], None, None, None, f"{arena.name}: obstacles and LPPOs ({len(world.lppo)})", "")
    inner = [c for c in world.lppo.tolist() if c not in (world.start, world.goal)]
    axes[0].scatter(centres[inner, 0], centres[inner, 1], s=38, c="#d62728", marker="o", zorder=3, label="LPPO")
    ends = [world.start, world.goal]
    axes[0].scatter(centres[ends, 0], centres[ends, 1], s=70, c="#1f77b4", marker="*", zorder=3, label="start / goal")
    axes[0].legend(loc="lower center", bbox_to_anchor=(0.5, -0.08), ncol=2, frameon=False)

    rule = arena.lppo
    kind = "eigenvector" if rule.centrality == "eigenvector" else f"truncated, depth {rule.depth}"
    c = world.centrality
    panel(axes[1], c, "viridis", Normalize(vmin=float(c[free].min()), vmax=float(c[free].max())), f"centrality ({kind})", "centrality")
    p = world.derivative_product
    if rule.product == "absolute":
        positive = p[free & (p > 0)]
        lo = float(positive.min()) if len(positive) else 1e-30
        shown = np.where(p > 0, p, lo)
        norm = LogNorm(vmin=lo, vmax=max(float(shown[free].max()), lo * 10))
        panel(axes[2], shown, "magma", norm, "|derivative product| (log scale; 0 as the lowest)", "product")
    else:
        top = float(np.abs(p[free]).max()) or 1.0
        panel(axes[2], p, "coolwarm", Normalize(vmin=-top, vmax=top), "signed derivative product", "product")
    axes[2].scatter(centres[inner, 0], centres[inner, 1], s=12, facecolors="none", edgecolors="#00e5ff", linewidths=0.8, zorder=3)
    fig.savefig(path, dpi=130)
    plt.close(fig)

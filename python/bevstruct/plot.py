"""Pictures with matplotlib (imported lazily, Agg backend): maps (the map.json
schema of CONTRACTS.md) over points, BEV images, and sweep curves."""
from __future__ import annotations

from pathlib import Path
from typing import Any, Mapping, Optional, Sequence, Union

import numpy as np

PathLike = Union[str, Path]


def _plt():
    import matplotlib

    if matplotlib.get_backend().lower() not in ("agg", "module://matplotlib_inline.backend_inline"):
        try:
            matplotlib.use("Agg")
        except Exception:  # pragma: no cover - an interactive session keeps its backend
            pass
    import matplotlib.pyplot as plt

    return plt


def plot_map(map_data: Mapping[str, Any], ax=None, points: Optional[np.ndarray] = None, gt: Optional[Mapping[str, Any]] = None,
             title: Optional[str] = None, label_ids: bool = False):
    """Draws walls (lines), columns (circles) and rooms (filled polygons) of a
    map dict; optional (N, 2) points underneath and ground-truth walls in grey."""
    plt = _plt()
    if ax is None:
        _, ax = plt.subplots(figsize=(7, 7))
    if points is not None and len(points):
        pts = np.asarray(points)
        ax.scatter(pts[:, 0], pts[:, 1], s=0.3, c="0.6", linewidths=0, rasterized=True, label="points")
    for room in map_data.get("rooms", []) or []:
        poly = np.asarray(room.get("polygon", []), dtype=float)
        if len(poly) >= 3:
            ax.fill(poly[:, 0], poly[:, 1], alpha=0.15)
    if gt is not None:
        for w in gt.get("walls", []):
            ax.plot([w["p1"][0], w["p2"][0]], [w["p1"][1], w["p2"][1]], color="0.3", lw=4, alpha=0.35, solid_capstyle="butt")
    for w in map_data.get("walls", []) or []:
        (x1, y1), (x2, y2) = w["p1"], w["p2"]
        ax.plot([x1, x2], [y1, y2], color="tab:red", lw=1.6)
        if label_ids and "id" in w:
            ax.text((x1 + x2) / 2, (y1 + y2) / 2, str(w["id"]), fontsize=6, color="tab:red")
    for c in map_data.get("columns", []) or []:
        ax.add_patch(plt.Circle(tuple(c["center"]), c["radius"], fill=False, color="tab:blue", lw=1.4))
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    if title:
        ax.set_title(title)
    return ax


def save_map_images(map_data: Mapping[str, Any], out_dir: PathLike, points: Optional[np.ndarray] = None,
                    stem: str = "map", dpi: int = 150, formats: Sequence[str] = ("svg", "png")) -> Sequence[Path]:
    """Writes <stem>.svg and <stem>.png of the map (points optional)."""
    plt = _plt()
    out = Path(out_dir)
    fig, ax = plt.subplots(figsize=(7, 7))
    plot_map(map_data, ax=ax, points=points)
    fig.tight_layout()
    paths = [out / f"{stem}.{ext}" for ext in formats]
    for p in paths:
        fig.savefig(p, dpi=dpi)
    plt.close(fig)
    return paths


def plot_bev(image: np.ndarray, ax=None, title: Optional[str] = None):
    """Shows a BEV image (occupied = 255 drawn black on white)."""
    plt = _plt()
    if ax is None:
        _, ax = plt.subplots(figsize=(5, 5))
    ax.imshow(255 - np.asarray(image), cmap="gray", interpolation="nearest")
    ax.set_axis_off()
    if title:
        ax.set_title(title)
    return ax


def plot_sweep(df, metric: str = "f1", params: Optional[Sequence[str]] = None, path: Optional[PathLike] = None):
    """One panel per swept parameter: `metric` (mean over sequences, with the
    per-sequence points) against the parameter value."""
    plt = _plt()
    if params is None:
        params = [c[len("param."):] for c in df.columns if c.startswith("param.")]
    n = max(1, len(params))
    fig, axes = plt.subplots(1, n, figsize=(4 * n, 3.2), squeeze=False)
    for ax, p in zip(axes[0], params):
        col = f"param.{p}"
        if col not in df or metric not in df:
            ax.set_visible(False)
            continue
        d = df[[col, metric, "sequence"]].dropna(subset=[metric])
        for seq, g in d.groupby("sequence"):
            ax.scatter(g[col], g[metric], s=12, alpha=0.6, label=str(seq))
        m = d.groupby(col)[metric].mean()
        ax.plot(m.index, m.values, color="k", lw=1.5, label="mean")
        ax.set_xlabel(p)
        ax.set_ylabel(metric)
        ax.grid(alpha=0.3)
    axes[0][0].legend(fontsize=7)
    fig.tight_layout()
    if path is not None:
        fig.savefig(path, dpi=120)
        plt.close(fig)
    return fig

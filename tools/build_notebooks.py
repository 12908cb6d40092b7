#!/usr/bin/env python3
"""Writes notebooks/*.ipynb (outputs cleared) from the cell sources below.

The notebooks are committed without outputs and executed by
tests/python/test_notebooks.py. Edit the cells here (or in Jupyter, then
clear the outputs) and re-run:  .venv/bin/python tools/build_notebooks.py
"""
from __future__ import annotations

from pathlib import Path

import nbformat
from nbformat.v4 import new_code_cell, new_markdown_cell, new_notebook

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "notebooks"

COMMON = """\
import json, tempfile
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

import bevstruct as bs
from bevstruct import sim
from bevstruct.plot import plot_bev, plot_map
from bevstruct.runner import make_pipeline

work = Path(tempfile.mkdtemp(prefix="bevstruct-nb-"))
print("bevstruct", bs.__version__, "| scratch folder:", work)"""

QUICKSTART = [
    new_markdown_cell("""\
# Quick start: one frame through every stage

bevstruct turns LiDAR scans into a map of a building's structure. This notebook simulates a short
walk through the *laboratory* scenario, takes one frame and pictures each stage of the method:

3D scan → **flatten** (z band) → **BEV** image → **detect** walls → **local fusion** → **global fusion** (the map) → **score**.

Every stage is a C++ value type with a config; the Python config mirrors them (`bs.default_config()`)."""),
    new_code_cell(COMMON),
    new_code_cell("""\
seq = sim.simulate("laboratory", work / "laboratory", frames=12)
ds = bs.open_dataset(seq)            # the loader is guessed from the path (a KITTI-style folder here)
gt = json.loads((seq / "gt.json").read_text())
frame = ds[6]
cfg = bs.default_config()
print(f"{len(ds)} frames; frame 6 has {len(frame.points)} points; gt: {len(gt['walls'])} walls, {len(gt['columns'])} columns")"""),
    new_markdown_cell("## 1. The 3D scan (sensor frame) and the z band kept by the flatten stage"),
    new_code_cell("""\
p = frame.points[::4]
zlo, zhi = cfg.flatten.z_min_m, cfg.flatten.z_max_m
fig, ax = plt.subplots(1, 2, figsize=(12, 4))
ax[0].scatter(p[:, 0], p[:, 2], s=0.2, c=p[:, 2], cmap="viridis")
for z in (zlo, zhi):
    ax[0].axhline(z, color="r", lw=1)
ax[0].set(xlabel="x [m]", ylabel="z [m]", title="side view; red: the z band")
ax[1].scatter(p[:, 0], p[:, 1], s=0.2, c=p[:, 2], cmap="viridis")
ax[1].set(xlabel="x [m]", ylabel="y [m]", title="top view, coloured by z", aspect="equal")
plt.show()"""),
    new_markdown_cell("## 2. Flatten: the points of the z band, projected to 2D"),
    new_code_cell("""\
flattener = bs.Flattener(cfg.flatten.to_core())
pts2d = flattener.flatten_points(frame.points)     # (N, 2) float32, sensor frame
print(f"{len(frame.points)} -> {len(pts2d)} points")"""),
    new_markdown_cell("## 3. BEV: the binary bird's-eye-view image (2 cm per pixel, sensor at the centre)"),
    new_code_cell("""\
bev_cfg = cfg.bev.to_core()
image = bs.Rasterizer(bev_cfg).rasterize(pts2d)
x, y, w, h = bs.occupied_bounds(image, 10)
fig, ax = plt.subplots(1, 2, figsize=(12, 5))
plot_bev(image, ax=ax[0], title=f"full BEV {image.shape[1]}x{image.shape[0]} px")
plot_bev(image[y:y + h, x:x + w], ax=ax[1], title="occupied crop")
plt.show()"""),
    new_markdown_cell("## 4. Detect: the three classic detectors on this frame (sensor frame)"),
    new_code_cell("""\
fig, axes = plt.subplots(1, 3, figsize=(15, 5))
for ax, name in zip(axes, ["hough", "lsd", "ransac"]):
    det = bs.make_detector(name, getattr(cfg, name).to_core())
    d = bs.detect(det, points=pts2d, image=image, grid=bev_cfg.grid)
    ax.scatter(pts2d[:, 0], pts2d[:, 1], s=0.3, c="0.7")
    for x1, y1, x2, y2 in d.walls:
        ax.plot([x1, x2], [y1, y2], "r-", lw=1.5)
    ax.set(title=f"{name}: {len(d.walls)} walls, {len(d.columns)} columns", aspect="equal")
plt.show()"""),
    new_markdown_cell("""\
## 5–6. Local and global fusion: the whole pipeline over the walk

`Pipeline.process(points, pose)` runs every stage and returns this frame's fused walls (local
fusion, sensor frame) and per-stage timings; the map (global fusion, map frame) keeps stable ids."""),
    new_code_cell("""\
pipe = make_pipeline(cfg)
rows = []
for f in ds:
    res = pipe.process(f.points, f.pose)
    rows.append(res.timings_ms)
timings = pd.DataFrame(rows)
m = json.loads(pipe.map_json())
fig, ax = plt.subplots(1, 2, figsize=(13, 6))
last = ds[len(ds) - 1]
ax[0].scatter(pipe.points_2d[:, 0], pipe.points_2d[:, 1], s=0.3, c="0.7")
for x1, y1, x2, y2 in res.walls:
    ax[0].plot([x1, x2], [y1, y2], "b-", lw=2)
ax[0].set(title=f"local fusion, last frame: {len(res.walls)} walls", aspect="equal")
plot_map(m, ax=ax[1], gt=gt, title=f"map: {len(m['walls'])} walls, {len(m['columns'])} columns (grey: ground truth)")
plt.show()
timings.describe().loc[["mean", "50%", "max"]].round(2)"""),
    new_markdown_cell("## 7. Score the map against the ground truth"),
    new_code_cell("""\
report = bs.evaluate(m, gt)
print(report.summary())"""),
]

COMPARISON = [
    new_markdown_cell("""\
# Detector comparison on the four scenarios

The same pipeline with each detector (Hough, LSD, DBSCAN-aided RANSAC, and YOLO-OBB when its
model is available) on short walks through the four benchmark scenarios: garage, corridor,
laboratory and the classroom hallway. Scores use the method's (loose) tolerance. The full-length
numbers are in BENCHMARKS.md; these runs are kept short so the notebook runs in under a minute."""),
    new_code_cell(COMMON),
    new_code_cell("""\
SCENARIOS = ["garage", "corridor", "laboratory", "hallway"]
DETECTORS = ["hough", "lsd", "ransac", "yolo"]
FRAMES = 10
seqs = {s: sim.simulate(s, work / s, frames=FRAMES) for s in SCENARIOS}


def run(seq, detector):
    cfg = bs.load_config(overrides={"detector": detector})
    pipe = make_pipeline(cfg)
    ds = bs.open_dataset(seq)
    ms = [pipe.process(f.points, f.pose).timings_ms["total"] for f in ds]
    m = json.loads(pipe.map_json())
    r = bs.evaluate(m, json.loads((seq / "gt.json").read_text())).loose
    return m, {"scenario": seq.name, "detector": detector, "f1": r.walls.f1, "precision": r.walls.precision,
               "recall": r.walls.recall, "walls": len(m["walls"]), "ms_per_frame": float(np.median(ms))}


maps, rows = {}, []
for det in DETECTORS:
    for s, seq in seqs.items():
        try:
            maps[s, det], row = run(seq, det)
        except Exception as e:  # e.g. no YOLO model in this checkout
            print(f"{det} on {s}: skipped ({type(e).__name__}: {str(e)[:80]})")
            break
        rows.append(row)
table = pd.DataFrame(rows)
table.pivot(index="detector", columns="scenario", values="f1").round(3)"""),
    new_code_cell("""\
table.groupby("detector")[["precision", "recall", "ms_per_frame"]].mean().round(3)"""),
    new_code_cell("""\
dets = sorted({d for _, d in maps})
fig, axes = plt.subplots(len(dets), len(SCENARIOS), figsize=(4 * len(SCENARIOS), 4 * len(dets)), squeeze=False)
for i, det in enumerate(dets):
    for j, s in enumerate(SCENARIOS):
        if (s, det) in maps:
            gt = json.loads((seqs[s] / "gt.json").read_text())
            f1 = table[(table.scenario == s) & (table.detector == det)].f1.iloc[0]
            plot_map(maps[s, det], ax=axes[i][j], gt=gt, title=f"{det} / {s}: F1 {f1:.2f}")
        else:
            axes[i][j].set_visible(False)
plt.tight_layout()
plt.show()"""),
]

SWEEP = [
    new_markdown_cell("""\
# A parameter sweep

`bevstruct.sweep.sweep` runs a grid (or a random search) of config values on several sequences in
parallel processes (or on a Dask cluster with `scheduler="tcp://HOST:PORT"`) and returns a pandas
table. Here: the Hough accumulator threshold and the top of the z band, on two short walks. The
same sweep from the shell:

    bevstruct sweep SEQ1 SEQ2 --grid hough.threshold=10,20,40,80 --grid flatten.z_max_m=0.8,1.2,1.8 --plot f1.png"""),
    new_code_cell(COMMON),
    new_code_cell("""\
from bevstruct.sweep import Grid, best, sweep
from bevstruct.plot import plot_sweep

seqs = [sim.simulate(s, work / s, frames=8) for s in ("corridor", "garage")]
spec = Grid({"hough.threshold": [10, 20, 40, 80], "flatten.z_max_m": [0.8, 1.2, 1.8]})
df = sweep(spec, seqs, base_config=bs.load_config(overrides={"detector": "hough"}), workers=2, progress=False)
print(f"{len(df)} runs, {int((df.error != '').sum())} failed")
df[["sequence", "param.hough.threshold", "param.flatten.z_max_m", "f1", "precision", "recall"]].head(8)"""),
    new_code_cell("""\
fig = plot_sweep(df, "f1")
plt.show()"""),
    new_code_cell("""\
pivot = df.groupby(["param.hough.threshold", "param.flatten.z_max_m"]).f1.mean().unstack()
fig, ax = plt.subplots(figsize=(5, 4))
im = ax.imshow(pivot.values, cmap="viridis", origin="lower")
ax.set(xticks=range(pivot.shape[1]), xticklabels=pivot.columns, yticks=range(pivot.shape[0]), yticklabels=pivot.index,
       xlabel="flatten.z_max_m", ylabel="hough.threshold", title="mean F1 over the two walks")
fig.colorbar(im)
plt.show()
print("best:", best(df))"""),
]


def write(name: str, cells) -> Path:
    nb = new_notebook(cells=cells)
    nb.metadata["kernelspec"] = {"name": "python3", "display_name": "Python 3", "language": "python"}
    nb.metadata["language_info"] = {"name": "python"}
    path = OUT / name
    nbformat.write(nb, path)
    return path


def main() -> None:
    OUT.mkdir(exist_ok=True)
    for name, cells in (("01_quickstart.ipynb", QUICKSTART), ("02_detector_comparison.ipynb", COMPARISON),
                        ("03_parameter_sweep.ipynb", SWEEP)):
        print("wrote", write(name, cells))


if __name__ == "__main__":
    main()

#!/usr/bin/env python3
"""The pipeline on the real 3D recordings of ../shared/data.

    .venv/bin/python benchmarks/real_3d.py --out /tmp/<you>/real3d [--only pcl_room 3dtk scannet ouster]

* pcl_room: each scan mapped on its own (Hough, default config, unconfirmed
  walls kept: one scan), pictured; the 2D offset of scan 2 in scan 1's frame
  is estimated from the walls alone (:func:`wall_offset`) and checked with a
  point-to-point ICP on the flattened band started from it.
* 3dtk: the three scans fused with their odometry poses (the loader converts
  3DTK's left-handed cm frame to REP-103 m); per scan, the share of its band
  points within 10 cm of the fused map says whether the frames agree.
* scannet: walls of the apartment (band 1.0-2.2 m above the floor: above the
  furniture, below the 3 m ceiling); plausibility: wall lengths and, per
  wall, the share of its length supported by points (a wall through the
  middle of a room has none).
* ouster: the three OS1-128 frames fused with the KITTI poses (outdoors: the
  real-sensor path, not wall accuracy).
Writes OUT/<set>/... (map.json, map_points.png) and OUT/summary.json.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
DATA = Path(os.environ.get("BEVSTRUCT_SHARED_DATA", ROOT.parent / "shared" / "data"))
DILATION = 0


class Subset:
    def __init__(self, ds, idx):
        self.ds, self.idx = ds, list(idx)

    def __len__(self):
        return len(self.idx)

    def __getitem__(self, i):
        return self.ds[self.idx[i]]


def band_points(frame, cfg):
    """Flatten-band points of a frame in the map frame (N, 2)."""
    p = frame.points.astype(np.float64)
    p = p[(p[:, 2] >= cfg.flatten.z_min_m) & (p[:, 2] <= cfg.flatten.z_max_m)]
    T = np.eye(4) if frame.pose is None else frame.pose
    return (p @ T[:3, :3].T + T[:3, 3])[:, :2]


def icp(src, dst, x, y, yaw, iters=30, max_d=0.3):
    """Point-to-point 2D ICP of src onto dst from (x, y, yaw); returns (x, y, yaw, rms, inlier share)."""
    from scipy.spatial import cKDTree

    tree = cKDTree(dst)
    for _ in range(iters):
        c, s = np.cos(yaw), np.sin(yaw)
        p = src @ np.array([[c, -s], [s, c]]).T + [x, y]
        d, j = tree.query(p, distance_upper_bound=max_d)
        ok = np.isfinite(d)
        a, b = src[ok], dst[j[ok]]
        ma, mb = a.mean(0), b.mean(0)
        H = (a - ma).T @ (b - mb)
        yaw = float(np.arctan2(H[0, 1] - H[1, 0], H[0, 0] + H[1, 1]))
        c, s = np.cos(yaw), np.sin(yaw)
        x, y = mb - np.array([[c, -s], [s, c]]) @ ma
    c, s = np.cos(yaw), np.sin(yaw)
    d, _ = tree.query(src @ np.array([[c, -s], [s, c]]).T + [x, y], distance_upper_bound=max_d)
    ok = np.isfinite(d)
    return float(x), float(y), float(yaw), float(np.sqrt((d[ok] ** 2).mean())), float(ok.mean())


def run(ds, cfg, out):
    from bevstruct import runner
    from bevstruct.realdata import walls_array

    from bevstruct.config import save_config
    from bevstruct.plot import save_map_images

    # one pipeline, frames fed directly, map exported from Python (unconfirmed
    # walls kept: these runs have 1-3 frames)
    out.mkdir(parents=True, exist_ok=True)
    save_config(cfg, out / "config.yaml")
    pipe = runner.make_pipeline(cfg)
    pts = []
    for i in range(len(ds)):
        f = ds[i]
        pipe.process(f.points, runner.pose_arg(f.points, f.pose))
        pts.append(band_points(f, cfg)[::2])
    m = runner.pipeline_map(pipe, True)
    (out / "map.json").write_text(json.dumps(m, indent=1))
    save_map_images(m, out, points=np.concatenate(pts), stem="map_points", formats=("png",))
    return m, walls_array(m)


def pcl_room(out):
    import bevstruct as b

    # a 360-degree scan with sparse rings: --dilation (px) as for the 2D logs
    cfg = b.load_config(None, overrides={"detector": "hough", "bev.dilation_px": DILATION})
    ds = b.open_dataset(DATA / "pcl_room")
    maps, pts = [], []
    res = {}
    for i in range(len(ds)):
        m, w = run(Subset(ds, [i]), cfg, out / f"scan{i + 1}")
        maps.append(w)
        pts.append(band_points(ds[i], cfg))
        res[f"scan{i + 1}_walls"] = len(w)
        res[f"scan{i + 1}_wall_length_m"] = float(np.hypot(*(w[:, 2:] - w[:, :2]).T).sum())
    from bevstruct.realdata import wall_offset

    x, y, yaw, score = wall_offset(maps[0], maps[1])
    res["wall_offset"] = {"x_m": x, "y_m": y, "yaw_deg": float(np.degrees(yaw)), "matched_length_share": score}
    ix, iy, iyaw, rms, inl = icp(pts[1][::4], pts[0], x, y, yaw)
    res["icp_from_walls"] = {"x_m": ix, "y_m": iy, "yaw_deg": float(np.degrees(iyaw)), "rms_m": rms, "inliers": inl}
    # independent check: ICP from the PCL NDT tutorial's initial guess (1.79387, 0.720047, 0.6931 rad)
    gx, gy, gyaw, grms, ginl = icp(pts[1][::4], pts[0], 1.79387, 0.720047, 0.6931)
    res["icp_from_pcl_tutorial_guess"] = {"x_m": gx, "y_m": gy, "yaw_deg": float(np.degrees(gyaw)), "rms_m": grms,
                                          "inliers": ginl}
    from bevstruct.realdata import explained_share

    c, s = np.cos(yaw), np.sin(yaw)
    p2 = pts[1] @ np.array([[c, -s], [s, c]]).T + [x, y]
    res["scan2_points_explained_by_scan1_walls"] = explained_share(p2, maps[0], 0.10)
    res["scan1_points_explained_by_scan1_walls"] = explained_share(pts[0], maps[0], 0.10)
    from bevstruct.plot import _plt, plot_map

    plt = _plt()
    fig, ax = plt.subplots(figsize=(7, 7))
    ax.scatter(p2[::3, 0], p2[::3, 1], s=0.3, c="tab:orange", linewidths=0, label="scan 2 (aligned)")
    R = np.array([[c, -s], [s, c]])
    for w in maps[1]:
        q = np.array([w[:2], w[2:]]) @ R.T + [x, y]
        ax.plot(q[:, 0], q[:, 1], color="tab:blue", lw=1)
    plot_map({"walls": [{"p1": list(w[:2]), "p2": list(w[2:])} for w in maps[0]]}, ax=ax, points=pts[0][::3],
             title=f"pcl_room: scan 1 walls (red), scan 2 walls aligned (blue)")
    fig.savefig(out / "aligned.png", dpi=120)
    plt.close(fig)
    return res


def tdtk(out):
    import bevstruct as b
    from bevstruct.realdata import explained_share

    cfg = b.load_config(None, overrides={"detector": "hough"})
    ds = b.open_dataset(DATA / "3dtk")
    m, w = run(ds, cfg, out / "fused")
    res = {"walls": len(w), "wall_length_m": float(np.hypot(*(w[:, 2:] - w[:, :2]).T).sum()),
           "poses_xy_yaw": [[float(f.pose[0, 3]), float(f.pose[1, 3]),
                             float(np.degrees(np.arctan2(f.pose[1, 0], f.pose[0, 0])))] for f in ds]}
    res["scan_points_explained_by_fused_map"] = [explained_share(band_points(f, cfg), w, 0.10) for f in ds]
    return res


def scannet(out):
    import bevstruct as b
    from bevstruct.realdata import supported_bins

    cfg = b.load_config(None, overrides={"detector": "hough", "flatten.z_min_m": 1.0, "flatten.z_max_m": 2.2})
    ds = b.open_dataset(DATA / "scannet" / "scene0000_00.bin", columns=6)
    m, w = run(ds, cfg, out)
    pts = band_points(ds[0], cfg)
    L = np.hypot(*(w[:, 2:] - w[:, :2]).T)
    sup = np.array([b_.mean() for b_ in supported_bins(pts, w, 0.05, 0.05)])
    return {"walls": len(w), "wall_length_m": float(L.sum()), "length_median_m": float(np.median(L)) if len(L) else None,
            "walls_shorter_than_0.5m": int((L < 0.5).sum()), "per_wall_support": [round(float(v), 3) for v in sup],
            "walls_support_below_50pct": int((sup < 0.5).sum()), "band_points": len(pts)}


def ouster(out):
    import bevstruct as b
    from bevstruct.realdata import explained_share

    cfg = b.load_config(None, overrides={"detector": "hough"})
    ds = b.open_dataset(DATA / "ouster" / "OS-1-128_v2.3.0_1024x10_lb_n3.pcap")
    m, w = run(ds, cfg, out)
    return {"frames": len(ds), "points_per_frame": [len(f.points) for f in ds], "walls": len(w),
            "wall_length_m": float(np.hypot(*(w[:, 2:] - w[:, :2]).T).sum()),
            "frame_points_explained_by_fused_map": [explained_share(band_points(f, cfg), w, 0.10) for f in ds]}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", default="/tmp/real_3d")
    ap.add_argument("--only", nargs="+", default=["pcl_room", "3dtk", "scannet", "ouster"])
    ap.add_argument("--dilation", type=int, default=0, help="bev.dilation_px for pcl_room")
    a = ap.parse_args()
    global DILATION
    DILATION = a.dilation
    out = Path(a.out)
    fns = {"pcl_room": pcl_room, "3dtk": tdtk, "scannet": scannet, "ouster": ouster}
    summary = {}
    for k in a.only:
        (out / k).mkdir(parents=True, exist_ok=True)
        try:
            summary[k] = fns[k](out / k)
        except Exception as e:  # a row, not the end of the run
            summary[k] = {"error": f"{type(e).__name__}: {e}"}
        print(k, json.dumps(summary[k]), flush=True)
    (out / "summary.json").write_text(json.dumps(summary, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Validation metrics: rotated-IoU mAP50 and wall-segment F1 (by thickness).

Everything mirrors the C++ runner (include/bevstruct/detect/yolo_obb.hpp):
confidence threshold, class-aware rotated NMS on boxes whose short side is
floored at ``nms_min_side_px`` (thin duplicates of one wall overlap little
otherwise), and walls as the long-axis centre line of the box.

Wall match (metric, one-to-one, greedy by score): angle difference ≤ 10°,
perpendicular distance of the predicted midpoint to the true line
≤ max(0.15 m, band/2), and the 1D IoU of the predicted segment projected on
the true one ≥ 0.5.
"""
from __future__ import annotations

import math
from typing import Any, Dict, List, Sequence, Tuple, Union

import numpy as np


def _cross2(a: np.ndarray, b: np.ndarray) -> float:
    """z of the cross product of two 2D vectors (np.cross of 2D vectors is deprecated in NumPy 2)."""
    return float(a[0] * b[1] - a[1] * b[0])

#: A rotated box (cx, cy, w, h, θ): a sequence or a (5,) array.
Box = Union[Sequence[float], np.ndarray]


def box_corners(b: Box) -> np.ndarray:
    """(cx, cy, w, h, θ) → (4, 2) corners, counter-clockwise in a y-down image."""
    cx, cy, w, h, t = b
    c, s = math.cos(t), math.sin(t)
    v1 = np.array([c * w / 2, s * w / 2])
    v2 = np.array([-s * h / 2, c * h / 2])
    ctr = np.array([cx, cy])
    return np.stack([ctr + v1 + v2, ctr + v1 - v2, ctr - v1 - v2, ctr - v1 + v2])


def _area(p: np.ndarray) -> float:
    if len(p) < 3:
        return 0.0
    x, y = p[:, 0], p[:, 1]
    return 0.5 * abs(float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))))


def _clip(subject: List[np.ndarray], a: np.ndarray, b: np.ndarray, sign: float) -> List[np.ndarray]:
    out: List[np.ndarray] = []
    if not subject:
        return out

    def side(p):
        return sign * ((b[0] - a[0]) * (p[1] - a[1]) - (b[1] - a[1]) * (p[0] - a[0]))

    for i in range(len(subject)):
        cur, nxt = subject[i], subject[(i + 1) % len(subject)]
        sc, sn = side(cur), side(nxt)
        if sc >= 0:
            out.append(cur)
        if (sc >= 0) != (sn >= 0):
            t = sc / (sc - sn)
            out.append(cur + t * (nxt - cur))
    return out


def rotated_iou(b1: Box, b2: Box) -> float:
    """Exact IoU of two rotated rectangles (Sutherland–Hodgman clipping)."""
    inter = intersection_area(b1, b2)
    union = b1[2] * b1[3] + b2[2] * b2[3] - inter
    return float(inter / union) if union > 0 else 0.0


def intersection_area(b1: Box, b2: Box) -> float:
    """Exact intersection area of two rotated rectangles."""
    p, q = box_corners(b1), box_corners(b2)
    # Orientation of q decides which side is inside.
    sign = 1.0 if _cross2(q[1] - q[0], q[2] - q[1]) > 0 else -1.0
    poly = list(p)
    for i in range(4):
        poly = _clip(poly, q[i], q[(i + 1) % 4], sign)
        if not poly:
            return 0.0
    return _area(np.array(poly))


def _aabb(b: np.ndarray) -> np.ndarray:
    """(K, 5) → (K, 4) axis-aligned bounds [x0, y0, x1, y1]."""
    c, s = np.abs(np.cos(b[:, 4])), np.abs(np.sin(b[:, 4]))
    ex = (b[:, 2] * c + b[:, 3] * s) / 2
    ey = (b[:, 2] * s + b[:, 3] * c) / 2
    return np.stack([b[:, 0] - ex, b[:, 1] - ey, b[:, 0] + ex, b[:, 1] + ey], 1)


def nms_boxes(boxes: np.ndarray, min_side_px: float, max_short_side_px: float) -> np.ndarray:
    """The boxes NMS compares: both sides floored at min_side_px, then the short
    side capped at max(min_side_px, max_short_side_px), so the fat fragments and
    thin duplicates of one wall all become bands of one width along their centre lines."""
    bb = np.array(boxes, np.float64, copy=True).reshape(-1, 5)
    bb[:, 2:4] = np.maximum(bb[:, 2:4], min_side_px)
    cap = max(min_side_px, max_short_side_px)
    short = np.argmin(bb[:, 2:4], axis=1) + 2
    rows = np.arange(len(bb))
    bb[rows, short] = np.minimum(bb[rows, short], cap)
    return bb


def nms_rotated(boxes: np.ndarray, scores: np.ndarray, iou_thr: float, min_side_px: float,
                containment: float = 1.01, max_short_side_px: float = 1e9) -> List[int]:
    """Greedy NMS on :func:`nms_boxes`. A box is dropped when its IoU with a
    kept, higher-scoring box exceeds iou_thr, or when ≥ `containment` of its
    area lies inside one (a fragment of a longer wall); > 1 disables that."""
    if len(boxes) == 0:
        return []
    bb = nms_boxes(boxes, min_side_px, max_short_side_px)
    order = np.argsort(-scores, kind="stable")
    ab = _aabb(bb)
    keep: List[int] = []
    for i in order:
        ok = True
        for j in keep:
            if (ab[i, 0] > ab[j, 2] or ab[j, 0] > ab[i, 2] or ab[i, 1] > ab[j, 3] or ab[j, 1] > ab[i, 3]):
                continue
            inter = intersection_area(bb[i], bb[j])
            union = bb[i, 2] * bb[i, 3] + bb[j, 2] * bb[j, 3] - inter
            if (union > 0 and inter / union > iou_thr) or inter >= containment * bb[i, 2] * bb[i, 3]:
                ok = False
                break
        if ok:
            keep.append(int(i))
    return keep


def postprocess(out: np.ndarray, conf: float = 0.4, iou_thr: float = 0.45, min_side_px: float = 6.0,
                max_det: int = 100, containment: float = 0.6,
                max_short_side_px: float = 6.0, collinear_angle_deg: float = 10.0, collinear_dist_px: float = 5.0,
                collinear_overlap: float = 0.5) -> List[Tuple[int, float, np.ndarray]]:
    """One decoded output (4 + nc + 1, N) → [(class, score, (cx, cy, w, h, θ))]."""
    nc = out.shape[0] - 5
    cls = out[4:4 + nc]
    best = cls.argmax(0)
    sc = cls.max(0)
    sel = np.nonzero(sc >= conf)[0]
    if len(sel) > 2 * max_det:
        sel = sel[np.argsort(-sc[sel])[:2 * max_det]]
    dets = []
    for c in range(nc):
        s = sel[best[sel] == c]
        if len(s) == 0:
            continue
        b = np.stack([out[0, s], out[1, s], out[2, s], out[3, s], out[4 + nc, s]], 1)
        for k in nms_rotated(b, sc[s], iou_thr, min_side_px, containment, max_short_side_px):
            dets.append((c, float(sc[s][k]), b[k]))
    dets.sort(key=lambda d: -d[1])
    if collinear_dist_px > 0:
        dets = suppress_collinear(dets, 0, collinear_angle_deg, collinear_dist_px, collinear_overlap)
    return dets[:max_det]


def suppress_collinear(dets, wall_class: int = 0, max_angle_deg: float = 10.0, max_dist_px: float = 5.0,
                       min_overlap: float = 0.5):
    """Drops a wall (score order) whose centre line runs along a kept, stronger
    wall: angle ≤ max_angle_deg, its midpoint within max_dist_px of the kept
    line, and ≥ min_overlap of its length projecting onto the kept segment.
    Same rule as suppress_collinear_walls in yolo_obb.hpp."""
    kept: List[Any] = []
    segs: List[Tuple[np.ndarray, np.ndarray]] = []
    cos_t = math.cos(math.radians(max_angle_deg))
    for d in dets:
        if d[0] != wall_class:
            kept.append(d)
            continue
        p1, p2, _ = box_to_segment(d[2])
        L = float(np.hypot(*(p2 - p1)))
        drop = False
        for g1, g2 in segs:
            gd = g2 - g1
            gl = float(np.hypot(*gd))
            if gl < 1e-9 or L < 1e-9:
                continue
            gu = gd / gl
            if abs(float(np.dot(gu, (p2 - p1) / L))) < cos_t:
                continue
            if abs(float(np.dot((p1 + p2) / 2 - g1, np.array([-gu[1], gu[0]])))) > max_dist_px:
                continue
            a, b = sorted((float(np.dot(p1 - g1, gu)), float(np.dot(p2 - g1, gu))))
            if max(0.0, min(b, gl) - max(a, 0.0)) >= min_overlap * L:
                drop = True
                break
        if not drop:
            kept.append(d)
            segs.append((p1, p2))
    return kept


def average_precision(tp: np.ndarray, scores: np.ndarray, n_gt: int) -> float:
    """All-point interpolated AP (VOC 2010+)."""
    if n_gt == 0:
        return float("nan")
    if len(tp) == 0:
        return 0.0
    o = np.argsort(-scores, kind="stable")
    tp = tp[o]
    ctp, cfp = np.cumsum(tp), np.cumsum(1 - tp)
    rec = ctp / n_gt
    prec = ctp / np.maximum(ctp + cfp, 1e-9)
    mrec = np.concatenate([[0.0], rec, [1.0]])
    mpre = np.concatenate([[1.0], prec, [0.0]])
    for i in range(len(mpre) - 2, -1, -1):
        mpre[i] = max(mpre[i], mpre[i + 1])
    idx = np.nonzero(mrec[1:] != mrec[:-1])[0]
    return float(np.sum((mrec[idx + 1] - mrec[idx]) * mpre[idx + 1]))


def map50(preds: List[List[Tuple[int, float, np.ndarray]]], gts: List[List[Tuple[int, np.ndarray]]],
          nc: int = 2) -> Dict[str, float]:
    """Rotated-IoU mAP at 0.5 over images; preds per image (class, score,
    box), gts per image (class, box)."""
    aps = {}
    for c in range(nc):
        tps, scs, n_gt = [], [], 0
        for P, G in zip(preds, gts):
            g = [b for k, b in G if k == c]
            n_gt += len(g)
            used = [False] * len(g)
            for k, s, b in P:
                if k != c:
                    continue
                best, bj = 0.5, -1
                for j, gb in enumerate(g):
                    if used[j]:
                        continue
                    iou = rotated_iou(b, gb)
                    if iou >= best:
                        best, bj = iou, j
                if bj >= 0:
                    used[bj] = True
                tps.append(1.0 if bj >= 0 else 0.0)
                scs.append(s)
        aps[c] = average_precision(np.array(tps), np.array(scs), n_gt)
    vals = [v for v in aps.values() if not math.isnan(v)]
    return {"mAP50": float(np.mean(vals)) if vals else float("nan"),
            "AP50_wall": aps.get(0, float("nan")), "AP50_column": aps.get(1, float("nan"))}


def box_to_segment(b: Box) -> Tuple[np.ndarray, np.ndarray, float]:
    """Long-axis centre line: endpoints at the midpoints of the short edges,
    thickness = short side (same rule as the C++ runner)."""
    cx, cy, w, h, t = b
    if w >= h:
        d, L, th = np.array([math.cos(t), math.sin(t)]), w, h
    else:
        d, L, th = np.array([-math.sin(t), math.cos(t)]), h, w
    c = np.array([cx, cy])
    return c - d * L / 2, c + d * L / 2, th


def segments_match(p1, p2, g1, g2, band: float, max_angle_deg: float = 10.0, min_iou: float = 0.5,
                   max_dist: float = 0.15) -> bool:
    """Wall-segment match criterion (units of the inputs, metres here)."""
    gd = g2 - g1
    gl = float(np.hypot(*gd))
    pd = p2 - p1
    pl = float(np.hypot(*pd))
    if gl < 1e-9 or pl < 1e-9:
        return False
    gu, pu = gd / gl, pd / pl
    if abs(float(np.dot(gu, pu))) < math.cos(math.radians(max_angle_deg)):
        return False
    n = np.array([-gu[1], gu[0]])
    mid = (p1 + p2) / 2
    if abs(float(np.dot(mid - g1, n))) > max(max_dist, band / 2):
        return False
    a, b = sorted((float(np.dot(p1 - g1, gu)), float(np.dot(p2 - g1, gu))))
    inter = max(0.0, min(b, gl) - max(a, 0.0))
    union = max(b, gl) - min(a, 0.0)
    return inter / union >= min_iou


#: Bins of the visible band width [m]. The simulator floors boxes at 2 output px (10 cm at 5 cm/px), so
#: "thin" is the sharp thin-wall case at that floor.
THICKNESS_BINS = (("thin (<=12 cm)", 0.0, 0.121), ("medium (12-25 cm)", 0.121, 0.25), ("thick band (>=25 cm)", 0.25, 1e9))


def wall_f1(preds, gt_walls, m_per_px: Sequence[float], conf: float = 0.25) -> Dict[str, float]:
    """preds per image (class, score, box px); gt_walls per image [(p1 px,
    p2 px, band_m, thickness_m)]. Returns P/R/F1 overall and per visible band
    width bin (false positives binned by predicted thickness)."""
    tp = fp = fn = 0
    bins = {name: [0, 0, 0] for name, _, _ in THICKNESS_BINS}

    def bin_of(v):
        for name, lo, hi in THICKNESS_BINS:
            if lo <= v < hi:
                return name
        return THICKNESS_BINS[-1][0]

    for P, G, mpp in zip(preds, gt_walls, m_per_px):
        segs = [box_to_segment(b) for k, s, b in P if k == 0 and s >= conf]
        used = [False] * len(G)
        for p1, p2, th in segs:
            hit = -1
            for j, (g1, g2, band, _) in enumerate(G):
                if not used[j] and segments_match(p1 * mpp, p2 * mpp, g1 * mpp, g2 * mpp, band):
                    hit = j
                    break
            if hit >= 0:
                used[hit] = True
                tp += 1
                bins[bin_of(G[hit][2])][0] += 1
            else:
                fp += 1
                bins[bin_of(th * mpp)][1] += 1
        for j, u in enumerate(used):
            if not u:
                fn += 1
                bins[bin_of(G[j][2])][2] += 1

    def prf(t, f, n):
        p = t / (t + f) if t + f else float("nan")
        r = t / (t + n) if t + n else float("nan")
        f1 = 2 * p * r / (p + r) if (t and p + r) else 0.0
        return p, r, f1

    p, r, f1 = prf(tp, fp, fn)
    res = {"wall_P": p, "wall_R": r, "wall_F1": f1, "wall_tp": tp, "wall_fp": fp, "wall_fn": fn}
    for name, (t, f, n) in bins.items():
        bp, br, bf = prf(t, f, n)
        res[f"F1 {name}"] = bf
        res[f"R {name}"] = br
        res[f"n_gt {name}"] = t + n
    return res

"""Target assignment and loss of the OBB detector.

Boxes are (cx, cy, w, h, θ) in input pixels, regularised so that w ≥ h and
θ ∈ [−π/4, 3π/4) (the range of the head).

Assignment (static, FCOS-like, chosen for thin walls): anchor n (centre p,
stride s) is a candidate of ground-truth box g when, in g's frame,
    |l_x| ≤ w/2 + s/4   (along the wall, the head allows l, r ≥ −s/2)
    |l_y| ≤ min(max(h/2, s/2), s)   (across: a 1-px wall still gets anchors)
and its regression range m = w/2 + |l_x| fits the level (P3 ≤ 64 px,
48 < P4 ≤ 160, P5 > 128). An anchor claimed by several boxes takes the smallest.
A box left without anchors gets the one nearest its centre at its level.

Loss = w_cls · BCE(all anchors, targets)/N_pos + w_box · mean(1 − ProbIoU)
over positives. With ``iou_aware`` (the default since the second training stage)
a positive's class target is its detached ProbIoU with its box instead of 1
(the quality target of VarifocalNet / YOLOv8's task-aligned loss): a fragment
or an offset duplicate of a wall then learns a lower score than the anchor that
fits the whole wall, so the score ranks boxes by fit and NMS keeps the best. ProbIoU (Llerena et al. 2021) models a box as a Gaussian with
Σ = R diag(w²/12, h²/12) Rᵀ; it is invariant to the (w, h, θ) ↔ (h, w, θ+π/2)
and θ ↔ θ+π ambiguities, so no angle wrap-around enters the loss.
"""
from __future__ import annotations

import math
from typing import Tuple

import torch
import torch.nn.functional as F

LEVEL_RANGES = ((0.0, 64.0), (48.0, 160.0), (128.0, 1e9))


def regularize(b: torch.Tensor) -> torch.Tensor:
    """(…, 5) boxes → w ≥ h, θ ∈ [−π/4, 3π/4)."""
    x, y, w, h, t = b.unbind(-1)
    swap = w < h
    w2, h2 = torch.where(swap, h, w), torch.where(swap, w, h)
    t = torch.where(swap, t + math.pi / 2, t)
    t = torch.remainder(t + math.pi / 4, math.pi) - math.pi / 4
    return torch.stack([x, y, w2, h2, t], -1)


def corners_to_xywht(c: torch.Tensor) -> torch.Tensor:
    """(…, 4, 2) rectangle corners (label order) → regularised (…, 5)."""
    ctr = c.mean(-2)
    e1 = c[..., 1, :] - c[..., 0, :]
    e2 = c[..., 2, :] - c[..., 1, :]
    w, h = e1.norm(dim=-1), e2.norm(dim=-1)
    t = torch.atan2(e1[..., 1], e1[..., 0])
    return regularize(torch.stack([ctr[..., 0], ctr[..., 1], w, h, t], -1))


def _cov(b: torch.Tensor):
    a, bb = b[..., 2].pow(2) / 12, b[..., 3].pow(2) / 12
    c, s = torch.cos(b[..., 4]), torch.sin(b[..., 4])
    return a * c * c + bb * s * s, a * s * s + bb * c * c, (a - bb) * c * s


def probiou(b1: torch.Tensor, b2: torch.Tensor, eps: float = 1e-7) -> torch.Tensor:
    """ProbIoU = 1 − Hellinger distance between the boxes' Gaussians (…, 5)."""
    x1, y1 = b1[..., 0], b1[..., 1]
    x2, y2 = b2[..., 0], b2[..., 1]
    a1, bb1, c1 = _cov(b1)
    a2, bb2, c2 = _cov(b2)
    A, B, C = a1 + a2, bb1 + bb2, c1 + c2
    det = A * B - C * C
    t1 = (A * (y1 - y2).pow(2) + B * (x1 - x2).pow(2)) / (det + eps) * 0.25
    t2 = (C * (x2 - x1) * (y1 - y2)) / (det + eps) * 0.5
    # +eps inside the root: sqrt'(0) = inf would turn a degenerate box into NaN gradients.
    t3 = torch.log(det / (4 * torch.sqrt((a1 * bb1 - c1 * c1).clamp(0) * (a2 * bb2 - c2 * c2).clamp(0) + 1e-9) + eps)
                   + eps) * 0.5
    bd = (t1 + t2 + t3).clamp(eps, 100.0)
    return 1 - torch.sqrt(1 - torch.exp(-bd) + eps)


def assign(gt: torch.Tensor, gt_cls: torch.Tensor, gt_mask: torch.Tensor, anchors: torch.Tensor,
           strides: torch.Tensor, level: torch.Tensor) -> Tuple[torch.Tensor, torch.Tensor]:
    """gt (B, G, 5), gt_cls (B, G), gt_mask (B, G) bool, anchors (2, N),
    strides (N,), level (N,) → (index of the assigned box (B, N), −1 = none;
    positive mask (B, N))."""
    Bn, G, _ = gt.shape
    N = anchors.shape[1]
    if G == 0:
        z = torch.full((Bn, N), -1, dtype=torch.long)
        return z, z >= 0
    cx, cy, w, h, t = [v[..., None] for v in gt.unbind(-1)]  # (B, G, 1)
    dx, dy = anchors[0] - cx, anchors[1] - cy
    c, s = torch.cos(t), torch.sin(t)
    lx, ly = dx * c + dy * s, -dx * s + dy * c
    st = strides[None, None]
    inside = (lx.abs() <= w / 2 + st / 4) & (ly.abs() <= torch.minimum(torch.maximum(h / 2, st / 2), st))
    m = w / 2 + lx.abs()
    lo = torch.tensor([r[0] for r in LEVEL_RANGES])[level][None, None]
    hi = torch.tensor([r[1] for r in LEVEL_RANGES])[level][None, None]
    ok = inside & (m > lo) & (m <= hi) & gt_mask[..., None]
    area = (w * h).expand(-1, -1, N)
    area = torch.where(ok, area, torch.full_like(area, float("inf")))
    best_area, idx = area.min(1)  # (B, N)
    idx = torch.where(torch.isfinite(best_area), idx, torch.full_like(idx, -1))
    # Boxes without anchors: nearest anchor at their level.
    has = torch.zeros(Bn, G, dtype=torch.bool)
    for b in range(Bn):
        v = idx[b][idx[b] >= 0]
        has[b, v] = True
    need = gt_mask & ~has
    if need.any():
        d2 = dx.pow(2) + dy.pow(2)  # (B, G, N)
        half = gt[..., 2] / 2
        lvl_of = torch.where(half <= 64, 0, torch.where(half <= 160, 1, 2))  # (B, G)
        for b, g in need.nonzero().tolist():
            dd = torch.where(level == lvl_of[b, g], d2[b, g], torch.full_like(d2[b, g], float("inf")))
            n = int(dd.argmin())
            if idx[b, n] < 0:
                idx[b, n] = g
    return idx, idx >= 0


class ObbLoss:
    """The training loss; see the module docstring."""

    def __init__(self, input_px: int, nc: int = 2, w_box: float = 5.0, w_cls: float = 1.0,
                 min_h_px: float = 2.0, iou_aware: bool = True):
        from .model import STRIDES, make_anchors

        self.anchors, self.strides = make_anchors(input_px)
        self.level = torch.cat([torch.full(((input_px // s) ** 2,), i, dtype=torch.long)
                                for i, s in enumerate(STRIDES)])
        self.strides2 = self.strides[None, None].expand(1, 2, -1)
        self.nc, self.w_box, self.w_cls, self.min_h = nc, w_box, w_cls, min_h_px
        self.iou_aware = iou_aware

    def __call__(self, raw: torch.Tensor, gt: torch.Tensor, gt_cls: torch.Tensor, gt_mask: torch.Tensor):
        from .model import ObbNet

        xy, wh, ang, logits = ObbNet.decode(raw, self.anchors[None], self.strides2)
        pred = torch.cat([xy, wh, ang], 1).permute(0, 2, 1)  # (B, N, 5)
        with torch.no_grad():
            idx, pos = assign(gt, gt_cls, gt_mask, self.anchors, self.strides, self.level)
        npos = max(int(pos.sum()), 1)
        tgt = torch.zeros_like(logits)  # (B, nc, N)
        if pos.any():
            b_i, n_i = pos.nonzero(as_tuple=True)
            g_i = idx[b_i, n_i]
            gtb = gt[b_i, g_i].clone()
            gtb[:, 2:4] = gtb[:, 2:4].clamp(min=self.min_h)
            iou = probiou(pred[b_i, n_i], gtb)
            q = iou.detach().clamp(0.0, 1.0) if self.iou_aware else torch.ones_like(iou)
            tgt[b_i, gt_cls[b_i, g_i].long(), n_i] = q
            l_box = (1 - iou).mean()
        else:
            l_box = pred.sum() * 0
        l_cls = F.binary_cross_entropy_with_logits(logits, tgt, reduction="sum") / npos
        return self.w_box * l_box + self.w_cls * l_cls, {"box": float(l_box), "cls": float(l_cls), "npos": npos}

"""Seeded, resumable training of the bevstruct OBB detector on CPU.

    python -m bevstruct.train.train_yolo train  --data DIR --size s --epochs 30 --out runs/yolo_s
    python -m bevstruct.train.train_yolo train  ... --resume          # continue from OUT/last.pt
    python -m bevstruct.train.train_yolo eval   --ckpt OUT/best.pt --data DIR
    python -m bevstruct.train.train_yolo export --ckpt OUT/best.pt --onnx models/yolo_obb.onnx --input-px 320

DIR is an Ultralytics OBB dataset (images/{train,val}, labels/{train,val});
meta/val/*.json (written by bevstruct.train.synth) adds the metric wall
thickness for the per-thickness F1, otherwise the label's short side is used.
Everything random is seeded by --seed (shuffling, augmentation, init).
"""
from __future__ import annotations

import argparse
import glob
import json
import math
import os
import time
from typing import Any, Dict, List, Optional

import numpy as np
import torch

from ..yolo_labels import read_obb_labels
from . import metrics
from .loss import ObbLoss, corners_to_xywht
from .model import SIZES, ObbNet, count_params, export_onnx


# ---------------------------------------------------------------------------
# Data
# ---------------------------------------------------------------------------
class ObbDataset:
    """All images of one split in memory as uint8 (N, S, S); labels as
    (class, (4, 2) corners in input pixels)."""

    def __init__(self, root: str, split: str, input_px: int, limit: Optional[int] = None):
        from PIL import Image

        files = sorted(glob.glob(os.path.join(root, "images", split, "*.png")))
        if limit:
            files = files[:limit]
        if not files:
            raise FileNotFoundError(f"no images in {os.path.join(root, 'images', split)}")
        self.input_px = input_px
        self.images = np.zeros((len(files), input_px, input_px), np.uint8)
        self.labels: List[List] = []
        self.meta: List[Optional[dict]] = []
        yaml_mpp = None
        yp = os.path.join(root, "data.yaml")
        if os.path.exists(yp):
            for line in open(yp):
                if line.startswith("m_per_input_px:"):
                    yaml_mpp = float(line.split(":")[1])
        for i, f in enumerate(files):
            im = Image.open(f).convert("L")
            if im.size != (input_px, input_px):
                im = im.resize((input_px, input_px), Image.Resampling.BOX)
            self.images[i] = np.asarray(im)
            name = os.path.splitext(os.path.basename(f))[0]
            lab = []
            lp = os.path.join(root, "labels", split, name + ".txt")
            if os.path.exists(lp):  # an image without a label file has no boxes (Ultralytics' rule)
                cls, corners = read_obb_labels(lp)
                lab = [(int(c), p * input_px) for c, p in zip(cls, corners)]
            self.labels.append(lab)
            mp = os.path.join(root, "meta", split, name + ".json")
            m = json.load(open(mp)) if os.path.exists(mp) else None
            if m is None and yaml_mpp:
                m = {"m_per_input_px": yaml_mpp}
            self.meta.append(m)

    def __len__(self):
        return len(self.images)

    def batch(self, idx, rng: Optional[np.random.Generator], crop_px: Optional[int] = None):
        """Stacks images (B, 1, S, S) float in [0, 1] and padded boxes; random
        dihedral augmentation (flips, transpose) and a random crop_px square
        crop (walls clipped to it, columns kept by centre) when rng is given."""
        S = self.input_px
        imgs, boxes = [], []
        for i in idx:
            im = self.images[i]
            cs = [(c, p.copy()) for c, p in self.labels[i]]
            if rng is not None:
                fx, fy, tr = rng.random(3) < 0.5
                if tr:
                    im = im.T
                    for _, p in cs:
                        p[:] = p[:, ::-1].copy()
                if fx:
                    im = im[:, ::-1]
                    for _, p in cs:
                        p[:, 0] = S - p[:, 0]
                if fy:
                    im = im[::-1, :]
                    for _, p in cs:
                        p[:, 1] = S - p[:, 1]
            bx = [(c, corners_to_xywht(torch.from_numpy(p).float()).numpy()) for c, p in cs]
            bx = [(c, v) for c, v in bx if v[2] >= 1.0 and v[3] >= 0.5 and np.all(np.isfinite(v))]
            if rng is not None and crop_px and crop_px < S:
                ox, oy = rng.integers(0, S - crop_px + 1, 2)
                im = im[oy:oy + crop_px, ox:ox + crop_px]
                bx = [b for b in (_crop_box(c, v, ox, oy, crop_px) for c, v in bx) if b is not None]
            imgs.append(np.ascontiguousarray(im))
            boxes.append(bx)
        x = torch.from_numpy(np.stack(imgs)[:, None].astype(np.float32) / 255.0)
        G = max(1, max(len(b) for b in boxes))
        gt = torch.zeros(len(idx), G, 5)
        gc = torch.zeros(len(idx), G, dtype=torch.long)
        gm = torch.zeros(len(idx), G, dtype=torch.bool)
        for k, b in enumerate(boxes):
            if b:
                gt[k, :len(b)] = torch.from_numpy(np.stack([v for _, v in b])).float()
                gc[k, :len(b)] = torch.tensor([c for c, _ in b])
                gm[k, :len(b)] = True
        return x, gt, gc, gm


def _crop_box(c: int, b: np.ndarray, ox: int, oy: int, T: int):
    """Box (cx, cy, w, h, θ) into a crop at (ox, oy) of side T: a wall's centre
    line is clipped to the crop (Liang–Barsky), a column is kept by its centre."""
    b = b.copy()
    b[0] -= ox
    b[1] -= oy
    if c != 0:
        return (c, b) if (0 <= b[0] < T and 0 <= b[1] < T) else None
    p1, p2, _ = metrics.box_to_segment(b)
    d = p2 - p1
    t0, t1 = 0.0, 1.0
    for pk, qk in ((-d[0], p1[0]), (d[0], T - p1[0]), (-d[1], p1[1]), (d[1], T - p1[1])):
        if abs(pk) < 1e-12:
            if qk < 0:
                return None
            continue
        r = qk / pk
        if pk < 0:
            t0 = max(t0, r)
        else:
            t1 = min(t1, r)
        if t0 > t1:
            return None
    q1, q2 = p1 + t0 * d, p1 + t1 * d
    L = float(np.hypot(*(q2 - q1)))
    if L < 4.0:
        return None
    ctr = (q1 + q2) / 2
    return c, np.array([ctr[0], ctr[1], max(L, b[3]), b[3], b[4]], np.float32)


# ---------------------------------------------------------------------------
# Evaluation
# ---------------------------------------------------------------------------
@torch.no_grad()
def predict(model: ObbNet, x: torch.Tensor) -> np.ndarray:
    """Decoded Ultralytics-layout output (B, 4 + nc + 1, N) for a batch."""
    from .model import make_anchors

    anc, st = make_anchors(x.shape[-1])
    raw = model.raw(x)
    xy, wh, ang, logits = model.decode(raw, anc[None], st[None, None].expand(1, 2, -1))
    return torch.cat([xy, wh, torch.sigmoid(logits), ang], 1).numpy()


def evaluate(model: ObbNet, ds: ObbDataset, conf: float = 0.4, limit: Optional[int] = None,
             batch: int = 16) -> Dict[str, float]:
    """mAP50 (rotated IoU) and wall-segment F1 (metric, by thickness)."""
    model.eval()
    n = len(ds) if limit is None else min(limit, len(ds))
    preds_map, preds_f1, gts, gwalls, mpps = [], [], [], [], []
    t0 = time.time()
    for s in range(0, n, batch):
        idx = list(range(s, min(n, s + batch)))
        x, _, _, _ = ds.batch(idx, None)
        out = predict(model, x)
        for k, i in enumerate(idx):
            dets = metrics.postprocess(out[k], conf=0.05)
            preds_map.append(dets)
            preds_f1.append([d for d in dets if d[1] >= conf])
            g, gw = [], []
            meta = ds.meta[i] or {}
            mw = meta.get("walls")
            wi = 0
            for c, p in ds.labels[i]:
                b = corners_to_xywht(torch.from_numpy(p).float()).numpy()
                g.append((c, b))
                if c == 0:
                    p1, p2, th = metrics.box_to_segment(b)
                    mpp = meta.get("m_per_input_px", 0.05)
                    band = mw[wi]["band_m"] if mw and wi < len(mw) else th * mpp
                    thick = mw[wi]["thickness_m"] if mw and wi < len(mw) else th * mpp
                    gw.append((p1, p2, band, thick))
                    wi += 1
            gts.append(g)
            gwalls.append(gw)
            mpps.append((ds.meta[i] or {}).get("m_per_input_px", 0.05))
    res = metrics.map50(preds_map, gts)
    res.update(metrics.wall_f1(preds_f1, gwalls, mpps, conf=conf))
    res["eval_images"] = n
    res["eval_s"] = time.time() - t0
    model.train()
    return res


# ---------------------------------------------------------------------------
# Training
# ---------------------------------------------------------------------------
class Ema:
    """Exponential moving average of the weights (decay ramps up)."""

    def __init__(self, model: ObbNet, decay: float = 0.998, tau: float = 300.0):
        import copy

        self.m = copy.deepcopy(model).eval()
        for p in self.m.parameters():
            p.requires_grad_(False)
        self.decay, self.tau, self.updates = decay, tau, 0

    @torch.no_grad()
    def update(self, model: ObbNet):
        self.updates += 1
        d = self.decay * (1 - math.exp(-self.updates / self.tau))
        msd = model.state_dict()
        for k, v in self.m.state_dict().items():
            if v.dtype.is_floating_point:
                v.mul_(d).add_(msd[k].detach(), alpha=1 - d)
            else:
                v.copy_(msd[k])


def train(a) -> None:
    torch.set_num_threads(a.threads)
    torch.manual_seed(a.seed)
    os.makedirs(a.out, exist_ok=True)
    cfg = SIZES[a.size]
    model = ObbNet(cfg)
    tr = ObbDataset(a.data, "train", a.input_px, a.limit)
    va = ObbDataset(a.data, "val", a.input_px)
    steps_per_epoch = len(tr) // a.batch
    total = steps_per_epoch * a.epochs
    opt = torch.optim.AdamW(model.parameters(), lr=a.lr, weight_decay=a.wd)
    ema = Ema(model)
    start_epoch, history, best, t_used = 0, [], -1.0, 0.0
    last = os.path.join(a.out, "last.pt")
    if a.resume and os.path.exists(last):
        ck = torch.load(last)
        model.load_state_dict(ck["model"])
        ema.m.load_state_dict(ck["ema"])
        ema.updates = ck["ema_updates"]
        opt.load_state_dict(ck["opt"])
        start_epoch, history, best, t_used = ck["epoch"] + 1, ck["history"], ck["best"], ck["train_s"]
        print(f"[train] resumed at epoch {start_epoch}", flush=True)
    loss_fn = ObbLoss(a.crop_px or a.input_px, iou_aware=(a.cls_target == "iou"))
    print(f"[train] size {a.size} params {count_params(model)} train {len(tr)} val {len(va)} "
          f"epochs {a.epochs} batch {a.batch}", flush=True)
    with open(os.path.join(a.out, "args.json"), "w") as f:
        json.dump({**vars(a), "model": model.config_dict()}, f, indent=1)
    if a.channels_last:
        model = model.to(memory_format=torch.channels_last)  # type: ignore[call-overload]  # torch's stub of Module.to omits memory_format
    model.train()
    for ep in range(start_epoch, a.epochs):
        t0 = time.time()
        rng = np.random.default_rng([a.seed, ep])
        perm = rng.permutation(len(tr))
        agg = {"loss": 0.0, "box": 0.0, "cls": 0.0}
        skipped = 0
        for it in range(steps_per_epoch):
            step = ep * steps_per_epoch + it
            lr = a.lr * (min(1.0, (step + 1) / a.warmup) * (0.5 * (1 + math.cos(math.pi * step / total)) * 0.99 + 0.01))
            for g in opt.param_groups:
                g["lr"] = lr
            x, gt, gc, gm = tr.batch(perm[it * a.batch:(it + 1) * a.batch], rng, a.crop_px)
            loss, parts = loss_fn(model.raw(x), gt, gc, gm)
            opt.zero_grad(set_to_none=True)
            if not torch.isfinite(loss):  # never step on a non-finite loss; counted in the log
                skipped += 1
                continue
            loss.backward()
            if not all(torch.isfinite(p.grad).all() for p in model.parameters() if p.grad is not None):
                skipped += 1
                opt.zero_grad(set_to_none=True)
                continue
            torch.nn.utils.clip_grad_norm_(model.parameters(), 10.0)
            opt.step()
            ema.update(model)
            agg["loss"] += float(loss)
            agg["box"] += parts["box"]
            agg["cls"] += parts["cls"]
            if it % 50 == 0:
                print(f"[train] ep {ep} it {it}/{steps_per_epoch} loss {float(loss):.4f} box {parts['box']:.4f} "
                      f"cls {parts['cls']:.4f} lr {lr:.2e} {(it + 1) * a.batch / (time.time() - t0):.1f} img/s",
                      flush=True)
        dt = time.time() - t0
        t_used += dt
        row = {"epoch": ep, "train_s": dt, "skipped_steps": skipped,
               **{k: v / max(1, steps_per_epoch - skipped) for k, v in agg.items()}}
        if (ep + 1) % a.eval_every == 0 or ep + 1 == a.epochs:
            row.update(evaluate(ema.m, va, limit=a.eval_limit))
            score = row["wall_F1"] + row["mAP50"]
            if score > best:
                best = score
                torch.save({"ema": ema.m.state_dict(), "model_cfg": model.config_dict(), "epoch": ep,
                            "metrics": row}, os.path.join(a.out, "best.pt"))
        history.append(row)
        print(f"[train] epoch {ep} done in {dt:.0f}s: " + json.dumps(row), flush=True)
        torch.save({"model": model.state_dict(), "ema": ema.m.state_dict(), "ema_updates": ema.updates,
                    "opt": opt.state_dict(), "epoch": ep, "history": history, "best": best, "train_s": t_used,
                    "model_cfg": model.config_dict()}, last + ".tmp")
        os.replace(last + ".tmp", last)
        torch.save({"ema": ema.m.state_dict(), "model_cfg": model.config_dict(), "epoch": ep},
                   os.path.join(a.out, "ema_last.pt"))
    final = evaluate(ema.m, va)
    final.update({"epochs": a.epochs, "train_s_total": t_used, "params": count_params(model), "size": a.size})
    with open(os.path.join(a.out, "metrics.json"), "w") as f:
        json.dump({"final_ema_last": final, "history": history}, f, indent=1)
    print("[train] final " + json.dumps(final), flush=True)


def load_ckpt(path: str) -> ObbNet:
    from .model import ModelConfig

    ck = torch.load(path, map_location="cpu")
    c = ck["model_cfg"]
    kw: Dict[str, Any] = {k: tuple(v) if isinstance(v, list) else v for k, v in c.items()}
    cfg = ModelConfig(**kw)
    m = ObbNet(cfg)
    m.load_state_dict(ck["ema"])
    return m.eval()


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description="bevstruct YOLO-OBB trainer")
    sub = ap.add_subparsers(dest="cmd", required=True)
    t = sub.add_parser("train")
    t.add_argument("--data", required=True)
    t.add_argument("--out", required=True)
    t.add_argument("--size", default="s", choices=sorted(SIZES))
    t.add_argument("--epochs", type=int, default=30)
    t.add_argument("--batch", type=int, default=16)
    t.add_argument("--input-px", type=int, default=320)
    t.add_argument("--crop-px", type=int, default=256, help="random training crop (0 = none); multiple of 32")
    t.add_argument("--lr", type=float, default=2e-3)
    t.add_argument("--wd", type=float, default=5e-4)
    t.add_argument("--warmup", type=int, default=200)
    t.add_argument("--seed", type=int, default=0)
    t.add_argument("--threads", type=int, default=2)
    t.add_argument("--limit", type=int, default=None, help="use only the first N training images")
    t.add_argument("--eval-every", type=int, default=5)
    t.add_argument("--eval-limit", type=int, default=200)
    t.add_argument("--resume", action="store_true")
    t.add_argument("--cls-target", choices=("iou", "binary"), default="iou",
                   help="class target of a positive anchor: its ProbIoU (default) or 1 (the first stage of the shipped model)")
    t.add_argument("--channels-last", type=int, default=1)
    e = sub.add_parser("eval")
    e.add_argument("--ckpt", required=True)
    e.add_argument("--data", required=True)
    e.add_argument("--input-px", type=int, default=320)
    e.add_argument("--conf", type=float, default=0.4, help="class score threshold (the C++ runner default)")
    e.add_argument("--limit", type=int, default=None)
    e.add_argument("--threads", type=int, default=2)
    e.add_argument("--json", default=None)
    x = sub.add_parser("export")
    x.add_argument("--ckpt", required=True)
    x.add_argument("--onnx", required=True)
    x.add_argument("--input-px", type=int, default=320)
    a = ap.parse_args(argv)
    if a.cmd == "train":
        train(a)
    elif a.cmd == "eval":
        torch.set_num_threads(a.threads)
        r = evaluate(load_ckpt(a.ckpt), ObbDataset(a.data, "val", a.input_px, a.limit), conf=a.conf)
        print(json.dumps(r, indent=1))
        if a.json:
            with open(a.json, "w") as f:
                json.dump(r, f, indent=1)
    else:
        export_onnx(load_ckpt(a.ckpt), a.onnx, a.input_px)
        print(a.onnx)


if __name__ == "__main__":
    main()

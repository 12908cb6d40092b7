"""A small YOLOv8-style anchor-free oriented-box detector, written for bevstruct.

Backbone (Conv-BN-ReLU, C2f blocks, SPPF) → PAN neck over strides 8, 16, 32 →
decoupled heads (box+angle, class) per level. No DFL, so the export stays
simple and loads in OpenCV 4.6's ONNX importer.

Per anchor (centre p at ((j+0.5)·s, (i+0.5)·s), stride s) the box branch gives
raw (r_l, r_r, r_o, r_h, r_a); decoding (the same code in training and export):
    θ  = (σ(r_a) − 0.25)·π                      ∈ [−π/4, 3π/4)
    l  = 16·s·σ(r_l)² − s/2,  r = 16·s·σ(r_r)² − s/2   along the box axis (cos θ, sin θ)
    o  = s·tanh(r_o)                             offset across the axis
    h  = 16·s·σ(r_h)²                            size across the axis
    centre = p + R(θ)·((r − l)/2, o),  w = l + r
The export produces the Ultralytics OBB layout [1, 4 + nc + 1, N]:
(cx, cy, w, h) in input pixels (edge coordinates), nc sigmoid scores, θ [rad].

OpenCV-4.6 importer rules followed here (each checked against it): slicing, never
chunk; anchors and strides baked as one pre-expanded constant each; no TopK.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Tuple

import torch
import torch.nn as nn

NC = 2  # 0 wall, 1 column
STRIDES = (8, 16, 32)


@dataclass
class ModelConfig:
    """Width/depth of the network."""
    name: str = "s"                         #: size tag
    widths: Tuple[int, ...] = (16, 32, 48, 64, 96)  #: stem, P2, P3, P4, P5 channels
    depths: Tuple[int, ...] = (1, 1, 1, 1)  #: bottlenecks in the C2f at P2..P5
    head_ch: int = 32                       #: channels of the head branches
    in_ch: int = 1                          #: input channels (binary BEV)
    nc: int = NC                            #: classes


SIZES = {
    "xs": ModelConfig("xs", (8, 16, 32, 48, 64), (1, 1, 1, 1), 24),
    "s": ModelConfig("s", (16, 32, 48, 64, 96), (1, 1, 1, 1), 32),
    "m": ModelConfig("m", (16, 32, 64, 96, 128), (1, 1, 1, 1), 48),
}


class Conv(nn.Module):
    def __init__(self, c1, c2, k=3, s=1):
        super().__init__()
        self.conv = nn.Conv2d(c1, c2, k, s, k // 2, bias=False)
        self.bn = nn.BatchNorm2d(c2, eps=1e-3, momentum=0.03)
        self.act = nn.ReLU(inplace=True)  # fused into the conv by OpenCV DNN; SiLU costs a separate Sigmoid+Mul

    def forward(self, x):
        return self.act(self.bn(self.conv(x)))


class Bottleneck(nn.Module):
    def __init__(self, c):
        super().__init__()
        self.cv1, self.cv2 = Conv(c, c, 3), Conv(c, c, 3)

    def forward(self, x):
        return x + self.cv2(self.cv1(x))


class C2f(nn.Module):
    """Split in two halves by slicing (not chunk: OpenCV 4.6 rejects its export)."""

    def __init__(self, c1, c2, n=1):
        super().__init__()
        self.c = c2 // 2
        self.cv1 = Conv(c1, 2 * self.c, 1)
        self.cv2 = Conv((2 + n) * self.c, c2, 1)
        self.m = nn.ModuleList(Bottleneck(self.c) for _ in range(n))

    def forward(self, x):
        y = self.cv1(x)
        ys = [y[:, : self.c], y[:, self.c:]]
        for m in self.m:
            ys.append(m(ys[-1]))
        return self.cv2(torch.cat(ys, 1))


class SPPF(nn.Module):
    def __init__(self, c1, c2, k=5):
        super().__init__()
        c = c1 // 2
        self.cv1, self.cv2 = Conv(c1, c, 1), Conv(4 * c, c2, 1)
        self.m = nn.MaxPool2d(k, 1, k // 2)

    def forward(self, x):
        x = self.cv1(x)
        y1 = self.m(x)
        y2 = self.m(y1)
        return self.cv2(torch.cat([x, y1, y2, self.m(y2)], 1))


def make_anchors(input_px: int, strides=STRIDES, device="cpu"):
    """Anchor centres (2, N) in input edge coordinates and strides (N,), levels
    concatenated in order, row-major inside a level."""
    pts, st = [], []
    for s in strides:
        n = input_px // s
        ys, xs = torch.meshgrid(torch.arange(n, device=device), torch.arange(n, device=device), indexing="ij")
        pts.append(torch.stack([xs.reshape(-1), ys.reshape(-1)], 0).float().add(0.5).mul(s))
        st.append(torch.full((n * n,), float(s), device=device))
    return torch.cat(pts, 1), torch.cat(st, 0)


class ObbNet(nn.Module):
    def __init__(self, cfg: ModelConfig = SIZES["s"]):
        super().__init__()
        self.cfg = cfg
        w, d = cfg.widths, cfg.depths
        self.stem = Conv(cfg.in_ch, w[0], 3, 2)                                   # /2
        self.b2 = nn.Sequential(Conv(w[0], w[1], 3, 2), C2f(w[1], w[1], d[0]))    # /4
        self.b3 = nn.Sequential(Conv(w[1], w[2], 3, 2), C2f(w[2], w[2], d[1]))    # /8
        self.b4 = nn.Sequential(Conv(w[2], w[3], 3, 2), C2f(w[3], w[3], d[2]))    # /16
        self.b5 = nn.Sequential(Conv(w[3], w[4], 3, 2), C2f(w[4], w[4], d[3]), SPPF(w[4], w[4]))  # /32
        self.up = nn.Upsample(scale_factor=2, mode="nearest")
        self.n4 = C2f(w[4] + w[3], w[3])
        self.n3 = C2f(w[3] + w[2], w[2])
        self.d3 = Conv(w[2], w[2], 3, 2)
        self.m4 = C2f(w[2] + w[3], w[3])
        self.d4 = Conv(w[3], w[3], 3, 2)
        self.m5 = C2f(w[3] + w[4], w[4])
        hc = cfg.head_ch
        self.box = nn.ModuleList(nn.Sequential(Conv(c, hc, 3), Conv(hc, hc, 3), nn.Conv2d(hc, 5, 1))
                                 for c in (w[2], w[3], w[4]))
        self.cls = nn.ModuleList(nn.Sequential(Conv(c, hc, 3), Conv(hc, hc, 3), nn.Conv2d(hc, cfg.nc, 1))
                                 for c in (w[2], w[3], w[4]))
        self._init_bias()
        # Export constants (filled by set_export_size).
        self.export_px = 0
        self.register_buffer("anc_const", torch.zeros(1, 2, 0), persistent=False)
        self.register_buffer("str_const", torch.zeros(1, 2, 0), persistent=False)

    def _init_bias(self):
        for s, b, c in zip(STRIDES, self.box, self.cls):
            c[-1].bias.data[:] = math.log(5 / self.cfg.nc / (320 / s) ** 2)  # few objects per image
            b[-1].bias.data[:] = 0.0

    def features(self, x):
        x2 = self.b2(self.stem(x))
        p3 = self.b3(x2)
        p4 = self.b4(p3)
        p5 = self.b5(p4)
        t4 = self.n4(torch.cat([self.up(p5), p4], 1))
        o3 = self.n3(torch.cat([self.up(t4), p3], 1))
        o4 = self.m4(torch.cat([self.d3(o3), t4], 1))
        o5 = self.m5(torch.cat([self.d4(o4), p5], 1))
        return [o3, o4, o5]

    def raw(self, x):
        """(B, 5 + nc, N) raw head outputs, levels concatenated."""
        outs = []
        for f, b, c in zip(self.features(x), self.box, self.cls):
            y = torch.cat([b(f), c(f)], 1)
            outs.append(y.reshape(y.shape[0], y.shape[1], y.shape[2] * y.shape[3]))
        return torch.cat(outs, 2)

    @staticmethod
    def decode(raw, anchors, strides2):
        """raw (B, 5+nc, N), anchors (1|B, 2, N), strides2 (1|B, 2, N) →
        (xy (B,2,N), wh (B,2,N), angle (B,1,N), cls logits (B,nc,N))."""
        lr = torch.sigmoid(raw[:, 0:2])
        lr = lr * lr * (16.0 * strides2) - 0.5 * strides2
        o = torch.tanh(raw[:, 2:3]) * strides2[:, 0:1]
        sh = torch.sigmoid(raw[:, 3:4])
        h = sh * sh * (16.0 * strides2[:, 0:1])
        ang = (torch.sigmoid(raw[:, 4:5]) - 0.25) * math.pi
        c, s = torch.cos(ang), torch.sin(ang)
        along = (lr[:, 1:2] - lr[:, 0:1]) * 0.5
        x = anchors[:, 0:1] + along * c - o * s
        y = anchors[:, 1:2] + along * s + o * c
        w = lr[:, 0:1] + lr[:, 1:2]
        return torch.cat([x, y], 1), torch.cat([w, h], 1), ang, raw[:, 5:]

    def forward(self, x):
        if self.export_px:
            raw = self.raw(x)
            xy, wh, ang, logits = self.decode(raw, self.anc_const, self.str_const)
            return torch.cat([xy, wh, torch.sigmoid(logits), ang], 1)
        return self.raw(x)

    def set_export_size(self, input_px: int):
        """Bakes the anchors and the pre-expanded strides for a fixed input."""
        anc, st = make_anchors(input_px, device=self.stem.conv.weight.device)
        self.export_px = input_px
        self.anc_const = anc[None]
        self.str_const = st[None, None].expand(1, 2, -1).contiguous()
        return self

    def config_dict(self):
        return asdict(self.cfg)


def fuse_bn(model: ObbNet) -> ObbNet:
    """Folds every Conv's BatchNorm into its convolution (in place, eval only)."""
    for m in model.modules():
        if isinstance(m, Conv) and not isinstance(m.bn, nn.Identity):
            conv, bn = m.conv, m.bn
            w = conv.weight
            std = torch.sqrt(bn.running_var + bn.eps)
            fused = nn.Conv2d(conv.in_channels, conv.out_channels, conv.kernel_size, conv.stride, conv.padding,
                              bias=True)
            fused.weight.data = w * (bn.weight / std).reshape(-1, 1, 1, 1)
            assert fused.bias is not None  # bias=True
            fused.bias.data = bn.bias - bn.running_mean * bn.weight / std
            m.conv, m.bn = fused, nn.Identity()
    return model


def export_onnx(model: ObbNet, path: str, input_px: int, opset: int = 12) -> None:
    """Exports the decoded Ultralytics-layout graph at a fixed input size."""
    import copy

    m = fuse_bn(copy.deepcopy(model).eval()).set_export_size(input_px)
    x = torch.zeros(1, m.cfg.in_ch, input_px, input_px)
    with torch.no_grad():
        torch.onnx.export(m, (x,), path, opset_version=opset, input_names=["images"], output_names=["output0"],
                          do_constant_folding=True, dynamo=False)  # the TorchScript exporter: opset 12 for OpenCV DNN
    _inline_identity_initializers(path)


def _inline_identity_initializers(path: str) -> None:
    """torch deduplicates equal weights into Identity(initializer) nodes, which
    OpenCV 4.6 cannot parse: give each output its own copy of the tensor."""
    import onnx

    m = onnx.load(path)
    inits = {i.name: i for i in m.graph.initializer}
    keep = []
    for n in m.graph.node:
        if n.op_type == "Identity" and n.input[0] in inits:
            t = onnx.TensorProto()
            t.CopyFrom(inits[n.input[0]])
            t.name = n.output[0]
            m.graph.initializer.append(t)
        else:
            keep.append(n)
    del m.graph.node[:]
    m.graph.node.extend(keep)
    onnx.checker.check_model(m)
    onnx.save(m, path)


def count_params(model: nn.Module) -> int:
    return sum(p.numel() for p in model.parameters())

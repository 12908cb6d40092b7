"""Ouster lidar packets in a pcap file, with the sensor metadata JSON.

We parse the capture ourselves (no ouster-sdk, no scapy): pcap records →
Ethernet / Linux cooked / loopback / raw IP → IPv4 (fragments reassembled) →
UDP payloads of the lidar port, then decode the lidar packets into range
images and the range images into points through the beam tables
(``bevstruct.SensorModel.from_ouster_json`` → ``BeamLut`` →
``unproject_range_image``).

Lidar packet layouts (little endian), with P pixels per column and C columns
per packet (data_format.pixels_per_column / columns_per_packet):

LEGACY (firmware ≤ 2.x default), C × (16 + 12 P + 4) bytes, no packet header:
    column: u64 timestamp [ns], u16 measurement_id, u16 frame_id, u32 encoder count,
            P × pixel { u32 range (low 20 bits, mm), u16 reflectivity, u16 signal,
                        u16 near_ir, u16 unused },
            u32 status (0xFFFFFFFF = valid column)
RNG19_RFL8_SIG16_NIR16 / RNG15_RFL8_NIR8 (firmware ≥ 2.2), 32-byte packet
header (u16 packet_type, u16 frame_id, ...), C columns, 32-byte footer:
    column: u64 timestamp [ns], u16 measurement_id, u16 status (bit 0 = valid),
            P × pixel, where a pixel is
            RNG19_RFL8_SIG16_NIR16 (12 B): u32 range (low 19 bits, mm), u8 refl, u8 -, u16 signal, u16 nir, u16 -
            RNG15_RFL8_NIR8 (4 B): u16 range (low 15 bits, units of 8 mm), u8 reflectivity, u8 near_ir

Range image: rows = beams (row 0 = the first beam of the JSON table), columns =
measurement ids, i.e. the sensor's staggered layout that BeamLut expects.
Zero range = no return. A frame is the run of packets sharing one frame_id;
frames missing columns of the column window are dropped unless keep_partial.
"""
from __future__ import annotations

import json
import struct
from dataclasses import dataclass
from pathlib import Path
from typing import Dict, Iterator, List, Optional, Tuple

import numpy as np

from ._base import DatasetError, Frame, PathLike, SequenceBase

# ------------------------------------------------------------------------------ pcap / UDP

_PCAP_MAGIC = {b"\xd4\xc3\xb2\xa1": ("<", 1e-6), b"\xa1\xb2\xc3\xd4": (">", 1e-6),
               b"\x4d\x3c\xb2\xa1": ("<", 1e-9), b"\xa1\xb2\x3c\x4d": (">", 1e-9)}


@dataclass
class UdpPacket:
    timestamp: float  #: capture time [s]
    src_port: int
    dst_port: int
    payload: bytes


def read_pcap_udp(path: PathLike) -> Iterator[UdpPacket]:
    """The UDP datagrams (IPv4, fragments reassembled) of a classic pcap file."""
    p = Path(path)
    try:
        buf = p.read_bytes()
    except OSError as e:
        raise DatasetError(f"cannot read {p}: {e}") from e
    if len(buf) < 24:
        raise DatasetError(f"{p}: too short for a pcap file ({len(buf)} bytes)")
    if buf[:4] == b"\x0a\x0d\x0d\x0a":
        raise DatasetError(f"{p}: pcapng is not supported; convert it with `editcap -F pcap IN OUT`")
    if buf[:4] not in _PCAP_MAGIC:
        raise DatasetError(f"{p}: not a pcap file (magic {buf[:4].hex()})")
    endian, tick = _PCAP_MAGIC[buf[:4]]
    linktype = struct.unpack_from(endian + "I", buf, 20)[0] & 0x0FFFFFFF
    pos = 24
    frags: Dict[Tuple[bytes, bytes, int], Dict[int, bytes]] = {}
    frag_total: Dict[Tuple[bytes, bytes, int], int] = {}
    while pos < len(buf):
        if pos + 16 > len(buf):
            raise DatasetError(f"{p}: pcap record header cut at byte {pos} (truncated file?)")
        ts_s, ts_frac, incl, _orig = struct.unpack_from(endian + "IIII", buf, pos)
        pos += 16
        if pos + incl > len(buf):
            raise DatasetError(f"{p}: pcap record at byte {pos - 16} needs {incl} bytes, {len(buf) - pos} left (truncated file?)")
        rec = buf[pos : pos + incl]
        pos += incl
        ip = _link_to_ip(rec, linktype)
        if ip is None or len(ip) < 20 or ip[0] >> 4 != 4:
            continue
        ihl = (ip[0] & 0x0F) * 4
        total_len = struct.unpack_from(">H", ip, 2)[0]
        ident, flags_frag = struct.unpack_from(">HH", ip, 4)
        if ip[9] != 17:  # not UDP
            continue
        body = ip[ihl:total_len] if total_len <= len(ip) else ip[ihl:]
        more, offset = bool(flags_frag & 0x2000), (flags_frag & 0x1FFF) * 8
        if more or offset:
            key = (ip[12:16], ip[16:20], ident)
            parts = frags.setdefault(key, {})
            parts[offset] = body
            if not more:
                frag_total[key] = offset + len(body)
            if key in frag_total and sum(len(b) for b in parts.values()) >= frag_total[key]:
                body = b"".join(parts[o] for o in sorted(parts))
                del frags[key], frag_total[key]
            else:
                continue
        if len(body) < 8:
            continue
        sport, dport, ulen = struct.unpack_from(">HHH", body, 0)
        yield UdpPacket(ts_s + ts_frac * tick, sport, dport, body[8:ulen] if 8 <= ulen <= len(body) else body[8:])


def _link_to_ip(rec: bytes, linktype: int) -> Optional[bytes]:
    if linktype == 1:  # Ethernet II, with optional 802.1Q tags
        off, etype = 12, struct.unpack_from(">H", rec, 12)[0] if len(rec) >= 14 else 0
        while etype in (0x8100, 0x88A8) and len(rec) >= off + 6:
            off += 4
            etype = struct.unpack_from(">H", rec, off)[0]
        return rec[off + 2 :] if etype == 0x0800 else None
    if linktype == 113:  # Linux cooked (SLL)
        return rec[16:] if len(rec) >= 16 and struct.unpack_from(">H", rec, 14)[0] == 0x0800 else None
    if linktype == 276:  # Linux cooked v2
        return rec[20:] if len(rec) >= 20 and struct.unpack_from(">H", rec, 0)[0] == 0x0800 else None
    if linktype in (0, 108):  # BSD loopback / OpenBSD loop: 4-byte family
        return rec[4:]
    if linktype in (101, 228, 12):  # raw IP
        return rec
    return None


# ------------------------------------------------------------------------------ lidar packets

@dataclass(frozen=True)
class PacketFormat:
    profile: str
    pixels_per_column: int
    columns_per_packet: int
    columns_per_frame: int
    column_window: Tuple[int, int]

    @property
    def header_bytes(self) -> int:
        return 0 if self.profile == "LEGACY" else 32

    @property
    def footer_bytes(self) -> int:
        return 0 if self.profile == "LEGACY" else 32

    @property
    def col_header_bytes(self) -> int:
        return 16 if self.profile == "LEGACY" else 12

    @property
    def col_footer_bytes(self) -> int:
        return 4 if self.profile == "LEGACY" else 0

    @property
    def pixel_bytes(self) -> int:
        return {"LEGACY": 12, "RNG19_RFL8_SIG16_NIR16": 12, "RNG15_RFL8_NIR8": 4}[self.profile]

    @property
    def column_bytes(self) -> int:
        return self.col_header_bytes + self.pixels_per_column * self.pixel_bytes + self.col_footer_bytes

    @property
    def packet_bytes(self) -> int:
        return self.header_bytes + self.columns_per_packet * self.column_bytes + self.footer_bytes

    @property
    def window_columns(self) -> int:
        a, b = self.column_window
        return (b - a + 1) if b >= a else (self.columns_per_frame - a + b + 1)

    @staticmethod
    def from_metadata(meta: dict, where: str = "metadata") -> "PacketFormat":
        df = meta.get("data_format") or meta.get("lidar_data_format") or {}
        profile = df.get("udp_profile_lidar") or (meta.get("config_params") or {}).get("udp_profile_lidar") or "LEGACY"
        if profile not in ("LEGACY", "RNG19_RFL8_SIG16_NIR16", "RNG15_RFL8_NIR8"):
            raise DatasetError(f"{where}: unsupported Ouster lidar profile {profile!r} "
                               "(supported: LEGACY, RNG19_RFL8_SIG16_NIR16, RNG15_RFL8_NIR8)")
        ppc = df.get("pixels_per_column") or len((meta.get("beam_intrinsics") or meta).get("beam_altitude_angles", []))
        cpp = df.get("columns_per_packet", 16)
        cpf = df.get("columns_per_frame") or int(str(meta.get("lidar_mode", "1024x10")).split("x")[0])
        win = tuple(df.get("column_window", (0, cpf - 1)))
        if not (ppc and cpp and cpf):
            raise DatasetError(f"{where}: cannot tell pixels_per_column / columns_per_packet / columns_per_frame")
        return PacketFormat(profile, int(ppc), int(cpp), int(cpf), (int(win[0]), int(win[1])))


@dataclass
class DecodedPacket:
    frame_id: int
    measurement_id: np.ndarray  #: (C,) uint16
    valid: np.ndarray  #: (C,) bool
    timestamp_ns: np.ndarray  #: (C,) uint64
    range_mm: np.ndarray  #: (C, P) uint32
    reflectivity: np.ndarray  #: (C, P) uint16


def decode_lidar_packet(payload: bytes, fmt: PacketFormat) -> DecodedPacket:
    """One lidar packet → per-column ranges (mm). ValueError on a size mismatch."""
    if len(payload) != fmt.packet_bytes:
        raise DatasetError(f"Ouster {fmt.profile} packet is {len(payload)} bytes, expected {fmt.packet_bytes} "
                           f"({fmt.columns_per_packet} columns x {fmt.pixels_per_column} pixels)")
    C, P = fmt.columns_per_packet, fmt.pixels_per_column
    cols = np.frombuffer(payload, dtype=np.uint8, count=C * fmt.column_bytes, offset=fmt.header_bytes).reshape(C, fmt.column_bytes)
    ts = cols[:, 0:8].copy().view("<u8")[:, 0]
    mid = cols[:, 8:10].copy().view("<u2")[:, 0]
    pix = cols[:, fmt.col_header_bytes : fmt.col_header_bytes + P * fmt.pixel_bytes].reshape(C, P, fmt.pixel_bytes)
    if fmt.profile == "LEGACY":
        frame_id = int(cols[0, 10:12].copy().view("<u2")[0])
        status = cols[:, -4:].copy().view("<u4")[:, 0]
        valid = status == 0xFFFFFFFF
        rng = pix[:, :, 0:4].copy().view("<u4")[:, :, 0] & 0xFFFFF
        refl = pix[:, :, 4:6].copy().view("<u2")[:, :, 0]
    else:
        frame_id = int(struct.unpack_from("<H", payload, 2)[0])
        status = cols[:, 10:12].copy().view("<u2")[:, 0]
        valid = (status & 1).astype(bool)
        if fmt.profile == "RNG15_RFL8_NIR8":
            rng = (pix[:, :, 0:2].copy().view("<u2")[:, :, 0].astype(np.uint32) & 0x7FFF) * 8
        else:
            rng = pix[:, :, 0:4].copy().view("<u4")[:, :, 0] & 0x7FFFF
        refl = pix[:, :, 4 if fmt.profile == "RNG19_RFL8_SIG16_NIR16" else 2].astype(np.uint16)
    return DecodedPacket(frame_id, mid, valid, ts, rng.astype(np.uint32), refl.astype(np.uint16))


@dataclass
class RangeFrame:
    frame_id: int
    range_mm: np.ndarray  #: (rows, cols) uint32, 0 = no return
    reflectivity: np.ndarray  #: (rows, cols) uint16
    timestamp_s: float  #: first valid column's sensor timestamp [s] (capture time if zero)
    columns_received: int


def assemble_frames(packets, fmt: PacketFormat, keep_partial: bool = False) -> List[RangeFrame]:
    """Groups decoded (capture_time, DecodedPacket) by frame_id into range images."""
    frames: List[RangeFrame] = []
    cur: Optional[dict] = None

    def close(c: Optional[dict]) -> None:
        if c is None:
            return
        n = int(c["seen"].sum())
        if keep_partial or n >= fmt.window_columns:
            frames.append(RangeFrame(c["fid"], c["rng"], c["refl"], c["t"], n))

    for cap_t, pk in packets:
        if cur is None or pk.frame_id != cur["fid"]:
            close(cur)
            cur = {"fid": pk.frame_id, "rng": np.zeros((fmt.pixels_per_column, fmt.columns_per_frame), np.uint32),
                   "refl": np.zeros((fmt.pixels_per_column, fmt.columns_per_frame), np.uint16),
                   "seen": np.zeros(fmt.columns_per_frame, bool), "t": None}
        ok = pk.valid & (pk.measurement_id < fmt.columns_per_frame)
        m = pk.measurement_id[ok].astype(np.intp)
        cur["rng"][:, m] = pk.range_mm[ok].T
        cur["refl"][:, m] = pk.reflectivity[ok].T
        cur["seen"][m] = True
        if cur["t"] is None and ok.any():
            ts = int(pk.timestamp_ns[ok][0])
            cur["t"] = ts * 1e-9 if ts else cap_t
    close(cur)
    return frames


# ------------------------------------------------------------------------------ dataset

def _find_metadata(pcap: Path) -> Path:
    cands = sorted(pcap.parent.glob("*.json"))
    exact = pcap.with_suffix(".json")
    if exact.is_file():
        return exact
    prefix = [c for c in cands if pcap.stem.startswith(c.stem)]
    if prefix:
        return max(prefix, key=lambda c: len(c.stem))
    if len(cands) == 1:
        return cands[0]
    raise DatasetError(f"{pcap}: cannot find its Ouster metadata JSON (pass metadata=...; "
                       f"candidates: {', '.join(c.name for c in cands) or 'none'})")


def _find_poses(pcap: Path) -> Optional[Path]:
    for pat in (f"{pcap.stem}_poses_kitti.txt", f"{pcap.stem}_poses.txt", f"{pcap.stem}.poses.txt"):
        if (pcap.parent / pat).is_file():
            return pcap.parent / pat
    return None


class OusterPcap(SequenceBase):
    """Frames of an Ouster pcap. Frame.points are (N, 3) sensor-frame metres of
    the valid returns; extras hold ``range_image`` ((rows, cols) uint32 mm, 0 =
    no return; feed it to ``Flattener.flatten_range_image(lut, img, 1e-3)``),
    ``reflectivity`` and ``frame_id``; the dataset's ``lut`` is the BeamLut. Poses come from `poses` (KITTI) or a
    ``<stem>_poses_kitti.txt`` beside the pcap."""

    name = "ouster"

    def __init__(self, path: PathLike, metadata: Optional[PathLike] = None, poses: Optional[PathLike] = None,
                 keep_partial: bool = False, port: Optional[int] = None):
        p = Path(path)
        if p.is_dir():
            pcaps = sorted(p.glob("*.pcap"))
            if len(pcaps) != 1:
                raise DatasetError(f"{p}: expected exactly one .pcap in the folder, found {len(pcaps)}; pass the file")
            p = pcaps[0]
        self.path = p
        self.metadata_path = Path(metadata) if metadata is not None else _find_metadata(p)
        try:
            meta = json.loads(self.metadata_path.read_text())
        except (OSError, ValueError) as e:
            raise DatasetError(f"{self.metadata_path}: cannot read Ouster metadata ({e})") from e
        self.format = PacketFormat.from_metadata(meta, str(self.metadata_path))
        from .. import _core  # the extension: beam tables

        self.sensor_model = _core.SensorModel.from_ouster_json(str(self.metadata_path))
        if self.sensor_model.rows != self.format.pixels_per_column or self.sensor_model.columns != self.format.columns_per_frame:
            raise DatasetError(f"{self.metadata_path}: beam table is {self.sensor_model.rows}x{self.sensor_model.columns} "
                               f"but the data format is {self.format.pixels_per_column}x{self.format.columns_per_frame}")
        self.lut = _core.BeamLut(self.sensor_model)
        lidar_port = port if port is not None else meta.get("udp_port_lidar") or None
        size = self.format.packet_bytes
        decoded = []
        n_udp = 0
        for pk in read_pcap_udp(p):
            n_udp += 1
            if lidar_port and pk.dst_port != lidar_port:
                continue
            if len(pk.payload) != size:
                continue  # IMU packets and other traffic
            decoded.append((pk.timestamp, decode_lidar_packet(pk.payload, self.format)))
        if not decoded:
            raise DatasetError(f"{p}: none of its {n_udp} UDP packets is a {self.format.profile} lidar packet of "
                               f"{size} bytes (wrong metadata JSON for this capture?)")
        self.frames = assemble_frames(decoded, self.format, keep_partial)
        if not self.frames:
            raise DatasetError(f"{p}: {len(decoded)} lidar packets but no complete frame (pass keep_partial=True)")
        self.poses: Optional[np.ndarray] = None
        pose_path = Path(poses) if poses is not None else _find_poses(p)
        if pose_path is not None:
            from .poses import read_kitti_poses

            T = read_kitti_poses(pose_path)
            if len(T) != len(self.frames):
                raise DatasetError(f"{pose_path}: {len(T)} poses for {len(self.frames)} frames in {p}")
            self.poses = T
        self.poses_path = pose_path

    def __len__(self) -> int:
        return len(self.frames)

    def _get(self, i: int) -> Frame:
        from .. import _core

        f = self.frames[i]
        pts = _core.unproject_range_image(self.lut, f.range_mm, 1e-3)
        return Frame(points=pts, pose=None if self.poses is None else self.poses[i], timestamp=f.timestamp_s, index=i,
                     extras={"range_image": f.range_mm, "range_scale_m": 1e-3, "reflectivity": f.reflectivity,
                             "frame_id": f.frame_id})


def guess(p: Path) -> int:
    if p.is_file():
        return 20 if p.suffix.lower() == ".pcap" else 0
    if p.is_dir():
        try:
            return 18 if len(list(p.glob("*.pcap"))) == 1 and any(p.glob("*.json")) else 0
        except OSError:
            return 0
    return 0

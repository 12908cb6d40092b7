"""Dataset loaders behind one protocol: ``len(ds)`` and ``ds[i] -> Frame``.

    >>> from bevstruct.datasets import open_dataset
    >>> ds = open_dataset("runs/garage")          # loader guessed from the path
    >>> f = ds[0]; f.points.shape, f.pose          # (N, 3) float32, (4, 4) T_map_sensor or None

Built-in loaders (``open_dataset(path, loader=NAME)`` forces one):

=========  ==================================================================
kitti      SEQ/velodyne/*.bin (+ poses.txt, times.txt)
clouds     a .pcd/.ply/.las/.laz file or a folder of them (+ KITTI or TUM poses; LAS via extra las)
numpy      .npy, .npz, or a folder of .npy frames
carmen     CARMEN 2D laser logs (.log / .log.gz / .clf): (N, 2) points
ouster     Ouster .pcap + metadata .json (LEGACY, RNG19_RFL8_SIG16_NIR16, RNG15_RFL8_NIR8)
3dtk       3DTK scanNNN.3d + scanNNN.pose folders (cm, left-handed → REP-103 m)
rosbag     ROS 1 .bag, ROS 2 bag folder / .db3 / .mcap: PointCloud2 or LaserScan + tf/odometry poses (extra ros)
bin        one raw float32 .bin scan (``columns=4``; ScanNet's x y z r g b: ``columns=6``)
=========  ==================================================================

Add a format with ``register_loader(name, guess_fn, factory)``. Each loader
module is imported only when its format is opened (guess functions are tiny
and live in the loader modules, which import nothing heavy at module level).
"""
from __future__ import annotations

import importlib
from pathlib import Path
from typing import Any

from ._base import (
    Dataset,
    DatasetError,
    Frame,
    LoaderEntry,
    SequenceBase,
    guess_loader,
    loaders,
    open_dataset,
    register_loader,
    unregister_loader,
)


def _lazy(module: str, attr: str):
    def factory(path, **options: Any):
        return getattr(importlib.import_module(f".{module}", __name__), attr)(path, **options)

    factory.__name__ = f"open_{module}"
    return factory


def _lazy_guess(module: str):
    def guess(path: Path) -> int:
        return importlib.import_module(f".{module}", __name__).guess(path)

    return guess


def _lazy_guess_fn(module: str, fn: str):
    def guess(path: Path) -> int:
        return getattr(importlib.import_module(f".{module}", __name__), fn)(path)

    return guess


for _name, _module, _cls, _desc in (
    ("kitti", "kitti", "KittiSequence", "SEQ/velodyne/*.bin + poses.txt"),
    ("clouds", "clouds", "CloudFolder", ".pcd/.ply/.las/.laz file or folder + KITTI/TUM poses"),
    ("numpy", "numpy_files", "NumpyDataset", ".npy/.npz or a folder of .npy"),
    ("carmen", "carmen", "CarmenLog", "CARMEN 2D laser log .log/.log.gz"),
    ("ouster", "ouster", "OusterPcap", "Ouster .pcap + metadata .json"),
    ("3dtk", "tdtk", "TdtkScans", "3DTK scanNNN.3d + .pose"),
    ("rosbag", "rosbag", "RosBag", "ROS 1 .bag / ROS 2 bag (sqlite3, MCAP), extra ros"),
):
    register_loader(_name, _lazy_guess(_module), _lazy(_module, _cls), _desc)
register_loader("bin", _lazy_guess_fn("kitti", "guess_bin"), _lazy("kitti", "RawBinFile"),
                "one raw float32 .bin scan (option columns=4; ScanNet: 6)")


def __getattr__(name: str):
    # Lazy access to the loader classes and readers: bevstruct.datasets.read_pcd etc.
    table = {
        "KittiSequence": "kitti", "read_kitti_bin": "kitti", "RawBinFile": "kitti", "write_kitti_sequence": "kitti",
        "CloudFolder": "clouds", "read_cloud": "clouds",
        "read_pcd": "pcd", "write_pcd": "pcd", "read_las": "las", "read_ply": "ply", "write_ply": "ply",
        "NumpyDataset": "numpy_files", "CarmenLog": "carmen", "OusterPcap": "ouster", "read_pcap_udp": "ouster",
        "RosBag": "rosbag", "describe_bag": "rosbag",
        "TdtkScans": "tdtk", "read_3dtk_scan": "tdtk", "read_3dtk_pose": "tdtk",
        "read_poses": "poses", "read_kitti_poses": "poses", "read_tum_poses": "poses", "write_kitti_poses": "poses",
    }
    if name in table:
        return getattr(importlib.import_module(f".{table[name]}", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = [
    "Dataset", "DatasetError", "Frame", "LoaderEntry", "SequenceBase", "guess_loader", "loaders", "open_dataset",
    "register_loader", "unregister_loader", "KittiSequence", "CloudFolder", "NumpyDataset", "CarmenLog",
    "OusterPcap", "TdtkScans", "RosBag", "read_pcd", "write_pcd", "read_ply", "write_ply", "read_poses",
]

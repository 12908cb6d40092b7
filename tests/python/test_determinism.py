"""Determinism and threads: the same frames and config give a
byte-identical map.json across runs, across OpenCV thread counts (1 and 2, via
OPENCV_FOR_THREADS_NUM in a fresh interpreter) and when two Pipelines run at
once in two Python threads (process() releases the GIL)."""
import hashlib
import os
import subprocess
import sys
import threading
from pathlib import Path

import numpy as np
import pytest

import bevstruct._core as c

FRAMES = 4


@pytest.fixture(scope="module")
def frames():
    """A few frames of the simulated laboratory (pedestrians, glass), with poses."""
    sc = c.sim.make_scenario("laboratory", seed=3)
    sim = c.sim.LidarSimulator()
    out = []
    for i in range(0, FRAMES * 10, 10):
        s = sim.scan(sc.scene, sc.poses[i], sc.time_s(i), i)
        out.append((s["points"], np.asarray(sc.poses[i])))
    return out


def _config(detector):
    cfg = c.PipelineConfig()
    cfg.detector = detector
    return cfg


def _run(frames, detector):
    p = c.Pipeline(_config(detector))
    for pts, pose in frames:
        p.process(pts, pose)
    return p.map_json(include_candidates=True)


@pytest.mark.parametrize("detector", ["hough", "ransac"])
def test_same_input_same_bytes(frames, detector):
    a, b = _run(frames, detector), _run(frames, detector)
    assert a == b
    assert '"walls"' in a


def test_two_pipelines_in_two_threads(frames):
    ref = {d: _run(frames, d) for d in ("hough", "lsd")}
    got = {}

    def work(d):
        got[d] = _run(frames, d)

    ts = [threading.Thread(target=work, args=(d,)) for d in ("hough", "lsd")]
    for t in ts:
        t.start()
    for t in ts:
        t.join(timeout=300)
    assert got == ref
    # Same detector in both threads: two instances, identical maps.
    got2 = [None, None]

    def work2(k):
        got2[k] = _run(frames, "hough")

    ts = [threading.Thread(target=work2, args=(k,)) for k in (0, 1)]
    for t in ts:
        t.start()
    for t in ts:
        t.join(timeout=300)
    assert got2[0] == got2[1] == ref["hough"]


_CHILD = r"""
import sys, hashlib, numpy as np, bevstruct._core as c
d = np.load(sys.argv[1])
p = c.Pipeline()
for i in range(int(d["n"])):
    p.process(d[f"p{i}"], d[f"T{i}"])
print(hashlib.sha256(p.map_json(include_candidates=True).encode()).hexdigest())
"""


def test_thread_count_does_not_change_the_map(frames, tmp_path):
    arrays = {"n": np.array(len(frames))}
    for i, (pts, pose) in enumerate(frames):
        arrays[f"p{i}"], arrays[f"T{i}"] = pts, pose
    np.savez(tmp_path / "frames.npz", **arrays)
    digests = []
    for n in ("1", "2"):
        env = dict(os.environ, OPENCV_FOR_THREADS_NUM=n)
        out = subprocess.run([sys.executable, "-c", _CHILD, str(tmp_path / "frames.npz")], env=env,
                             capture_output=True, text=True, timeout=300)
        assert out.returncode == 0, out.stderr
        digests.append(out.stdout.strip())
    here = hashlib.sha256(_run(frames, "hough").encode()).hexdigest()
    assert digests[0] == digests[1] == here

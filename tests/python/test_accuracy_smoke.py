"""Smoke test of the accuracy table: one short simulated sequence
through the whole pipeline, scored against its gt.json, with the table files
written and the F1 checked against a bound."""
import csv
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "benchmarks"))

# Loose-tolerance wall F1 that the 12-frame laboratory run must reach with
# Hough. Measured 0.77 when this test was written (the full 120-frame table
# gives 0.62 ± 0.01, see BENCHMARKS.md); the bound leaves room for
# tuning elsewhere but fails on a broken pipeline, an empty map or a metric
# that stops matching.
F1_BOUND = 0.60


def test_table_on_one_short_sequence(tmp_path):
    import accuracy_table as at

    rows = at.run_group({"scenario": "laboratory", "seed": 0, "frames": 12, "detectors": ["hough"],
                         "out": str(tmp_path)})
    assert len(rows) == 1
    r = rows[0]
    assert r["frames"] == 12
    assert r["n_gt_walls"] > 0
    assert r["loose_f1"] >= F1_BOUND, r
    assert r["strict_f1"] <= r["loose_f1"] + 1e-9  # the strict gates are a subset of the loose ones
    agg = at.aggregate(rows, ["laboratory"], ["hough"])
    md = at.write_table(agg, ["laboratory"], ["hough"], tmp_path, 12, [0], 1.0)
    assert "[0.61]" in md  # the paper's Hough F1 for the laboratory sits alongside
    with open(tmp_path / "accuracy_table.csv") as fh:
        table = list(csv.DictReader(fh))
    assert float(table[0]["loose_f1_mean"]) == pytest.approx(r["loose_f1"], abs=1e-4)
    pics = at.draw_pictures(tmp_path, ["laboratory"], ["hough"], 0)
    assert pics and pics[0].stat().st_size > 1000


def test_set_overrides_reach_the_pipeline(tmp_path):
    """--set KEY=VALUE goes into every run's config: an override that empties
    the map (no wall is ever confirmed) gives recall 0; a malformed one is an error."""
    import accuracy_table as at

    rows = at.run_group({"scenario": "laboratory", "seed": 0, "frames": 6, "detectors": ["hough"],
                         "out": str(tmp_path), "overrides": {"global_.confirm_hits": 1000}})
    assert rows[0]["loose_recall"] == 0.0, rows[0]
    with pytest.raises(SystemExit):
        at.main(["--scenarios", "laboratory", "--detectors", "hough", "--seeds", "0", "--frames", "6",
                 "--jobs", "1", "--no-pictures", "--out", str(tmp_path / "bad"), "--set", "global_.confirm_hits"])

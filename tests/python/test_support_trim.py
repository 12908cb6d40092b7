"""The support trimmer through the bindings and the runner: `post.support`
only ever shortens or withholds walls, the withheld ids reach map.json's
`unsupported` and load back, and bad values name their field."""
import json

import bevstruct as b
import numpy as np
import pytest
from bevstruct import _core, runner, sim
from bevstruct.config import ConfigError

PLAN = {"walls": [[0, 0, 8, 0], [8, 0, 8, 4], [8, 4, 0, 4], [0, 4, 0, 0], [4, 0, 4, 4]],
        "doors": [{"p1": [4, 1.5], "p2": [4, 2.4]}]}


@pytest.fixture(scope="module")
def seq(tmp_path_factory):
    d = tmp_path_factory.mktemp("support")
    return sim.simulate_plan(PLAN, d / "seq", waypoints=[[2.0, 2.0], [6.0, 2.0]], frames=12)


def _walls(doc):
    return {w["id"]: np.hypot(w["p2"][0] - w["p1"][0], w["p2"][1] - w["p1"][1]) for w in doc["walls"]}


@pytest.mark.parametrize("tol", [0.02, 0.05])
def test_trimming_only_shortens_or_withholds_and_map_json_lists_the_withheld(seq, tmp_path, tol):
    runs = {}
    for on in (False, True):
        cfg = b.load_config(None, overrides={"post.support.enabled": on, "post.support.tol_m": tol})
        res = runner.run_dataset(b.open_dataset(seq), cfg, tmp_path / f"run{int(on)}", progress=False)
        runs[on] = json.loads((tmp_path / f"run{int(on)}" / "map.json").read_text())
        assert runs[on]["unsupported"] == res.map["unsupported"]
    off, on = _walls(runs[False]), _walls(runs[True])
    assert runs[False]["unsupported"] == []
    # Every wall of the trimmed map is a wall of the untrimmed one, no longer than it was; the
    # others are listed as withheld.
    assert set(on) <= set(off)
    assert sorted(set(off) - set(on)) == sorted(runs[True]["unsupported"])
    for i, length in on.items():
        assert length <= off[i] + 1e-6  # the Manhattan stage after it may move an end by rounding
    m = _core.StructuralMap.load(str(tmp_path / "run1" / "map.json"))
    assert list(m.unsupported_ids) == runs[True]["unsupported"]


def test_bad_support_values_name_their_field():
    with pytest.raises((ConfigError, ValueError), match="tol_m"):
        b.load_config(None, overrides={"post.support.tol_m": 5.0}).to_core().validate()
    c = _core.SupportTrimConfig()
    c.step_m = 0.0
    with pytest.raises(ValueError, match="step_m"):
        c.validate()

"""The Python config mirrored from the C++ config structs: defaults equal C++,
YAML/JSON round trips, overlays, and clear errors on unknown keys and bad values.
The generic tests cover every section bound now and any that lands later."""
import dataclasses
import json

import pytest
import yaml

import bevstruct as bs
from bevstruct import config as C


def test_defaults_equal_the_cpp_defaults():
    cfg = C.default_config()
    assert cfg.flatten.z_min_m == bs.FlattenConfig().z_min_m
    assert cfg.flatten.max_range_m == bs.FlattenConfig().max_range_m
    core = bs._core.PipelineConfig()
    assert cfg.bev.grid.width_px == core.bev.grid.width_px and cfg.detector == core.detector
    root = C.mirror(core)
    # the one deliberate difference: the model path names the model shipped in the package
    from bevstruct import resources

    assert cfg.yolo.model_path == str(resources.model_path()) != root.yolo.model_path
    root = dataclasses.replace(root, yolo=dataclasses.replace(root.yolo, model_path=cfg.yolo.model_path))
    for f in dataclasses.fields(root):
        assert getattr(cfg, f.name) == getattr(root, f.name), f.name


def test_every_field_reaches_cpp():
    """Perturb each scalar leaf, convert to C++ and read it back (an oracle per field kind)."""
    cfg = C.default_config()
    for key in C.flat_keys(cfg):
        v = C.get_value(cfg, key)
        if isinstance(v, bool):
            new = not v
        elif isinstance(v, int):
            new = v + 1
        elif isinstance(v, float):
            new = v * 1.25 + 0.125
        else:
            continue
        changed = C.overlay(cfg, C._unflatten({key: new}))
        section, *rest = key.split(".")
        core = C.to_core(changed)
        obj = getattr(core, section)
        for part in rest:
            obj = getattr(obj, part)
        assert obj == pytest.approx(new), key


@pytest.mark.parametrize("fmt", ["yaml", "json"])
def test_dump_and_load_round_trip(tmp_path, fmt):
    cfg = C.load_config(overrides={"flatten.z_max_m": 1.7, "bev.grid.width_px": 300, "detector": "lsd"})
    p = C.save_config(cfg, tmp_path / f"c.{fmt}")
    data = yaml.safe_load(p.read_text()) if fmt == "yaml" else json.loads(p.read_text())
    assert data["flatten"]["z_max_m"] == 1.7 and data["detector"] == "lsd"
    assert C.load_config(p) == cfg


def test_partial_overlay_keeps_the_other_defaults(tmp_path):
    p = tmp_path / "o.yaml"
    p.write_text("flatten:\n  z_min_m: -0.1\n")
    cfg = C.load_config(p)
    d = C.default_config()
    assert cfg.flatten.z_min_m == -0.1 and cfg.flatten.z_max_m == d.flatten.z_max_m and cfg.bev == d.bev
    assert C.load_config(p, overrides={"flatten.z_min_m": -0.2}).flatten.z_min_m == -0.2
    (tmp_path / "empty.yaml").write_text("")
    assert C.load_config(tmp_path / "empty.yaml") == d
    # YAML 1.1 reads 1e-3 (no dot) as a string: accepted for float fields
    (tmp_path / "e.yaml").write_text("flatten:\n  min_range_m: 1e-3\n")
    assert C.load_config(tmp_path / "e.yaml").flatten.min_range_m == 1e-3


def test_enum_labels():
    assert C.enum_label("kEdges") == "edges" and C.enum_label("kFooBar") == "foo_bar"
    assert C.enum_label("HOUGH") == "hough" and C.enum_label("kNone") == "none"


@pytest.mark.parametrize("overrides, words", [
    ({"flatten.z_mx_m": 1.0}, "unknown config key flatten.z_mx_m .did you mean flatten.z_max_m"),
    ({"flaten.z_max_m": 1.0}, "unknown config key flaten"),
    ({"flatten.z_max_m": "high"}, "flatten.z_max_m: expected a number"),
    ({"flatten.z_max_m": float("nan")}, "flatten.z_max_m: must be finite"),
    ({"flatten.vertical_filter": 1}, "flatten.vertical_filter: expected true or false"),
    ({"bev.dilation_px": 1.5}, "bev.dilation_px: expected an integer"),
    ({"detector": "canny"}, "detector: 'canny' is not one of"),
    ({"flatten": 3}, "flatten: expected a mapping"),
    ({"flatten.z_min_m": 5.0}, "flatten.*z_min_m"),  # C++ validate() names the field
])
def test_bad_values_name_the_key(overrides, words):
    with pytest.raises(C.ConfigError, match=words):
        C.load_config(overrides=overrides)


def test_bad_files(tmp_path):
    with pytest.raises(FileNotFoundError):
        C.load_config(tmp_path / "absent.yaml")
    (tmp_path / "b.yaml").write_text("flatten: [1, 2\n")
    with pytest.raises(C.ConfigError, match="not valid YAML"):
        C.load_config(tmp_path / "b.yaml")
    (tmp_path / "b.json").write_text("{")
    with pytest.raises(C.ConfigError, match="not valid JSON"):
        C.load_config(tmp_path / "b.json")
    (tmp_path / "l.yaml").write_text("- 1\n- 2\n")
    with pytest.raises(C.ConfigError, match="top level must be a mapping"):
        C.load_config(tmp_path / "l.yaml")
    (tmp_path / "u.yaml").write_text("nope: 1\n")
    with pytest.raises(C.ConfigError, match="u.yaml: unknown config key nope"):
        C.load_config(tmp_path / "u.yaml")


def test_enum_fields_are_written_by_name():
    """Any bound enum field (e.g. a detector's preprocess) dumps as its member name and loads back."""
    cfg = C.default_config()
    found = []

    def walk(sec, prefix):
        for f in dataclasses.fields(sec):
            v = getattr(sec, f.name)
            if isinstance(v, C.Section):
                walk(v, f"{prefix}{f.name}.")
            elif f.metadata.get("kind") == "enum":
                found.append((f"{prefix}{f.name}", list(f.metadata["enum_type"].__members__)))

    walk(cfg, "")
    if not found:
        pytest.skip("no enum config field is bound yet")
    for key, members in found:
        other = C.overlay(cfg, C._unflatten({key: members[-1]}))  # the C++ name is accepted
        assert C.get_value(other, key) == C.enum_label(members[-1])
        assert C.overlay(cfg, C._unflatten({key: C.enum_label(members[0])})) is not None
        with pytest.raises(C.ConfigError, match="is not one of"):
            C.overlay(cfg, C._unflatten({key: "kNoSuchMember"}))


def test_relative_paths_in_a_config_file_resolve_beside_it(tmp_path):
    keys = [k for k in C.flat_keys(C.default_config()) if k.endswith("_path")]
    if not keys:
        pytest.skip("no *_path config field is bound")
    key = keys[0]
    section, field = key.rsplit(".", 1) if "." in key else ("", key)
    (tmp_path / "cfgdir").mkdir()
    (tmp_path / "cfgdir" / "model.bin").write_bytes(b"x")
    text = (f"{section}:\n  {field}: model.bin\n" if section else f"{field}: model.bin\n")
    (tmp_path / "cfgdir" / "c.yaml").write_text(text)
    assert C.get_value(C.load_config(tmp_path / "cfgdir" / "c.yaml"), key) == str(tmp_path / "cfgdir" / "model.bin")
    # a relative path with no such file beside the config is kept as written
    (tmp_path / "cfgdir" / "d.yaml").write_text(text.replace("model.bin", "elsewhere/m.onnx"))
    assert C.get_value(C.load_config(tmp_path / "cfgdir" / "d.yaml"), key) == "elsewhere/m.onnx"


def test_the_shipped_config_files_load_and_their_yolo_model_runs(tmp_path, monkeypatch):
    import numpy as np

    from bevstruct import _core, resources

    monkeypatch.chdir(tmp_path)  # far from the checkout: the presets and models come from the package

    names = resources.preset_names()
    assert {"apartment", "carmen", "dense_lidar", "yolo_320"} <= set(names)
    for name in names:
        cfg = C.load_config(name)  # by name; every key known, every value valid
        assert C.to_dict(cfg) == C.to_dict(C.load_config(resources.preset_path(name)))  # a path works too
        if C.get_value(cfg, "detector") == "yolo":
            y = _core.YoloObbConfig()
            for k in ("model_path", "input_px", "crop_half_extent_m"):
                setattr(y, k, C.get_value(cfg, f"yolo.{k}"))
            det = _core.YoloObbDetector(y)  # the model exists and has the configured input size
            out = det.run(image=np.zeros((512, 512), np.uint8), grid=_core.BevGrid(0.02, 512, 512))
            assert len(out["walls"]) == 0  # an empty BEV has no walls
    # the default config names the shipped model, which loads from here
    y = _core.YoloObbConfig()
    y.model_path = C.get_value(C.default_config(), "yolo.model_path")
    assert y.model_path == str(resources.model_path())
    _core.YoloObbDetector(y)


def test_an_unknown_preset_names_the_known_ones(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(FileNotFoundError, match="dense_lidar"):
        C.load_config("no_such_preset")
    with pytest.raises(FileNotFoundError, match="does not exist"):
        C.load_config("some/dir/missing.yaml")


def test_set_fields_names_an_unknown_field_and_the_closest() -> None:
    cfg = C.set_fields(bs._core.WallRefineConfig(), {"max_gap_m": 2.0}, "here")
    assert cfg.max_gap_m == 2.0
    with pytest.raises(ValueError, match=r"here: WallRefineConfig has no field 'max_gapp_m' \(did you mean max_gap_m"):
        C.set_fields(bs._core.WallRefineConfig(), {"max_gapp_m": 2.0}, "here")
    with pytest.raises(ValueError, match="has no field 'validate'"):  # a method is not a field
        C.set_fields(bs._core.WallRefineConfig(), {"validate": 1}, "here")
    with pytest.raises(ValueError, match=r"make_detector\('ransac'\): RansacConfig has no field 'sed'"):
        bs.make_detector("ransac", sed=3)

"""The configuration, mirrored from the C++ config structs as dataclasses.

The Python config is built by introspecting the pybind11 config classes of
``bevstruct._core`` (each ``def_readwrite`` field becomes a dataclass field
with the C++ default), so a field added in C++ appears here, in YAML/JSON and
in ``bevstruct config --dump`` without touching this file. The root is the
C++ ``PipelineConfig``.

Field kinds: bool, int, float, str, enums (written in lower case without
C++'s ``k`` prefix, e.g. ``preprocess: edges`` for ``kEdges``; the C++ name is
accepted too), lists, matrices (nested lists), ``BevGrid`` (a
``grid`` mapping of resolution_m_per_px, width_px, height_px, sensor_col_px,
sensor_row_px) and nested configs (mappings).

    >>> cfg = load_config("my.yaml", overrides={"flatten.z_max_m": 1.5})
    >>> core = cfg.to_core()            # _core.PipelineConfig

Section names are PipelineConfig's: flatten, bev, detector, hough, lsd,
ransac, local, global_ (C++ ``global``, a Python keyword), level_with_pose.
    >>> print(to_yaml(cfg))

Overlays (files, ``overrides``) apply onto the defaults key by key; an
unknown key or a value of the wrong type is a :class:`ConfigError` naming the
dotted key (and the closest known key).
"""
from __future__ import annotations

import dataclasses
import difflib
import json
import math
import re
from pathlib import Path
from typing import TYPE_CHECKING, Any, ClassVar, Dict, List, Mapping, Optional, Tuple, Type, Union, cast

from . import _core, resources

PathLike = Union[str, Path]

DETECTORS = ("hough", "lsd", "ransac", "yolo")


class ConfigError(ValueError):
    """A bad configuration key or value (the message names the dotted key)."""


# ----------------------------------------------------------------------------- introspection

def _readwrite_fields(core_type: type) -> List[str]:
    """Names of the read-write properties (pybind11 def_readwrite / def_property) in definition order."""
    names: List[str] = []
    for klass in reversed(core_type.__mro__):
        for name, v in vars(klass).items():
            if isinstance(v, property) and v.fset is not None and not name.startswith("_") and name not in names:
                names.append(name)
    return names


def set_fields(cfg: Any, fields: Mapping[str, Any], where: str) -> Any:
    """Sets each of ``fields`` on the ``_core`` config object ``cfg`` and
    returns it. A name that is not one of its read-write fields is a
    ValueError naming ``where``, the config type and the closest field names."""
    known = _readwrite_fields(type(cfg))
    for k, v in fields.items():
        if k not in known:
            close = difflib.get_close_matches(k, known, n=3)
            hint = f" (did you mean {', '.join(close)}?)" if close else f"; fields: {', '.join(known)}"
            raise ValueError(f"{where}: {type(cfg).__name__} has no field {k!r}{hint}")
        setattr(cfg, k, v)
    return cfg


def _is_enum(v: Any) -> bool:
    return hasattr(type(v), "__members__") and hasattr(v, "name") and hasattr(v, "value")


def _is_grid(v: Any) -> bool:
    return isinstance(v, _core.BevGrid)


_DEFAULT_GRID = _core.BevGrid()


@dataclasses.dataclass
class GridSpec:
    """A BevGrid as data: resolution [m/px], size [px], sensor pixel (col, row).

    The defaults are the C++ ``BevGrid()``'s (2 cm/px, 2048 x 2048 px, sensor at the centre).
    """

    resolution_m_per_px: float = _DEFAULT_GRID.resolution_m_per_px
    width_px: int = _DEFAULT_GRID.width_px
    height_px: int = _DEFAULT_GRID.height_px
    sensor_col_px: float = _DEFAULT_GRID.sensor_col_px
    sensor_row_px: float = _DEFAULT_GRID.sensor_row_px

    @staticmethod
    def from_core(g: Any) -> "GridSpec":
        return GridSpec(float(g.resolution_m_per_px), int(g.width_px), int(g.height_px), float(g.sensor_col_px),
                        float(g.sensor_row_px))

    def to_core(self) -> Any:
        return _core.BevGrid(self.resolution_m_per_px, self.width_px, self.height_px, self.sensor_col_px, self.sensor_row_px)


class Section:
    """Base of every mirrored config dataclass."""

    __core_type__: Optional[type] = None

    if TYPE_CHECKING:
        # Every Section is a dataclass made at run time (dataclass_for), whose fields
        # are the C++ struct's: the type checker sees a dataclass with any attribute.
        __dataclass_fields__: ClassVar[Dict[str, dataclasses.Field[Any]]]

        def __getattr__(self, name: str) -> Any: ...

    def to_dict(self) -> Dict[str, Any]:
        return to_dict(self)

    def to_core(self) -> Any:
        return to_core(self)

    def validate(self) -> None:
        validate(self)

    def with_overrides(self, overrides: Mapping[str, Any]) -> "Section":
        return overlay(self, _unflatten(overrides))


#: Mirror dataclasses by pybind11 config class, and the root under "Config".
_DATACLASS_CACHE: Dict[Any, Type[Section]] = {}


def _kind_and_default(value: Any, where: str) -> Tuple[str, Any, Dict[str, Any]]:
    """(kind, python default, metadata) of a C++ field value."""
    if isinstance(value, bool):
        return "bool", value, {}
    if isinstance(value, int) and not _is_enum(value):
        return "int", value, {}
    if isinstance(value, float):
        return "float", value, {}
    if isinstance(value, str):
        return "str", value, {}
    if _is_enum(value):
        return "enum", enum_label(value.name), {"enum_type": type(value)}
    if _is_grid(value):
        return "grid", GridSpec.from_core(value), {}
    if hasattr(value, "tolist") and hasattr(value, "shape"):
        return "matrix", value.tolist(), {}
    if isinstance(value, (list, tuple)):
        return "list", [_plain(v) for v in value], {}
    if _readwrite_fields(type(value)):
        return "section", mirror(value), {"core_type": type(value)}
    raise TypeError(f"{where}: cannot mirror a field of type {type(value).__name__}")


def enum_label(member_name: str) -> str:
    """C++ enumerator name → config spelling: kEdges → edges, kHough → hough,
    kFooBar → foo_bar, HOUGH → hough."""
    n = member_name[1:] if len(member_name) > 1 and member_name[0] == "k" and member_name[1].isupper() else member_name
    if n.isupper():
        return n.lower()
    return re.sub(r"(?<!^)(?=[A-Z])", "_", n).lower()


def enum_member(enum_type: type, value: Any, key: str) -> Any:
    """The member of `enum_type` spelled `value` (config label or C++ name, any case)."""
    if isinstance(value, enum_type):
        return value
    members: Mapping[str, Any] = cast(Any, enum_type).__members__  # a pybind11 enum class
    if isinstance(value, str):
        for name, member in members.items():
            if value == name or value.lower() in (enum_label(name), name.lower()):
                return member
    labels = ", ".join(enum_label(n) for n in members)
    raise ConfigError(f"{key}: {value!r} is not one of {labels}")


def _plain(v: Any) -> Any:
    if _is_enum(v):
        return enum_label(v.name)
    if hasattr(v, "tolist"):
        return v.tolist()
    return v


def dataclass_for(core_type: type) -> type:
    """The Section dataclass mirroring a pybind11 config class (cached)."""
    if core_type in _DATACLASS_CACHE:
        return _DATACLASS_CACHE[core_type]
    default = core_type()
    fields = []
    for name in _readwrite_fields(core_type):
        try:
            kind, dflt, meta = _kind_and_default(getattr(default, name), f"{core_type.__name__}.{name}")
        except TypeError:
            continue  # not representable as data (documented in the module doc); C++ default stays
        meta = dict(meta, kind=kind, doc=(getattr(core_type, name).__doc__ or "").strip())
        if name == "detector" and kind == "str":
            meta["choices"] = DETECTORS
        if kind in ("section", "grid", "list", "matrix"):
            fields.append((name, Any, dataclasses.field(default_factory=_copier(dflt), metadata=meta)))
        else:
            fields.append((name, type(dflt), dataclasses.field(default=dflt, metadata=meta)))
    cls = cast(Type[Section], dataclasses.make_dataclass(core_type.__name__, fields, bases=(Section,),
                                                         namespace={"__core_type__": core_type}))
    cls.__doc__ = (core_type.__doc__ or f"Mirror of _core.{core_type.__name__}.").strip()
    _DATACLASS_CACHE[core_type] = cls
    return cls


def _copier(v: Any):
    import copy

    return lambda: copy.deepcopy(v)


def mirror(core_obj: Any) -> Section:
    """A pybind11 config object → its dataclass mirror (values copied)."""
    cls = dataclass_for(type(core_obj))
    kw = {}
    for f in dataclasses.fields(cls):
        v = getattr(core_obj, f.name)
        kind = f.metadata["kind"]
        kw[f.name] = mirror(v) if kind == "section" else GridSpec.from_core(v) if kind == "grid" else _plain(v)
    return cls(**kw)


# ----------------------------------------------------------------------------- the root

def _root_class() -> Type[Section]:
    if "Config" in _DATACLASS_CACHE:
        return _DATACLASS_CACHE["Config"]
    base = dataclass_for(_core.PipelineConfig)
    cls = cast(Type[Section], dataclasses.make_dataclass("Config", [], bases=(base,),
                                                         namespace={"__core_type__": _core.PipelineConfig}))
    cls.__doc__ = "The resolved bevstruct configuration (root)."
    _DATACLASS_CACHE["Config"] = cls
    return cls


def default_config() -> Section:
    """The default configuration: every field at its C++ default, except
    ``yolo.model_path``, which names the model shipped in the package (the C++
    default is a path relative to the working directory)."""
    cls = _root_class()
    base = mirror(_core.PipelineConfig())
    cfg = cls(**{f.name: getattr(base, f.name) for f in dataclasses.fields(base)})
    return dataclasses.replace(cfg, yolo=dataclasses.replace(cfg.yolo, model_path=str(resources.model_path())))


def __getattr__(name: str):
    if name == "Config":
        return _root_class()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


# ----------------------------------------------------------------------------- conversions

def to_dict(cfg: Any) -> Dict[str, Any]:
    """Plain nested dict (JSON/YAML-ready)."""
    out: Dict[str, Any] = {}
    for f in dataclasses.fields(cfg):
        v = getattr(cfg, f.name)
        if dataclasses.is_dataclass(v) and not isinstance(v, type):
            out[f.name] = to_dict(v) if isinstance(v, Section) else dataclasses.asdict(v)
        else:
            out[f.name] = v
    return out


def to_core(cfg: Section) -> Any:
    """Builds the C++ config object of the section (its ``__core_type__``)."""
    core_type = type(cfg).__core_type__
    assert core_type is not None  # every Section is made by dataclass_for from a core type
    obj = core_type()
    for f in dataclasses.fields(cfg):
        v = getattr(cfg, f.name)
        kind = f.metadata["kind"]
        try:
            if kind == "section":
                setattr(obj, f.name, to_core(v))
            elif kind == "grid":
                setattr(obj, f.name, v.to_core())
            elif kind == "enum":
                setattr(obj, f.name, enum_member(f.metadata["enum_type"], v, f"{core_type.__name__}.{f.name}"))
            else:
                setattr(obj, f.name, v)
        except (ValueError, TypeError, KeyError) as e:
            raise ConfigError(f"{core_type.__name__}.{f.name}: cannot set {v!r} ({e})") from e
    return obj


def validate(cfg: Section, where: str = "") -> None:
    """Runs every C++ validate() (ConfigError naming the section on failure)."""
    for f in dataclasses.fields(cfg):
        if f.metadata.get("choices") and getattr(cfg, f.name) not in f.metadata["choices"]:
            raise ConfigError(f"{where}{f.name}: {getattr(cfg, f.name)!r} is not one of {', '.join(f.metadata['choices'])}")
    # sections first, so an error names the dotted section (flatten: ...)
    for f in dataclasses.fields(cfg):
        v = getattr(cfg, f.name)
        if isinstance(v, Section):
            validate(v, f"{where}{f.name}.")
    obj = to_core(cfg)
    if hasattr(obj, "validate"):  # every config struct but ImageColumnConfig (checked by its detector's)
        try:
            obj.validate()
        except ValueError as e:
            raise ConfigError(f"{where.rstrip('.') or type(obj).__name__}: {e}") from e


# ----------------------------------------------------------------------------- overlays

def _unflatten(overrides: Mapping[str, Any]) -> Dict[str, Any]:
    """{"a.b": 1} → {"a": {"b": 1}} (nested mappings are kept)."""
    out: Dict[str, Any] = {}
    for key, v in overrides.items():
        parts = str(key).split(".")
        d = out
        for p in parts[:-1]:
            d = d.setdefault(p, {})
            if not isinstance(d, dict):
                raise ConfigError(f"{key}: conflicts with a value given for {p}")
        d[parts[-1]] = v
    return out


def _coerce(kind: str, value: Any, key: str, meta: Mapping[str, Any]) -> Any:
    if kind == "bool":
        if isinstance(value, bool):
            return value
        raise ConfigError(f"{key}: expected true or false, got {value!r}")
    if kind == "int":
        if isinstance(value, bool) or not isinstance(value, (int, float)) or (isinstance(value, float) and not value.is_integer()):
            raise ConfigError(f"{key}: expected an integer, got {value!r}")
        return int(value)
    if kind == "float":
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            if isinstance(value, str):
                try:
                    return float(value)  # YAML 1.1 reads 1e-3 as a string
                except ValueError:
                    pass
            raise ConfigError(f"{key}: expected a number, got {value!r}")
        if not math.isfinite(float(value)):
            raise ConfigError(f"{key}: must be finite, got {value!r}")
        return float(value)
    if kind == "str":
        if not isinstance(value, str):
            raise ConfigError(f"{key}: expected a string, got {value!r}")
        if meta.get("choices") and value not in meta["choices"]:
            raise ConfigError(f"{key}: {value!r} is not one of {', '.join(meta['choices'])}")
        return value
    if kind == "enum":
        return enum_label(enum_member(meta["enum_type"], value, key).name)
    if kind in ("list", "matrix"):
        if not isinstance(value, (list, tuple)):
            raise ConfigError(f"{key}: expected a list, got {value!r}")
        return list(value)
    raise ConfigError(f"{key}: cannot set a field of kind {kind}")  # pragma: no cover


def _infer_kind(v: Any) -> str:
    if dataclasses.is_dataclass(v):
        return "section"
    for t, k in ((bool, "bool"), (int, "int"), (float, "float"), (str, "str"), (list, "list")):
        if isinstance(v, t):
            return k
    return "str"


def overlay(cfg: Any, data: Mapping[str, Any], where: str = "") -> Any:
    """A copy of `cfg` with the (nested) mapping `data` applied key by key."""
    if not isinstance(data, Mapping):
        raise ConfigError(f"{where.rstrip('.') or 'config'}: expected a mapping, got {type(data).__name__}")
    fields = {f.name: f for f in dataclasses.fields(cfg)}
    changes: Dict[str, Any] = {}
    for key, value in data.items():
        dotted = f"{where}{key}"
        if key not in fields:
            near = difflib.get_close_matches(str(key), list(fields), n=1)
            hint = f" (did you mean {where}{near[0]}?)" if near else ""
            raise ConfigError(f"unknown config key {dotted}{hint}; known keys here: {', '.join(fields)}")
        f = fields[key]
        cur = getattr(cfg, key)
        kind = f.metadata.get("kind") or _infer_kind(cur)
        if kind == "section" or dataclasses.is_dataclass(cur):
            if value is None:
                continue
            changes[key] = overlay(cur, value, f"{dotted}.")
        else:
            changes[key] = _coerce(kind, value, dotted, f.metadata)
    return dataclasses.replace(cfg, **changes)


def _read_mapping(path: PathLike) -> Dict[str, Any]:
    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"config file does not exist: {p}")
    text = p.read_text()
    try:
        if p.suffix.lower() == ".json":
            data = json.loads(text)
        else:
            import yaml

            data = yaml.safe_load(text)
    except Exception as e:  # yaml.YAMLError / json.JSONDecodeError
        raise ConfigError(f"{p}: not valid {'JSON' if p.suffix.lower() == '.json' else 'YAML'}: {e}") from e
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise ConfigError(f"{p}: the top level must be a mapping, got {type(data).__name__}")
    return data


def _resolve_paths(data: Any, base_dir: Path) -> Any:
    """In a config file, a relative ``*_path`` value names a file beside the
    config file when one exists there (so a config travels with its model)."""
    if isinstance(data, dict):
        out = {}
        for k, v in data.items():
            if isinstance(v, str) and str(k).endswith("_path") and v and not Path(v).is_absolute() \
                    and (base_dir / v).exists():
                out[k] = str(base_dir / v)
            else:
                out[k] = _resolve_paths(v, base_dir)
        return out
    return data


def config_file(name_or_path: PathLike) -> Path:
    """The file that ``--config X`` means: X itself when it is a file, else the
    shipped preset named X (``dense_lidar``; see bevstruct.resources)."""
    p = Path(name_or_path)
    if p.is_file():
        return p
    if len(p.parts) == 1 and p.suffix in ("", ".yaml"):
        try:
            return resources.preset_path(str(p))
        except FileNotFoundError as e:
            raise FileNotFoundError(f"config file does not exist: {p} ({e})") from None
    raise FileNotFoundError(f"config file does not exist: {p}")


def load_config(path: Optional[PathLike] = None, overrides: Optional[Mapping[str, Any]] = None,
                base: Optional[Section] = None) -> Section:
    """Defaults (or `base`), then the YAML/JSON file at `path` (or the shipped
    preset of that name), then dotted `overrides`; validated through the C++
    validate() of every section."""
    cfg = base if base is not None else default_config()
    if path is not None:
        path = config_file(path)
        try:
            cfg = overlay(cfg, _resolve_paths(_read_mapping(path), Path(path).resolve().parent))
        except ConfigError as e:
            raise ConfigError(f"{path}: {e}") from e
    if overrides:
        cfg = overlay(cfg, _unflatten(overrides))
    validate(cfg)
    return cfg


def to_yaml(cfg: Section) -> str:
    import yaml

    return yaml.safe_dump(to_dict(cfg), sort_keys=False, default_flow_style=False)


def to_json(cfg: Section) -> str:
    return json.dumps(to_dict(cfg), indent=2)


def save_config(cfg: Section, path: PathLike, header: str = "") -> Path:
    """Writes YAML (.yaml/.yml) or JSON (.json), by the file suffix; a YAML
    file starts with `header` (comment lines, e.g. the automatic choices)."""
    p = Path(path)
    if p.suffix.lower() == ".json":
        p.write_text(to_json(cfg) + "\n")
    else:
        p.write_text(header + to_yaml(cfg))
    return p


def get_value(cfg: Any, dotted: str) -> Any:
    """cfg["a.b.c"] by dotted key (ConfigError if unknown)."""
    cur = cfg
    for part in dotted.split("."):
        if not dataclasses.is_dataclass(cur) or part not in {f.name for f in dataclasses.fields(cur)}:
            raise ConfigError(f"unknown config key {dotted}")
        cur = getattr(cur, part)
    return cur


def flat_keys(cfg: Any, prefix: str = "") -> List[str]:
    """Every leaf key in dotted form (for sweeps and error hints)."""
    keys: List[str] = []
    for f in dataclasses.fields(cfg):
        v = getattr(cfg, f.name)
        if dataclasses.is_dataclass(v):
            keys += flat_keys(v, f"{prefix}{f.name}.")
        else:
            keys.append(f"{prefix}{f.name}")
    return keys


__all__ = ["ConfigError", "GridSpec", "Section", "default_config", "load_config", "overlay", "set_fields", "to_dict", "to_core",
           "to_yaml", "to_json", "save_config", "validate", "get_value", "flat_keys", "mirror", "dataclass_for",
           "DETECTORS"]

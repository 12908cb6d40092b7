#!/usr/bin/env python3
"""Writes python/bevstruct/_core.pyi from the built extension's pybind11
signatures.

    .venv/bin/python tools/gen_stubs.py [OUT]   # the installed bevstruct._core

Signatures come from the first docstring line(s) pybind11 writes for every
function (overloads become ``@overload``); property types from their getters;
enums from ``__members__``. Types are normalised: ``bevstruct._core.X`` → ``X``,
``numpy.ndarray[...]`` → ``numpy.ndarray``, ``handle``/``object`` → ``Any``,
and C++ default values (``<... object at 0x...>``) → ``...``. Re-run after
adding bindings (tests/python/test_stubs.py checks that every public name of
the extension has a stub).
"""
from __future__ import annotations

import inspect
import re
import sys
import textwrap
from pathlib import Path
from typing import List

ROOT = Path(__file__).resolve().parents[1]


def strip_brackets(t: str, head: str) -> str:
    """'numpy.ndarray[numpy.float64[2, 1]]' → 'numpy.ndarray' (matching brackets)."""
    while head in t:
        i = t.index(head)
        j, depth = i + len(head), 1
        while j < len(t) and depth:
            depth += {"[": 1, "]": -1}.get(t[j], 0)
            j += 1
        t = t[:i] + head[:-1] + t[j:]
    return t


def norm_type(t: str) -> str:
    t = t.strip()
    t = t.replace("bevstruct._core.", "")
    # a type registered after the signature was built shows as its C++ name
    t = re.sub(r"\bbevstruct::(detail::)?", "", t)
    t = re.sub(r"[\w:]*::[\w:<>, ]*", "Any", t)
    t = strip_brackets(t, "numpy.ndarray[")
    t = re.sub(r"\bhandle\b|\bobject\b", "Any", t)
    t = re.sub(r"\bfunction\b", "Callable[..., Any]", t)
    t = t.replace("Buffer", "Any")
    return t or "Any"


def split_args(s: str) -> List[str]:
    out, depth, cur = [], 0, ""
    for ch in s:
        if ch in "[(<{":
            depth += 1
        elif ch in "])>}":
            depth -= 1
        if ch == "," and depth == 0:
            out.append(cur)
            cur = ""
        else:
            cur += ch
    if cur.strip():
        out.append(cur)
    return out


def norm_arg(a: str) -> str:
    a = a.strip()
    if a in ("*args", "**kwargs") or a.startswith("*"):
        return a
    default = ""
    if "=" in a:
        a, d = a.split("=", 1)
        d = d.strip()
        default = " = " + (d if re.fullmatch(r"-?[\d.e+-]+|True|False|None|'[^']*'|\"[^\"]*\"", d) else "...")
    if ":" in a:
        name, t = a.split(":", 1)
        return f"{name.strip()}: {norm_type(t)}{default}"
    return a.strip() + default


SIG = re.compile(r"^\s*(?:\d+\.\s*)?(\w+)\((.*)\)\s*->\s*(.+?)\s*$")


def signatures(doc: str, name: str) -> List[str]:
    sigs = []
    for line in (doc or "").splitlines():
        m = SIG.match(line)
        if m and m.group(1) == name:
            args = [norm_arg(x) for x in split_args(m.group(2))]
            if args and args[0].startswith("self"):
                args[0] = "self"
            sigs.append(f"({', '.join(args)}) -> {norm_type(m.group(3))}")
    return sigs


def doc_text(doc: str, name: str) -> str:
    lines = [ln for ln in (doc or "").splitlines() if not SIG.match(ln) and ln.strip() not in ("Overloaded function.",)
             and not ln.startswith(f"{name}(*args")]
    text = " ".join(ln.strip() for ln in lines if ln.strip())
    return text.replace('"""', "'''").replace("\\", "\\\\")


def emit_function(out: List[str], name: str, obj, indent: str, static: bool = False) -> None:
    sigs = signatures(obj.__doc__, name) or ["(*args: Any, **kwargs: Any) -> Any"]
    text = doc_text(obj.__doc__, name)
    for s in sigs:
        if len(sigs) > 1:
            out.append(f"{indent}@overload")
        if static:
            out.append(f"{indent}@staticmethod")
        if text and len(sigs) == 1:
            out.append(f"{indent}def {name}{s}:")
            wrapped = textwrap.wrap(text, 100 - len(indent))
            if len(wrapped) == 1:
                out.append(f'{indent}    """{wrapped[0]}"""')
            else:
                out.append(f'{indent}    """{wrapped[0]}')
                out.extend(f"{indent}    {ln}" for ln in wrapped[1:])
                out.append(f'{indent}    """')
        else:
            out.append(f"{indent}def {name}{s}: ...")


def emit_class(out: List[str], name: str, cls, ind: str = "") -> None:
    out.append(f"{ind}class {name}:")
    d = (cls.__doc__ or "").strip().split("\n")[0]
    if d:
        out.append(f'{ind}    """{doc_text(d, name)}"""')
    members = getattr(cls, "__members__", None)
    if members:
        for m in members:
            out.append(f"{ind}    {m}: {name}")
        out.append(f"{ind}" + "    value: int")
        out.append(f"{ind}" + "    name: str")
        out.append(f"{ind}" + "    def __init__(self, value: int) -> None: ...")
        out.append(f"{ind}" + "    def __int__(self) -> int: ...")
        out.append("")
        return
    wrote = False
    for attr, v in vars(cls).items():
        if attr.startswith("__") and attr not in ("__init__", "__call__", "__eq__", "__mul__", "__len__", "__getitem__",
                                                  "__iter__", "__repr__"):
            continue
        if attr.startswith("_") and not attr.startswith("__"):
            continue
        if isinstance(v, property):
            t = "Any"
            sig = signatures("x" + (v.fget.__doc__ or "").split("\n")[0].strip(), "x") if v.fget else []
            if sig:
                t = sig[0].split("->", 1)[1].strip()
            if v.fset is None:
                out.append(f"{ind}" + "    @property")
                out.append(f"{ind}    def {attr}(self) -> {t}: ...")
            else:
                out.append(f"{ind}    {attr}: {t}")
            wrote = True
        elif isinstance(v, staticmethod):
            emit_function(out, attr, v.__func__, ind + "    ", static=True)
            wrote = True
        elif callable(v) and attr == "__init__" and (v.__doc__ or "").startswith("Initialize self"):
            continue  # no constructor bound: not constructible from Python
        elif callable(v) and attr != "__repr__":
            emit_function(out, attr, v, ind + "    ")
            wrote = True
        elif isinstance(v, (int, float, str)) and not attr.startswith("_"):
            out.append(f"{ind}    {attr}: {type(v).__name__}")
            wrote = True
    if not wrote:
        out.append(f"{ind}" + "    ...")
    out.append("")


def generate(mod) -> str:
    out = [
        '"""Type stubs for bevstruct._core (generated by tools/gen_stubs.py from the pybind11 signatures).',
        "",
        "Array layout (python/src/common.hpp): point arrays are (N, 2) or (N, 3) float; float32",
        "C-contiguous input is read in place (zero copy), float64 or strided input is converted once;",
        "outputs are new arrays that own their data. Images are (H, W) uint8, 255 = occupied.",
        '"""',
        "from typing import Any, Callable, Dict, Iterator, List, Optional, Tuple, overload",
        "",
        "import os",
        "",
        "import numpy",
        "",
    ]
    names = sorted(n for n in dir(mod) if not n.startswith("_"))
    out.append("__version__: str")
    for n in names:
        v = getattr(mod, n)
        if isinstance(v, (int, float, str)) and not inspect.isclass(v):
            out.append(f"{n}: {type(v).__name__}")
    out.append("")
    for n in names:
        v = getattr(mod, n)
        if inspect.isclass(v):
            emit_class(out, n, v)
    for n in names:
        v = getattr(mod, n)
        if inspect.ismodule(v):
            emit_submodule(out, n, v)
    for n in names:
        v = getattr(mod, n)
        if callable(v) and not inspect.isclass(v):
            emit_function(out, n, v, "")
    return "\n".join(out) + "\n"


def emit_submodule(out: List[str], name: str, mod) -> None:
    """A pybind11 submodule (e.g. _core.sim), stubbed as a namespace class:
    its classes nest inside, its functions are static methods."""
    out.append(f"class {name}:")
    out.append(f'    """Submodule bevstruct._core.{name}: {doc_text((mod.__doc__ or "").strip(), name)}"""')
    names = sorted(n for n in dir(mod) if not n.startswith("_"))
    for n in names:
        v = getattr(mod, n)
        if inspect.isclass(v):
            emit_class(out, n, v, "    ")
    for n in names:
        v = getattr(mod, n)
        if callable(v) and not inspect.isclass(v):
            emit_function(out, n, v, "    ", static=True)
    out.append("")


def main() -> None:
    import bevstruct._core as core

    dest = Path(sys.argv[1]) if len(sys.argv) > 1 else ROOT / "python" / "bevstruct" / "_core.pyi"
    text = generate(core)
    import ast

    ast.parse(text)  # never write a stub that does not parse
    dest.write_text(text)
    print(f"wrote {dest}")


if __name__ == "__main__":
    main()

"""python/bevstruct/_core.pyi covers the extension: every public name of
bevstruct._core (and every public member of its classes) has a stub, and the
stub names nothing the extension lacks. After adding bindings, regenerate:
    .venv/bin/python tools/gen_stubs.py"""
import ast
import inspect
from pathlib import Path

import bevstruct._core as core

STUB = Path(__file__).resolve().parents[2] / "python" / "bevstruct" / "_core.pyi"
REGEN = "regenerate with: .venv/bin/python tools/gen_stubs.py (the installed package)"


def _stub_tree():
    tree = ast.parse(STUB.read_text())
    top, classes = set(), {}
    for node in tree.body:
        if isinstance(node, ast.ClassDef):
            top.add(node.name)
            classes[node.name] = {n.name if isinstance(n, (ast.FunctionDef, ast.ClassDef)) else n.target.id
                                  for n in node.body if isinstance(n, (ast.FunctionDef, ast.ClassDef, ast.AnnAssign))}
        elif isinstance(node, ast.FunctionDef):
            top.add(node.name)
        elif isinstance(node, ast.AnnAssign):
            top.add(node.target.id)
    return top, classes


def test_every_public_name_has_a_stub():
    top, classes = _stub_tree()
    public = {n for n in dir(core) if not n.startswith("_")}
    missing = sorted(public - top)
    assert not missing, f"_core.pyi lacks {missing}; {REGEN}"
    stale = sorted(n for n in top - public if n != "__version__")
    assert not stale, f"_core.pyi names {stale}, which the extension lacks; {REGEN}"
    for name, members in classes.items():
        cls = getattr(core, name)
        own = {a for a in vars(cls) if not a.startswith("_") and (callable(getattr(cls, a)) or isinstance(vars(cls)[a], property))}
        if hasattr(cls, "__members__"):
            own |= set(cls.__members__)
        lacking = sorted(own - members)
        assert not lacking, f"_core.pyi class {name} lacks {lacking}; {REGEN}"


def test_stub_signatures_match_the_argument_names():
    """For single-signature functions, the stub's parameter names are the binding's keyword names."""
    tree = ast.parse(STUB.read_text())
    for node in tree.body:
        if isinstance(node, ast.FunctionDef) and not node.decorator_list:
            doc = inspect.getdoc(getattr(core, node.name)) or ""
            for arg in node.args.args:
                assert f"{arg.arg}:" in doc.splitlines()[0], (node.name, arg.arg)

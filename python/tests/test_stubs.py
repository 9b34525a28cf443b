"""The type stubs describe the native module as it is: every public
function, class and method has a stub with the same parameters and
defaults, and a docstring."""

from __future__ import annotations

import ast
import inspect
from pathlib import Path

import spacetime
from spacetime import _spacetime

STUB = Path(spacetime.__file__).with_name("_spacetime.pyi")


def stub_params(fn: ast.FunctionDef) -> list[tuple[str, str, object]]:
    a = fn.args
    out = []
    positional = a.posonlyargs + a.args
    defaults = [None] * (len(positional) - len(a.defaults)) + list(a.defaults)
    for arg, d in zip(positional, defaults):
        out.append((arg.arg, "positional", None if d is None else ast.literal_eval(d)))
    for arg, d in zip(a.kwonlyargs, a.kw_defaults):
        out.append((arg.arg, "keyword", None if d is None else ast.literal_eval(d)))
    return [p for p in out if p[0] != "self"]


def runtime_params(obj) -> list[tuple[str, str, object]]:
    out = []
    for p in inspect.signature(obj).parameters.values():
        if p.name in ("self", "$self"):
            continue
        kind = "keyword" if p.kind is p.KEYWORD_ONLY else "positional"
        default = None if p.default is p.empty else p.default
        out.append((p.name, kind, default))
    return out


def test_stubs_match_the_module():
    tree = ast.parse(STUB.read_text())
    funcs = {n.name: n for n in tree.body if isinstance(n, ast.FunctionDef)}
    classes = {n.name: n for n in tree.body if isinstance(n, ast.ClassDef)}
    public = [n for n in dir(_spacetime) if not n.startswith("__")]
    for name in public:
        obj = getattr(_spacetime, name)
        if inspect.isclass(obj):
            assert name in classes, f"no stub for class {name}"
            assert obj.__doc__, name
            methods = {
                n.name: n for n in classes[name].body if isinstance(n, ast.FunctionDef)
            }
            for m, member in vars(obj).items():
                if m.startswith("_") or not callable(member):
                    continue
                assert m in methods, f"no stub for {name}.{m}"
                assert member.__doc__, f"{name}.{m} has no docstring"
                assert stub_params(methods[m]) == runtime_params(getattr(obj, m)), f"{name}.{m}"
            for m, member in vars(obj).items():
                if m.startswith("_"):
                    continue
                if isinstance(member, property) or type(member).__name__ == "getset_descriptor":
                    assert m in methods, f"no stub for {name}.{m}"
        elif callable(obj):
            assert name in funcs, f"no stub for {name}"
            assert obj.__doc__, name
            assert stub_params(funcs[name]) == runtime_params(obj), name
    assert set(spacetime.__all__) == {n for n in public if not n.startswith("_")} | {
        "__version__"
    }
    for name in spacetime.__all__:
        assert hasattr(spacetime, name), name

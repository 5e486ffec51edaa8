"""The type stubs (softilc.pyi) name exactly what the module has."""

import ast
import inspect
import pathlib

import softilc

STUB = pathlib.Path(__file__).resolve().parents[1] / "softilc.pyi"


def test_the_stubs_name_every_public_class_function_and_member():
    tree = ast.parse(STUB.read_text())
    stubbed = {}
    for node in tree.body:
        if isinstance(node, ast.ClassDef):
            stubbed[node.name] = {
                n.name for n in node.body if isinstance(n, ast.FunctionDef) and not n.name.startswith("_")
            } | {n.target.id for n in node.body if isinstance(n, ast.AnnAssign)}
        elif isinstance(node, ast.FunctionDef):
            stubbed[node.name] = None
    # The compiled module itself (softilc.softilc, under the package) is no API.
    public = {n for n in dir(softilc) if not n.startswith("_") and not inspect.ismodule(getattr(softilc, n))}
    assert set(stubbed) == public
    for name, members in stubbed.items():
        if members is None:
            continue
        runtime = {m for m in dir(getattr(softilc, name)) if not m.startswith("_")}
        runtime -= set(dir(RuntimeError)) if issubclass(getattr(softilc, name), BaseException) else set()
        if name == "RunError":
            runtime |= {"summary"}  # set on the instance
        assert members == runtime, name

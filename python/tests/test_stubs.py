"""The stubs match the compiled module: every public name of
``stereoservo._stereoservo`` (and every public member of each of its
classes) is declared in ``_stereoservo.pyi``, and every public name the stub
declares exists in the module. The stub is read with ``ast``; names with a
leading underscore are the stub's own aliases (``__version__`` aside)."""

import ast
import inspect
from pathlib import Path
from typing import Any, Dict, List, Optional, Set

import stereoservo
import stereoservo._stereoservo as core

#: The stub in the source tree (what is checked against the module) and
#: the one the installed package ships (it must be there, the same).
STUB = Path(__file__).resolve().parents[1] / "stereoservo" / "_stereoservo.pyi"
INSTALLED = Path(stereoservo.__file__).with_name("_stereoservo.pyi")
#: Module attributes with a leading underscore that the module sets itself.
DUNDERS = {"__version__"}


def public(name: str) -> bool:
    return not name.startswith("_") or name in DUNDERS


def declared(body: list) -> Set[str]:
    """The names a stub's module or class body declares."""
    names: Set[str] = set()
    for node in body:
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            names.add(node.name)
        elif isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
            names.add(node.target.id)
        elif isinstance(node, ast.Assign):
            names.update(t.id for t in node.targets if isinstance(t, ast.Name))
    return {n for n in names if public(n)}


def stub() -> ast.Module:
    return ast.parse(STUB.read_text(), filename=str(STUB))


def stub_classes() -> Dict[str, Set[str]]:
    return {node.name: declared(node.body) for node in stub().body if isinstance(node, ast.ClassDef)}


def module_names() -> Set[str]:
    return {n for n in dir(core) if public(n)}


def members(cls: type) -> Set[str]:
    """A compiled class's own public members (object's aside)."""
    return {n for n in dir(cls) if not n.startswith("_") and not hasattr(object, n)}


def test_the_stub_and_py_typed_are_installed_beside_the_module():
    assert INSTALLED.exists(), f"the installed package ships no {INSTALLED.name} (in {INSTALLED.parent})"
    assert INSTALLED.with_name("py.typed").exists(), f"the installed package ships no py.typed (in {INSTALLED.parent})"
    assert INSTALLED.read_text() == STUB.read_text(), f"{INSTALLED} is not {STUB}: reinstall the package"


def test_every_public_name_of_the_module_is_in_the_stub_and_back():
    in_module, in_stub = module_names(), declared(stub().body)
    problems = []
    if in_module - in_stub:
        problems.append(f"the compiled module has names {STUB.name} does not declare: {sorted(in_module - in_stub)}")
    if in_stub - in_module:
        problems.append(f"{STUB.name} declares names the compiled module does not have: {sorted(in_stub - in_module)}")
    assert not problems, "\n".join(problems)


def test_every_public_member_of_each_class_is_in_the_stub_and_back():
    classes = stub_classes()
    compiled = {n: getattr(core, n) for n in module_names() if inspect.isclass(getattr(core, n))}
    assert set(classes) == set(compiled), (
        f"classes: the module's {sorted(compiled)}, {STUB.name}'s {sorted(classes)}"
    )
    problems = []
    for name, cls in sorted(compiled.items()):
        in_module, in_stub = members(cls), classes[name]
        missing, extra = sorted(in_module - in_stub), sorted(in_stub - in_module)
        if missing:
            problems.append(f"{name} has members {STUB.name} does not declare: {missing}")
        if extra:
            problems.append(f"{STUB.name} declares members {name} does not have: {extra}")
    assert not problems, "\n".join(problems)


def stub_kind(node: ast.stmt) -> str:
    """How a stub declares a class member: "property", "staticmethod" or
    "method" (an annotated name: "property", read-only as the module's)."""
    if isinstance(node, ast.FunctionDef):
        decorators = {d.id for d in node.decorator_list if isinstance(d, ast.Name)}
        return next((k for k in ("property", "staticmethod") if k in decorators), "method")
    return "property"


def module_kind(cls: type, name: str) -> str:
    """What a compiled class's member is: its getters and fields are
    descriptors (read-only: the classes are frozen or have no setters)."""
    raw = inspect.getattr_static(cls, name)
    if isinstance(raw, staticmethod):
        return "staticmethod"
    if inspect.isgetsetdescriptor(raw) or inspect.ismemberdescriptor(raw):
        return "property"
    return "method"


def parameter(name: str, default: Optional[ast.expr]) -> str:
    return name if default is None else f"{name}={ast.literal_eval(default)!r}"


def stub_parameters(fn: ast.FunctionDef) -> List[str]:
    """A stub function's parameters, ``name`` or ``name=default``."""
    a = fn.args
    positional = a.posonlyargs + a.args
    defaults: List[Optional[ast.expr]] = [None] * (len(positional) - len(a.defaults))
    defaults += a.defaults
    return [parameter(p.arg, d) for p, d in zip(positional, defaults)] + [
        parameter(p.arg, d) for p, d in zip(a.kwonlyargs, a.kw_defaults)
    ]


def module_parameters(fn: Any) -> List[str]:
    """A compiled function's parameters, from its text signature."""
    return [
        p.name if p.default is inspect.Parameter.empty else f"{p.name}={p.default!r}"
        for p in inspect.signature(fn).parameters.values()
    ]


def test_every_member_is_of_its_kind_and_every_signature_is_the_modules():
    """Property, static method or method as in the module; the same
    parameters, in order, with the same defaults (pyo3's text
    signatures)."""
    problems = []
    functions = {node.name: node for node in stub().body if isinstance(node, ast.FunctionDef)}
    for name, node in sorted(functions.items()):
        if hasattr(core, name) and stub_parameters(node) != module_parameters(getattr(core, name)):
            problems.append(f"{name}: {STUB.name} has {stub_parameters(node)}, the module {module_parameters(getattr(core, name))}")
    for cls_node in (n for n in stub().body if isinstance(n, ast.ClassDef)):
        cls = getattr(core, cls_node.name, None)
        for node in cls_node.body:
            name = node.name if isinstance(node, ast.FunctionDef) else getattr(getattr(node, "target", None), "id", "")
            if cls is None or name.startswith("_") or not hasattr(cls, name):
                continue
            at = f"{cls_node.name}.{name}"
            kind, want = stub_kind(node), module_kind(cls, name)
            if kind != want:
                problems.append(f"{at}: a {kind} in {STUB.name}, a {want} in the module")
            elif kind in ("method", "staticmethod"):
                assert isinstance(node, ast.FunctionDef)
                got, expected = stub_parameters(node), module_parameters(getattr(cls, name))
                if kind == "method":
                    got, expected = got[1:], expected[1:]  # self
                if got != expected:
                    problems.append(f"{at}: {STUB.name} has {got}, the module {expected}")
    assert not problems, "\n".join(problems)


def test_the_module_all_is_what_the_stub_declares():
    """pyo3 lists what the module adds in ``__all__``: the same names."""
    exported = set(getattr(core, "__all__", module_names()))
    assert exported == declared(stub().body), (
        f"the module's __all__ {sorted(exported)} against {STUB.name}'s {sorted(declared(stub().body))}"
    )

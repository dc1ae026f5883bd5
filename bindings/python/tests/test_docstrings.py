"""Every public class, method, property and function of magcal_nn has a
docstring that help() shows, type hints on every parameter and on its
return, and a docstring that names each parameter and says what it returns."""

import inspect
import pydoc
import re

import magcal_nn as magcal


def public_callables():
    """(name, function) for each public function, method and property getter;
    (name, class) for each public class."""
    for name in magcal.__all__:
        obj = getattr(magcal, name)
        if inspect.isclass(obj):
            yield name, obj
            for attr, member in vars(obj).items():
                if attr.startswith("_") and attr != "__init__":
                    continue
                if isinstance(member, property):
                    yield f"{name}.{attr}", member.fget
                elif isinstance(member, (classmethod, staticmethod)):
                    yield f"{name}.{attr}", member.__func__
                elif inspect.isfunction(member):
                    yield f"{name}.{attr}", member
        elif inspect.isfunction(obj):
            yield name, obj


def test_the_walk_finds_the_api():
    names = {name for name, _ in public_callables()}
    for expected in ("Calibrator", "Calibrator.train", "Calibrator.report",
                     "Calibrator.from_bytes", "Calibrator.correct_mag",
                     "compass_heading", "MagcalError", "Report", "Status", "Model"):
        assert expected in names, expected


def test_every_public_callable_has_a_docstring():
    missing = [
        name for name, obj in public_callables()
        if not name.endswith(".__init__") and not (obj.__doc__ or "").strip()
    ]
    assert missing == [], f"no docstring: {missing}"


def test_every_public_function_is_typed_and_documents_its_parameters():
    problems = []
    for name, obj in public_callables():
        if inspect.isclass(obj):
            continue
        signature = inspect.signature(obj)
        # A constructor's parameters are documented on its class.
        owner = getattr(magcal, name.split(".")[0])
        doc = inspect.getdoc(owner if name.endswith(".__init__") else obj) or ""
        for parameter in signature.parameters.values():
            if parameter.name in ("self", "cls"):
                continue
            if parameter.annotation is inspect.Parameter.empty:
                problems.append(f"{name}: {parameter.name} has no type hint")
            if not re.search(rf"\b{re.escape(parameter.name)} \(", doc):
                problems.append(f"{name}: the docstring gives no type for {parameter.name}")
        if signature.return_annotation is inspect.Signature.empty:
            problems.append(f"{name}: no return type hint")
        elif signature.return_annotation not in ("None", None) and "Returns:" not in doc:
            problems.append(f"{name}: the docstring says nothing under Returns:")
    assert problems == [], "\n".join(problems)


def test_help_shows_the_docstrings():
    text = pydoc.render_doc(magcal.Calibrator, renderer=pydoc.plaintext)
    assert "Trains on the samples in the window" in text
    assert "data (bytes, bytearray or memoryview)" in text
    assert "Returns:" in text

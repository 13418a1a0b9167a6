"""The public Python API (`tisim.__all__`) is documented: every name, and every public
method and property of the classes, carries a docstring."""

import inspect

import pytest

import tisim

PUBLIC = [n for n in tisim.__all__ if n != "__version__"]


@pytest.mark.parametrize("name", PUBLIC)
def test_public_name_has_a_docstring(name):
    obj = getattr(tisim, name)
    assert inspect.getdoc(obj), f"tisim.{name} has no docstring"
    if inspect.isclass(obj):
        undocumented = [
            m
            for m, f in vars(obj).items()
            if not m.startswith("_") and (inspect.isfunction(f) or isinstance(f, property)) and not f.__doc__
        ]
        assert not undocumented, f"tisim.{name}: undocumented {undocumented}"


def test_import_is_light_and_lazy_names_resolve():
    assert tisim.run_sweep.__module__ == "tisim.sweep" and tisim.Result.__module__ == "tisim.result"
    with pytest.raises(AttributeError):
        tisim.no_such_name  # noqa: B018

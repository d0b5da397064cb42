"""The five top-level packages install and import."""

import importlib

import pytest


@pytest.mark.parametrize("name", ["envs", "agents", "sampler", "perception", "experiments"])
def test_package_imports_from_the_install(name):
    module = importlib.import_module(name)
    assert module.__file__ is not None
    assert module.__name__ == name

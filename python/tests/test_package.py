"""The installed package: one limited-API (abi3) module, its stubs, the
version of the library."""

import os

import rayfront
from rayfront import _rayfront


def test_abi3_module_and_stubs():
    assert _rayfront.__file__.endswith(".abi3.so"), _rayfront.__file__
    here = os.path.dirname(rayfront.__file__)
    for f in ("__init__.pyi", "_rayfront.pyi", "py.typed"):
        assert os.path.isfile(os.path.join(here, f)), f


def test_version_and_docstrings():
    assert rayfront.__version__ == _rayfront.version and rayfront.__version__.count(".") == 2
    for obj in (rayfront.render, rayfront.Renderer, rayfront.Renderer.render, rayfront.Store,
                rayfront.Store.build, rayfront.Store.verify, rayfront.presets, rayfront.dataset,
                rayfront.read_volume, rayfront.Error):
        assert obj.__doc__ and len(obj.__doc__) > 40, obj


def test_providers_listed():
    names = {name: in_process for name, _, in_process in _rayfront.providers()}
    assert names["shm"] and names["disk"] and not names["mpi"]

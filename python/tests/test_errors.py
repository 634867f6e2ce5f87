"""Errors: rayfront.Error subclasses that are also the fitting builtins,
with the library's line and status name."""

import numpy as np
import pytest

import rayfront


def test_missing_file(tmp_path):
    missing = tmp_path / "no-such.nrrd"
    with pytest.raises(FileNotFoundError) as e:
        rayfront.render(missing)
    err = e.value
    assert isinstance(err, rayfront.NotFoundError) and isinstance(err, rayfront.Error)
    assert err.status == "RF_ENOENT" and err.code == -4
    assert "no-such.nrrd" in err.message and str(err).endswith("[RF_ENOENT]")
    with pytest.raises(FileNotFoundError):
        rayfront.read_volume(missing)
    with pytest.raises(FileNotFoundError):
        rayfront.Store.build(missing, tmp_path / "x.rfb")
    with pytest.raises(FileNotFoundError):
        rayfront.render(np.zeros((4, 4, 4), np.uint8), tf=f"file:{missing}.json")


@pytest.mark.parametrize(
    "kw",
    [
        dict(size=0), dict(size=(10, 20, 30)), dict(size=16385), dict(zoom=0), dict(zoom=-1),
        dict(elevation=90), dict(fov=180), dict(step=0), dict(step=float("nan")),
        dict(frames=0), dict(rotate=400), dict(frames_per_phase="sometimes"),
        dict(frames_per_phase=0), dict(cache=0), dict(stripe=0), dict(cell=1), dict(cell=2048),
        dict(workers=0), dict(seed=-1), dict(traversal="zigzag"), dict(projection="fisheye"),
        dict(opacity_threshold=0), dict(opacity_threshold=1.5), dict(range=(1, 1)),
        dict(range=(0, float("inf"))), dict(tf="ramp:0.9,0.1,1"), dict(tf="nonesuch"),
        dict(shading="yes"), dict(spacing=(1, 0, 1)), dict(spacing=(1, 1)), dict(size=2.5),
        dict(progress=42), dict(provider="carrier-pigeon"), dict(fetch_ahead="sometimes"),
        dict(fetch_ahead=1),
    ],
)
def test_bad_arguments_are_value_errors(kw):
    with pytest.raises(ValueError) as e:
        rayfront.render(np.zeros((4, 4, 4), np.uint8), **kw)
    assert isinstance(e.value, rayfront.ArgumentError)
    assert e.value.status in ("RF_EINVAL", "RF_ERANGE", "RF_EDTYPE")
    assert e.value.message


def test_mpi_refused():
    with pytest.raises(rayfront.ArgumentError, match="mpi") as e:
        rayfront.render(np.zeros((4, 4, 4), np.uint8), provider="mpi")
    assert isinstance(e.value, ValueError)
    with pytest.raises(ValueError, match="mpi"):
        rayfront.Renderer("whatever.rfb", provider="mpi")


def test_disk_needs_a_store(tmp_path):
    with pytest.raises(ValueError, match="Store.build"):
        rayfront.render(np.zeros((4, 4, 4), np.uint8), provider="disk")
    raw = tmp_path / "v.raw"
    np.zeros((4, 4, 4), np.uint8).tofile(raw)
    with pytest.raises(rayfront.FormatError):
        rayfront.render(raw, provider="disk")


def test_raw_file_needs_dims(tmp_path):
    raw = tmp_path / "v.raw"
    np.zeros((4, 4, 4), np.uint8).tofile(raw)
    with pytest.raises(rayfront.Error) as e:
        rayfront.render(raw)
    assert "dims" in str(e.value) or "raw" in str(e.value)
    with pytest.raises(rayfront.FormatError):  # a size that does not match the file
        rayfront.render(raw, dims=(5, 5, 5), dtype="uint8")
    with pytest.raises(ValueError):
        rayfront.render(raw, dims=(4, 4, 4), dtype="int64")


def test_unknown_keyword_is_type_error():
    with pytest.raises(TypeError, match="colour"):
        rayfront.render(np.zeros((4, 4, 4), np.uint8), colour="red")
    with pytest.raises(TypeError):
        rayfront.Renderer(np.zeros((4, 4, 4), np.uint8)).render(nonsense=1)


def test_fixed_options_refused_per_render():
    r = rayfront.Renderer(np.zeros((4, 4, 4), np.uint8), workers=1)
    for k, v in (("workers", 2), ("cell", 8), ("provider", "shm"), ("seed", 3)):
        with pytest.raises(rayfront.ArgumentError, match="fixed"):
            r.render(**{k: v})
    r.close()
    with pytest.raises(rayfront.ArgumentError, match="closed"):
        r.render()
    r.close()  # twice is fine


def test_bad_defaults_refused_when_made():
    with pytest.raises(rayfront.ArgumentError):
        rayfront.Renderer(np.zeros((4, 4, 4), np.uint8), zoom=0)


def test_store_cell_must_match(tmp_path):
    s = rayfront.Store.build(np.zeros((8, 8, 8), np.uint8), tmp_path / "v.rfb", cell=4)
    with pytest.raises(rayfront.ArgumentError, match="cells are 4"):
        rayfront.render(s, cell=8)
    assert rayfront.render(s, cell=4, size=8).shape == (8, 8, 4)


def test_presets_and_hierarchy():
    p = rayfront.presets()
    assert {"head", "spheres", "transparent"} <= set(p) and all(p.values())
    for name in p:
        rayfront.render(np.zeros((4, 4, 4), np.uint8), tf=name, size=4)
    for cls, base in [
        (rayfront.ArgumentError, ValueError), (rayfront.NotFoundError, FileNotFoundError),
        (rayfront.FormatError, ValueError), (rayfront.CorruptError, rayfront.FormatError),
        (rayfront.InputOutputError, OSError), (rayfront.OutOfMemoryError, MemoryError),
        (rayfront.NotSupportedError, NotImplementedError),
        (rayfront.ProviderError, RuntimeError),
    ]:
        assert issubclass(cls, base) and issubclass(cls, rayfront.Error)

"""Arrays in: every dtype; Fortran order, slices and negative strides are
copied (in the one pass that reads the voxels into the engine), never
refused; byte-swapped arrays, other dtypes and other ranks are refused."""

import numpy as np
import pytest

import rayfront
from conftest import make_volume

OPTS = dict(size=(24, 20), workers=2)


def test_every_dtype_renders(volume):
    img = rayfront.render(volume, **OPTS)
    assert img.shape == (20, 24, 4) and img.dtype == np.uint8
    assert img.flags.c_contiguous and img.flags.writeable
    assert img[..., :3].any() and (img[..., 3] == 255).all()


def test_fortran_order_is_copied_not_refused(volume):
    want = rayfront.render(volume, **OPTS)
    f = np.asfortranarray(volume)
    assert not f.flags.c_contiguous
    assert np.array_equal(rayfront.render(f, **OPTS), want)


def test_strided_and_reversed_views(volume):
    big = np.zeros((volume.shape[0] * 2, volume.shape[1], volume.shape[2] * 3), volume.dtype)
    big[::2, :, 1::3] = volume
    view = big[::2, :, 1::3]
    assert not view.flags.c_contiguous
    want = rayfront.render(volume, **OPTS)
    assert np.array_equal(rayfront.render(view, **OPTS), want)
    flipped = volume[::-1, :, ::-1]
    assert np.array_equal(rayfront.render(flipped, **OPTS),
                          rayfront.render(np.ascontiguousarray(flipped), **OPTS))


def test_transposed_axes_mean_a_different_volume():
    a = make_volume(np.uint8, (16, 20, 24))
    t = a.transpose(2, 1, 0)  # now (x, y, z) order: a different volume
    r = rayfront.Renderer(t, **OPTS)
    assert r.shape == (24, 20, 16)
    assert np.array_equal(r.render(), rayfront.render(np.ascontiguousarray(t), **OPTS))


def test_array_not_used_after_the_renderer_is_made():
    a = make_volume(np.float32)
    r = rayfront.Renderer(a, **OPTS)
    want = r.render()
    a[:] = 0  # the renderer holds its own cells
    assert np.array_equal(r.render(), want)
    assert rayfront.render(a, **OPTS)[..., :3].max() == 0


def test_memoryview_and_lists():
    a = make_volume(np.uint8, (8, 9, 10))
    want = rayfront.render(a, **OPTS)
    assert np.array_equal(rayfront.render(memoryview(a), **OPTS), want)
    # nested lists become int64 arrays: refused like any other dtype
    with pytest.raises(rayfront.ArgumentError, match="int64"):
        rayfront.render(a.tolist(), **OPTS)


@pytest.mark.parametrize("dt", [">u2", ">i2", ">f4"])
def test_big_endian_refused(dt):
    a = make_volume(np.dtype(dt).newbyteorder("=").type).astype(dt)
    with pytest.raises(rayfront.ArgumentError, match="big-endian") as e:
        rayfront.render(a, **OPTS)
    assert isinstance(e.value, ValueError) and e.value.status == "RF_EINVAL"
    # converted, it renders as the native array does
    native = a.astype(a.dtype.newbyteorder("="))
    assert np.array_equal(rayfront.render(native, **OPTS),
                          rayfront.render(make_volume(native.dtype.type), **OPTS))


def test_big_endian_buffer_refused_in_c():
    # below the Python checks: the binding reads the buffer's own format
    a = make_volume(np.uint16).astype(">u2")
    with pytest.raises(rayfront.ArgumentError, match="big-endian"):
        rayfront._rayfront._Renderer(a)


@pytest.mark.parametrize("dt", [np.int8, np.int32, np.uint32, np.float64, np.bool_, np.complex64])
def test_other_dtypes_refused(dt):
    a = np.ones((4, 4, 4), dt)
    with pytest.raises(rayfront.ArgumentError, match="uint8, uint16, int16, float32") as e:
        rayfront.render(a)
    assert e.value.status == "RF_EDTYPE"


@pytest.mark.parametrize("shape", [(4, 4), (2, 3, 4, 5), (0, 4, 4)])
def test_shapes_refused(shape):
    with pytest.raises(ValueError):
        rayfront.render(np.ones(shape, np.uint8))


def test_frames_shape(head):
    img = rayfront.render(head, size=(20, 10), frames=3)
    assert img.shape == (3, 10, 20, 4)
    single = [rayfront.render(head, size=(20, 10), azimuth=30 + f) for f in range(3)]
    assert np.array_equal(img, np.stack(single))

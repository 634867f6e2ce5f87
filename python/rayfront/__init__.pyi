"""Type stubs of the rayfront package (docstrings in rayfront/__init__.py)."""

import os
from collections.abc import Callable
from typing import Any, Literal, overload

import numpy as np
import numpy.typing as npt

__version__: str
__all__ = [
    "render",
    "Renderer",
    "Store",
    "presets",
    "dataset",
    "read_volume",
    "Error",
    "ArgumentError",
    "NotFoundError",
    "FormatError",
    "CorruptError",
    "InputOutputError",
    "OutOfMemoryError",
    "NotSupportedError",
    "ProviderError",
    "Cancelled",
    "DTYPES",
]
DTYPES: tuple[str, ...]

class Error(Exception):
    message: str
    code: int
    status: str

class ArgumentError(Error, ValueError): ...
class NotFoundError(Error, FileNotFoundError): ...
class FormatError(Error, ValueError): ...
class CorruptError(FormatError): ...
class InputOutputError(Error, OSError): ...
class OutOfMemoryError(Error, MemoryError): ...
class NotSupportedError(Error, NotImplementedError): ...
class ProviderError(Error, RuntimeError): ...
class Cancelled(Error): ...

_Path = str | os.PathLike[str]
_Volume = npt.ArrayLike | _Path | Store
_Image = npt.NDArray[np.uint8]
_Stats = dict[str, Any]
_Progress = Callable[[int, int], object]
_Provider = Literal["shm", "disk", "mpi"]
_Projection = Literal["parallel", "perspective"]
_Traversal = Literal["rayfront", "scanline", "spiral", "hilbert"]
_Dtype = Literal["uint8", "uint16", "int16", "float32"]
_Triple = tuple[float, float, float]

class Renderer:
    def __init__(
        self,
        volume: _Volume,
        *,
        provider: _Provider | None = None,
        cell: int | None = None,
        workers: int | None = None,
        seed: int = 1,
        io_threads: int | None = None,
        spacing: _Triple | None = None,
        dims: tuple[int, int, int] | None = None,
        dtype: _Dtype | None = None,
        size: int | tuple[int, int] = 256,
        azimuth: float = 30.0,
        elevation: float = 20.0,
        zoom: float = 1.0,
        projection: _Projection = "parallel",
        fov: float = 30.0,
        step: float = 0.5,
        tf: str | os.PathLike[str] = "ramp:0.1,0.9,1",
        range: tuple[float, float] | None = None,
        shading: bool = False,
        frames: int = 1,
        rotate: float = 1.0,
        frames_per_phase: int | Literal["auto"] = "auto",
        cache: int = 64,
        stripe: int | Literal["auto"] = "auto",
        traversal: _Traversal = "rayfront",
        skip: bool = True,
        opacity_threshold: float = 0.99,
        stats: bool = False,
        progress: _Progress | None = None,
    ) -> None: ...
    @property
    def shape(self) -> tuple[int, int, int]: ...
    @property
    def spacing(self) -> _Triple: ...
    @property
    def value_range(self) -> tuple[float, float]: ...
    @property
    def provider(self) -> str: ...
    @property
    def workers(self) -> int: ...
    def info(self) -> dict[str, Any]: ...
    @overload
    def render(
        self,
        *,
        stats: Literal[False] = False,
        size: int | tuple[int, int] = ...,
        azimuth: float = ...,
        elevation: float = ...,
        zoom: float = ...,
        projection: _Projection = ...,
        fov: float = ...,
        step: float = ...,
        tf: str | os.PathLike[str] = ...,
        range: tuple[float, float] | None = ...,
        shading: bool = ...,
        frames: int = ...,
        rotate: float = ...,
        frames_per_phase: int | Literal["auto"] = ...,
        cache: int = ...,
        stripe: int | Literal["auto"] = ...,
        traversal: _Traversal = ...,
        skip: bool = ...,
        opacity_threshold: float = ...,
        progress: _Progress | None = ...,
    ) -> _Image: ...
    @overload
    def render(
        self,
        *,
        stats: Literal[True],
        size: int | tuple[int, int] = ...,
        azimuth: float = ...,
        elevation: float = ...,
        zoom: float = ...,
        projection: _Projection = ...,
        fov: float = ...,
        step: float = ...,
        tf: str | os.PathLike[str] = ...,
        range: tuple[float, float] | None = ...,
        shading: bool = ...,
        frames: int = ...,
        rotate: float = ...,
        frames_per_phase: int | Literal["auto"] = ...,
        cache: int = ...,
        stripe: int | Literal["auto"] = ...,
        traversal: _Traversal = ...,
        skip: bool = ...,
        opacity_threshold: float = ...,
        progress: _Progress | None = ...,
    ) -> tuple[_Image, _Stats]: ...
    def cancel(self) -> None: ...
    def close(self) -> None: ...
    def __enter__(self) -> Renderer: ...
    def __exit__(self, *exc: object) -> Literal[False]: ...

@overload
def render(
    volume: _Volume,
    *,
    stats: Literal[False] = False,
    size: int | tuple[int, int] = 256,
    azimuth: float = 30.0,
    elevation: float = 20.0,
    zoom: float = 1.0,
    projection: _Projection = "parallel",
    fov: float = 30.0,
    step: float = 0.5,
    tf: str | os.PathLike[str] = "ramp:0.1,0.9,1",
    range: tuple[float, float] | None = None,
    shading: bool = False,
    frames: int = 1,
    rotate: float = 1.0,
    frames_per_phase: int | Literal["auto"] = "auto",
    workers: int | None = None,
    cache: int = 64,
    cell: int | None = None,
    stripe: int | Literal["auto"] = "auto",
    seed: int = 1,
    traversal: _Traversal = "rayfront",
    skip: bool = True,
    opacity_threshold: float = 0.99,
    spacing: _Triple | None = None,
    provider: _Provider | None = None,
    io_threads: int | None = None,
    dims: tuple[int, int, int] | None = None,
    dtype: _Dtype | None = None,
    progress: _Progress | None = None,
) -> _Image: ...
@overload
def render(
    volume: _Volume,
    *,
    stats: Literal[True],
    size: int | tuple[int, int] = 256,
    azimuth: float = 30.0,
    elevation: float = 20.0,
    zoom: float = 1.0,
    projection: _Projection = "parallel",
    fov: float = 30.0,
    step: float = 0.5,
    tf: str | os.PathLike[str] = "ramp:0.1,0.9,1",
    range: tuple[float, float] | None = None,
    shading: bool = False,
    frames: int = 1,
    rotate: float = 1.0,
    frames_per_phase: int | Literal["auto"] = "auto",
    workers: int | None = None,
    cache: int = 64,
    cell: int | None = None,
    stripe: int | Literal["auto"] = "auto",
    seed: int = 1,
    traversal: _Traversal = "rayfront",
    skip: bool = True,
    opacity_threshold: float = 0.99,
    spacing: _Triple | None = None,
    provider: _Provider | None = None,
    io_threads: int | None = None,
    dims: tuple[int, int, int] | None = None,
    dtype: _Dtype | None = None,
    progress: _Progress | None = None,
) -> tuple[_Image, _Stats]: ...

class Store:
    path: str
    def __init__(self, path: _Path) -> None: ...
    def info(self) -> dict[str, Any]: ...
    @property
    def shape(self) -> tuple[int, int, int]: ...
    def verify(self, *, raise_errors: bool = True) -> dict[str, Any]: ...
    @classmethod
    def build(
        cls,
        source: npt.ArrayLike | _Path | Store,
        path: _Path,
        *,
        cell: int = 16,
        level: int = 3,
        threads: int = 0,
        spacing: _Triple | None = None,
        dims: tuple[int, int, int] | None = None,
        dtype: _Dtype | None = None,
    ) -> Store: ...
    def __fspath__(self) -> str: ...

def presets() -> dict[str, str]: ...
def dataset(name: Literal["head", "spheres", "transparent"], size: int | tuple[int, int, int] = 128) -> _Image: ...
def read_volume(
    path: _Path,
    *,
    dims: tuple[int, int, int] | None = None,
    dtype: _Dtype | None = None,
    spacing: _Triple | None = None,
) -> tuple[np.ndarray, _Triple]: ...

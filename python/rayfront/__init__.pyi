"""Type stubs of the rayfront package (docstrings in rayfront/__init__.py)."""

import os
from collections.abc import Callable
from typing import Any, Literal, overload

import numpy as np
import numpy.typing as npt

__version__: str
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
Volume = npt.ArrayLike | _Path | Store
Image = npt.NDArray[np.uint8]
Stats = dict[str, Any]
Progress = Callable[[int, int], object]
Provider = Literal["shm", "disk", "mpi"]
Projection = Literal["parallel", "perspective"]
Traversal = Literal["rayfront", "scanline", "spiral", "hilbert"]
Dtype = Literal["uint8", "uint16", "int16", "float32"]
Triple = tuple[float, float, float]

class Renderer:
    def __init__(
        self,
        volume: Volume,
        *,
        provider: Provider | None = None,
        cell: int | None = None,
        workers: int | None = None,
        seed: int = 1,
        io_threads: int | None = None,
        spacing: Triple | None = None,
        dims: tuple[int, int, int] | None = None,
        dtype: Dtype | None = None,
        size: int | tuple[int, int] = 256,
        azimuth: float = 30.0,
        elevation: float = 20.0,
        zoom: float = 1.0,
        projection: Projection = "parallel",
        fov: float = 30.0,
        step: float = 0.5,
        tf: str | os.PathLike[str] = "ramp:0.1,0.9,1",
        range: tuple[float, float] | None = None,
        shading: bool = False,
        frames: int = 1,
        rotate: float = 1.0,
        frames_per_phase: int | Literal["auto"] = "auto",
        cache: int = 64,
        stripe: int = 8,
        traversal: Traversal = "rayfront",
        skip: bool = True,
        opacity_threshold: float = 0.99,
        stats: bool = False,
        progress: Progress | None = None,
    ) -> None: ...
    @property
    def shape(self) -> tuple[int, int, int]: ...
    @property
    def spacing(self) -> Triple: ...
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
        projection: Projection = ...,
        fov: float = ...,
        step: float = ...,
        tf: str | os.PathLike[str] = ...,
        range: tuple[float, float] | None = ...,
        shading: bool = ...,
        frames: int = ...,
        rotate: float = ...,
        frames_per_phase: int | Literal["auto"] = ...,
        cache: int = ...,
        stripe: int = ...,
        traversal: Traversal = ...,
        skip: bool = ...,
        opacity_threshold: float = ...,
        progress: Progress | None = ...,
    ) -> Image: ...
    @overload
    def render(
        self,
        *,
        stats: Literal[True],
        size: int | tuple[int, int] = ...,
        azimuth: float = ...,
        elevation: float = ...,
        zoom: float = ...,
        projection: Projection = ...,
        fov: float = ...,
        step: float = ...,
        tf: str | os.PathLike[str] = ...,
        range: tuple[float, float] | None = ...,
        shading: bool = ...,
        frames: int = ...,
        rotate: float = ...,
        frames_per_phase: int | Literal["auto"] = ...,
        cache: int = ...,
        stripe: int = ...,
        traversal: Traversal = ...,
        skip: bool = ...,
        opacity_threshold: float = ...,
        progress: Progress | None = ...,
    ) -> tuple[Image, Stats]: ...
    def cancel(self) -> None: ...
    def close(self) -> None: ...
    def __enter__(self) -> Renderer: ...
    def __exit__(self, *exc: object) -> Literal[False]: ...

@overload
def render(
    volume: Volume,
    *,
    stats: Literal[False] = False,
    size: int | tuple[int, int] = 256,
    azimuth: float = 30.0,
    elevation: float = 20.0,
    zoom: float = 1.0,
    projection: Projection = "parallel",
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
    stripe: int = 8,
    seed: int = 1,
    traversal: Traversal = "rayfront",
    skip: bool = True,
    opacity_threshold: float = 0.99,
    spacing: Triple | None = None,
    provider: Provider | None = None,
    io_threads: int | None = None,
    dims: tuple[int, int, int] | None = None,
    dtype: Dtype | None = None,
    progress: Progress | None = None,
) -> Image: ...
@overload
def render(
    volume: Volume,
    *,
    stats: Literal[True],
    size: int | tuple[int, int] = 256,
    azimuth: float = 30.0,
    elevation: float = 20.0,
    zoom: float = 1.0,
    projection: Projection = "parallel",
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
    stripe: int = 8,
    seed: int = 1,
    traversal: Traversal = "rayfront",
    skip: bool = True,
    opacity_threshold: float = 0.99,
    spacing: Triple | None = None,
    provider: Provider | None = None,
    io_threads: int | None = None,
    dims: tuple[int, int, int] | None = None,
    dtype: Dtype | None = None,
    progress: Progress | None = None,
) -> tuple[Image, Stats]: ...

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
        spacing: Triple | None = None,
        dims: tuple[int, int, int] | None = None,
        dtype: Dtype | None = None,
    ) -> Store: ...
    def __fspath__(self) -> str: ...

def presets() -> dict[str, str]: ...
def dataset(name: Literal["head", "spheres", "transparent"], size: int | tuple[int, int, int] = 128) -> Image: ...
def read_volume(
    path: _Path,
    *,
    dims: tuple[int, int, int] | None = None,
    dtype: Dtype | None = None,
    spacing: Triple | None = None,
) -> tuple[np.ndarray, Triple]: ...

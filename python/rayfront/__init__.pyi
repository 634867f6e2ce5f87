"""Type stubs of the rayfront package (docstrings in rayfront/__init__.py)."""

import os
from collections.abc import Callable
from typing import Any, Literal, TypedDict, Unpack, overload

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
_Volume = npt.ArrayLike | _Path | Store
_Image = npt.NDArray[np.uint8]
_Stats = dict[str, Any]
_Progress = Callable[[int, int], object]
_Provider = Literal["shm", "disk", "mpi"]
_Projection = Literal["parallel", "perspective"]
_Traversal = Literal["rayfront", "scanline", "spiral", "hilbert"]
_Dtype = Literal["uint8", "uint16", "int16", "float32"]
_Triple = tuple[float, float, float]

class _ViewOptions(TypedDict, total=False):
    """The view options (Renderer.render's; defaults in its docstring)."""

    size: int | tuple[int, int]
    azimuth: float
    elevation: float
    zoom: float
    projection: _Projection
    fov: float
    step: float | None
    level: int | Literal["auto"]
    tf: str | os.PathLike[str]
    range: tuple[float, float] | None
    shading: bool
    frames: int
    rotate: float
    frames_per_phase: int | Literal["auto"]
    cache: int
    stripe: int | Literal["auto"]
    traversal: _Traversal
    skip: bool
    opacity_threshold: float
    light: tuple[float, float] | None
    shadows: bool
    shadow_res: int | Literal["auto"]
    shadow_level: int | Literal["auto"]
    progress: _Progress | None

class _Options(_ViewOptions, total=False):
    """The view options and those fixed for a Renderer's life."""

    provider: _Provider | None
    cell: int | None
    workers: int | None
    seed: int
    io_threads: int | None
    spacing: _Triple | None
    dims: tuple[int, int, int] | None
    dtype: _Dtype | None

class Renderer:
    def __init__(self, volume: _Volume, *, stats: bool = False, **options: Unpack[_Options]) -> None: ...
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
    def render(self, *, stats: Literal[False] = False, **options: Unpack[_ViewOptions]) -> _Image: ...
    @overload
    def render(self, *, stats: Literal[True], **options: Unpack[_ViewOptions]) -> tuple[_Image, _Stats]: ...
    def cancel(self) -> None: ...
    def close(self) -> None: ...
    def __enter__(self) -> Renderer: ...
    def __exit__(self, *exc: object) -> Literal[False]: ...

@overload
def render(volume: _Volume, *, stats: Literal[False] = False, **options: Unpack[_Options]) -> _Image: ...
@overload
def render(volume: _Volume, *, stats: Literal[True], **options: Unpack[_Options]) -> tuple[_Image, _Stats]: ...

class Store:
    path: str
    def __init__(self, path: _Path) -> None: ...
    def info(self) -> dict[str, Any]: ...
    @property
    def shape(self) -> tuple[int, int, int]: ...
    @property
    def levels(self) -> int: ...
    def verify(self, *, raise_errors: bool = True) -> dict[str, Any]: ...
    @classmethod
    def build(
        cls,
        source: npt.ArrayLike | _Path | Store,
        path: _Path,
        *,
        cell: int = 16,
        levels: int | Literal["auto"] = 1,
        zstd_level: int = 3,
        threads: int = 0,
        level: int = 0,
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

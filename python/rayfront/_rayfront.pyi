"""Stubs of the C binding under the rayfront package (private: use rayfront)."""

from collections.abc import Callable, Mapping
from typing import Any, final

from _typeshed import ReadableBuffer

version: str
TF_TABLE: int
DEFAULT_CELL: int

@final
class _Renderer:
    def __new__(
        cls,
        source: str | ReadableBuffer,
        provider: str = "shm",
        cell: int = 16,
        cell_given: bool = False,
        workers: int = 0,
        seed: int = 1,
        io_threads: int = 0,
        dims: tuple[int, int, int] | None = None,
        dtype: str | None = None,
        spacing: tuple[float, float, float] | None = None,
        level: int = 0,
    ) -> _Renderer: ...
    def render(
        self,
        width: int,
        height: int,
        frames: int,
        projection: str = "parallel",
        azimuth: float = 30.0,
        elevation: float = 20.0,
        zoom: float = 1.0,
        fov: float = 30.0,
        rotate: float = 1.0,
        step: float = 0.5,
        tf: str = "ramp:0.1,0.9,1",
        range: tuple[float, float] | None = None,
        shading: bool = False,
        skip: bool = True,
        opacity_threshold: float = 0.99,
        traversal: str = "rayfront",
        cache: int = 64,
        stripe: int = 0,
        frames_per_phase: int = 0,
        progress: Callable[[int, int], object] | None = None,
        stats: bool = False,
        light: tuple[float, float] | None = None,
        shadows: bool = False,
        shadow_res: int = 0,
        shadow_level: int = 0,
    ) -> tuple[bytearray, list[dict[str, Any]] | None]: ...
    def cancel(self) -> None: ...
    def close(self) -> None: ...
    def info(self) -> dict[str, Any]: ...

def _set_error_classes(base: type[Exception], by_code: Mapping[int, type[Exception]]) -> None: ...
def presets() -> list[tuple[str, str]]: ...
def check_tf(spec: str) -> None: ...
def status_name(code: int) -> tuple[str, str]: ...
def dataset(name: str, x: int, y: int, z: int) -> bytearray: ...
def read_volume(
    path: str,
    dims: tuple[int, int, int] | None,
    dtype: str | None,
    spacing: tuple[float, float, float] | None,
) -> tuple[bytearray, tuple[int, int, int], str, tuple[float, float, float]]: ...
def store_info(path: str, level: int = 0) -> dict[str, Any]: ...
def store_verify(
    path: str, level: int = 0, filter: bool = False
) -> tuple[int, int, int, list[tuple[int, str, str]], str]: ...
def store_build(
    path: str,
    source: str | ReadableBuffer,
    cell: int,
    zstd_level: int,
    threads: int,
    dims: tuple[int, int, int] | None,
    dtype: str | None,
    spacing: tuple[float, float, float] | None,
    levels: int,
    level: int,
) -> None: ...
def input_levels(
    path: str,
    dims: tuple[int, int, int] | None,
    dtype: str | None,
    spacing: tuple[float, float, float] | None,
) -> list[tuple[tuple[int, int, int], tuple[float, float, float]]] | None: ...
def shadow_level_for(dims: tuple[int, int, int]) -> int: ...
def level_pick(
    projection: str,
    zoom: float,
    fov: float,
    width: int,
    height: int,
    extent: tuple[float, float, float],
    spacings: list[tuple[float, float, float]],
) -> int: ...
def cores() -> int: ...
def providers() -> list[tuple[str, str, bool]]: ...

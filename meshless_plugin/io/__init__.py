"""I/O: JSON/CSV results (atomic), scene files, pictures, VTU particle files, SPE10 data."""

from .results import (
           atomic_path,
           atomic_write,
           clean_record,
           write_columns_csv,
           write_csv,
           write_json_atomic,
)
from .scenes import (
           SceneFileError,
           read_scene_toml,
           resolve_scene,
           scene_toml,
           shipped_scenes,
           write_scene_toml,
)

__all__ = ["SceneFileError", "atomic_path", "atomic_write", "clean_record", "read_scene_toml", "resolve_scene",
           "scene_toml", "shipped_scenes", "write_columns_csv", "write_csv", "write_json_atomic", "write_scene_toml"]

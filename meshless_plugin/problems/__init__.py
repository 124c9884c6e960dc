"""Problems: scenes (TOML), exact solutions, the scene runner, the error measures and the comparison."""

from .build import SceneResult
from .exact import ExactSolution, dirichlet_series, expression_solution, mixed_series
from .runner import run_scene
from .scene import Scene, SceneError, load_scene, parse_scene, scene_dir

__all__ = ["ExactSolution", "Scene", "SceneError", "SceneResult", "dirichlet_series", "expression_solution",
           "load_scene", "mixed_series", "parse_scene", "run_scene", "scene_dir"]

"""Problems: scenes (TOML), exact solutions and the scene runner."""

from .exact import ExactSolution, dirichlet_series, expression_solution, mixed_series
from .runner import run_scene
from .scene import Scene, SceneError, load_scene, parse_scene

__all__ = ["ExactSolution", "Scene", "SceneError", "dirichlet_series", "expression_solution",
           "load_scene", "mixed_series", "parse_scene", "run_scene"]

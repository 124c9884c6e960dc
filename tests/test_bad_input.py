"""Every bad input stops with a clear, collective error that names the key or particle (the command
line's answers to bad input are in tests/test_cli.py)."""

import json

import numpy as np
import pytest
from mpi4py import MPI

from meshless_plugin.cloud import create_box_cloud, create_cloud_from_points, find_neighbours
from meshless_plugin.kernels import compute_sph_terms
from meshless_plugin.operators import assemble_isotropic
from meshless_plugin.problems import SceneError, parse_scene

BASE = {
    "name": "t",
    "domain": {"box": [[0.0, 1.0], [0.0, 1.0]]},
    "particles": {"n": [7, 7]},
    "exact": {"solution": "1 + x + y"},
}


def scene(**changes):
    d = json.loads(json.dumps(BASE))
    for key, value in changes.items():
        sec, _, k = key.partition("__")
        if k:
            d.setdefault(sec, {})[k] = value
        else:
            d[sec] = value
    return d


@pytest.mark.parametrize("changes,match", [
    ({"method__scheme": "sph"}, r"\[method\] scheme = 'sph' is not valid"),
    ({"method__kernel": "gauss"}, r"\[method\] kernel"),
    ({"method__schemes": "m-sph"}, r"unknown key \[method\] schemes"),
    ({"particle": {"n": [3, 3]}}, r"unknown key 'particle'"),
    ({"particles__n": [5]}, r"\[particles\] n has 1 entries"),
    ({"particles__perturbation": 0.7}, r"\[particles\] perturbation"),
    ({"boundary__dirichlet": ["zmax"]}, r"side\(s\) zmax"),
    ({"boundary__dirichlet": ["left"]}, r"\[boundary\] dirichlet"),
    ({"task": "simulate"}, r"task = 'simulate'"),
    ({"exact__solution": "x + foo(y)"}, None),
])
def test_bad_scene_keys_are_named(changes, match):
    d = scene(**changes)
    if match is None:
        # parses, but the unknown function is reported when the expression is used
        from meshless_plugin.problems.runner import run_scene

        with pytest.raises(ValueError, match="unknown name"):
            run_scene(parse_scene(d))
        return
    with pytest.raises(SceneError, match=match):
        parse_scene(d)


def test_missing_fields_are_named():
    d = scene()
    del d["particles"]
    with pytest.raises(SceneError, match=r"missing key \[particles\] n"):
        parse_scene(d)
    d = scene()
    del d["exact"]
    with pytest.raises(SceneError, match="dirichlet_value is missing"):
        parse_scene(d)


@pytest.mark.parametrize("perm,what", [("-1.0", "non-positive"), ("where(x > 0.5, 1.0, -2.0)", "non-positive"),
                                       ("sqrt(x - 2)", "NaN")])
def test_bad_permeability_names_the_particle(perm, what):
    from meshless_plugin.problems.runner import run_scene

    with pytest.raises(ValueError, match=rf"permeability is {what}.*particle \d+ at \["):
        with np.errstate(invalid="ignore"):
            run_scene(parse_scene(scene(physics__permeability=perm)))


def test_too_few_neighbours_names_the_particle(comm):
    c = create_box_cloud([[0, 1], [0, 1]], [11, 11], smoothing_factor=0.4, comm=comm)
    with pytest.raises(ValueError, match=r"particle \d+ at \[.*has 0 neighbour\(s\).*increase smoothing_factor"):
        assemble_isotropic(c, 1.0, "m-sph")


def test_duplicate_points_are_named():
    x = np.array([[0.0, 0.0], [0.5, 0.0], [0.5, 0.0], [0.0, 0.5], [0.5, 0.5]])
    comm = MPI.COMM_SELF
    c = create_cloud_from_points(x, volume=0.25, spacing=0.5, smoothing_factor=1.2, comm=comm)
    with pytest.raises(ValueError, match=r"duplicate points: particles 1 and 2 coincide at \[0.5, 0.0\]"):
        find_neighbours(c, 2.0)


def test_singular_correction_matrix_is_named():
    x = np.stack([np.linspace(0, 1, 6), np.zeros(6)], axis=1)  # collinear points in 2D
    c = create_cloud_from_points(x, volume=0.04, spacing=0.2, smoothing_factor=1.2, comm=MPI.COMM_SELF)
    nb = find_neighbours(c, 2.0)
    with pytest.raises(ValueError, match=r"singular correction matrix C \(Eq. \(2.37\)\) at particle 0"):
        compute_sph_terms(c, nb)
    with pytest.raises(ValueError, match=r"particle 0 at \[0.0, 0.0\] \(scheme row\) has a singular correction"):
        assemble_isotropic(c, 1.0, "schwaiger")


def test_nan_coordinates_are_named():
    x = np.array([[0.0, 0.0], [np.nan, 1.0]])
    with pytest.raises(ValueError, match=r"point 1 has a non-finite coordinate"):
        create_cloud_from_points(x, volume=1.0, comm=MPI.COMM_SELF)


def test_unknown_petsc_option_is_named():
    from meshless_plugin.problems.runner import run_scene

    d = scene(solver={"ksp_type": "gmres", "pc_type": "jacobi", "ksp_rtoll": 1e-8})
    with pytest.raises(SceneError, match=r"unknown or unused PETSc option\(s\): ksp_rtoll"):
        run_scene(parse_scene(d))


def test_zero_corner_rows_are_named(comm):
    """f = 0.5005: a lattice corner has two neighbours; Schwaiger/M-SPH rows vanish there."""
    c = create_box_cloud([[0, 1], [0, 1]], [6, 6], smoothing_factor=0.5005, comm=comm)
    with pytest.raises(ValueError, match=r"particle 0 at \[0.0, 0.0\] \(scheme row\) has an identically zero"):
        assemble_isotropic(c, 1.0, "schwaiger")
    op = assemble_isotropic(c, 1.0, "schwaiger", allow_zero_rows=True)  # e.g. for task = "operator"
    op.destroy()
    d = c.boundary_mask()[: c.n_owned]
    op = assemble_isotropic(c, 1.0, "m-sph", dirichlet=d)  # corners as Dirichlet rows: fine
    op.destroy()

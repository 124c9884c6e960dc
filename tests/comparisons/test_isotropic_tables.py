"""Smallest case of comparisons/isotropic/tables.py (Tables 4.1-4.8 and the patch tests)."""

import csv
import json

import numpy as np
from mpi4py import MPI


def test_tables_smallest_case(tmp_path, comparison):
    tables = comparison("isotropic/tables")
    out = tmp_path / f"r{MPI.COMM_WORLD.rank}"
    assert tables.main(["--part", "tables", "--tables", "4.1", "4.8", "--max-dof", "100",
                        "--realisations", "2", "--out", str(out)]) == 0
    if MPI.COMM_WORLD.rank == 0:
        rows = list(csv.DictReader(open(out / "tables.csv")))
        assert {r["table"] for r in rows} == {"4.1", "4.8"}
        assert {r["scheme"] for r in rows if r["table"] == "4.1"} >= {"m-sph", "schwaiger", "tpfa"}
        errs = np.array([float(r["error_mean"]) for r in rows])
        assert np.all(np.isfinite(errs)) and np.all(errs < 1.0)
        assert "order" in (out / "tables.md").read_text()
        data = json.loads((out / "tables.json").read_text())
        assert len(data["orders"]) == 7  # 3 schemes x 2 tables + the TPFA column of Table 4.1


def test_patch_reproduces_quadratics_in_the_interior(comparison):
    tables = comparison("isotropic/tables")
    cloud, lap, exact, _ = tables.patch_laplacian("x**2 + y**2", "m-sph", "standard", n=11, f=1.2)
    X = cloud.x[: cloud.n_owned]
    inner = np.all(np.abs(X - 2.5) < 0.5 - 2.4 * 0.1 - 1e-9, axis=1)
    assert inner.any()
    assert np.max(np.abs(lap[inner] - exact[inner])) < 1e-8 * np.max(np.abs(exact))


def test_fitted_order(comparison):
    tables = comparison("isotropic/tables")
    d = np.array([25, 100, 400, 1600])
    h = 1.0 / (np.sqrt(d) - 1)
    assert abs(tables.fitted_order(d, 3.0 * h ** 2) - 2.0) < 1e-12

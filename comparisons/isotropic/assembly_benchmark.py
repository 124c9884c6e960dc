r"""Assembly throughput of the M-SPH operator (4.44)-(4.46) against dolfinx's P1 stiffness matrix.

For each size N (default 1e5 and 1e6 unknowns, 2D), in the same run:

* **M-SPH**: ``create_box_cloud`` lattice of ``n x n ~ N`` particles, f = 1.2, cubic spline; timed:
  ``assemble_isotropic(cloud, 1.0, "m-sph")`` as a user calls it, i.e. the neighbour search fused into
  the numba row kernel plus the PETSc matrix creation (``MatCreateSeqAIJWithArrays`` /
  ``MatCreateMPIAIJWithArrays`` + ``assemble``). The cloud itself (like the mesh) is not timed. For the
  breakdown, the two-stage path (``find_neighbours``, then the rows on the stored lists) is timed too.
* **dolfinx P1**: ``create_unit_square`` with ``(nx+1)^2 ~ N`` vertices, the form
  ``inner(grad u, grad v) dx`` compiled before timing (JIT excluded); timed: ``create_matrix``
  (sparsity) + ``assemble_matrix`` + ``A.assemble()``.

The printed ratio is the throughput ratio (unknowns per second, SPH over FEM) = t_FEM / t_SPH, with
times the maximum over ranks. Each timing is the best of ``--repeat`` runs. Memory: the growth of
the peak resident set during the assembly (VmHWM after resetting it through
``/proc/self/clear_refs``, minus VmRSS before; ``resource.getrusage`` where the reset is refused),
the Python-side peak traced by ``tracemalloc`` (numpy arrays), and the bytes of the matrix' CSR
arrays (from ``Mat.getInfo`` nonzeros), all per unknown. Writes JSON to ``--out``::

    python comparisons/isotropic/assembly_benchmark.py
    mpirun -n 2 python comparisons/isotropic/assembly_benchmark.py
    python comparisons/isotropic/assembly_benchmark.py --sizes 10000 --repeat 1   # smoke test
"""

from __future__ import annotations

import argparse
import ctypes
import gc
import json
import resource
import time
import tracemalloc
from pathlib import Path

import numpy as np
from mpi4py import MPI
from petsc4py import PETSc
from scipy.spatial import cKDTree

from meshless_plugin.cloud import create_box_cloud, find_neighbours
from meshless_plugin.kernels import get_kernel
from meshless_plugin.operators import assemble_isotropic
from meshless_plugin.operators.assembly import create_aij


def _status_kb(key: str) -> int:
    with open("/proc/self/status") as fh:
        for line in fh:
            if line.startswith(key + ":"):
                return int(line.split()[1])
    return 0


def _reset_peak() -> int:
    """Reset the peak resident set (Linux: write 5 to clear_refs) and return the current RSS in bytes.

    Falls back to ``resource.getrusage`` (peak since start) where the reset is not allowed.
    """
    gc.collect()
    try:  # give freed heap pages back to the OS first, or the growth hides in reused memory
        ctypes.CDLL("libc.so.6").malloc_trim(0)
    except (OSError, AttributeError):
        pass
    try:
        with open("/proc/self/clear_refs", "w") as fh:
            fh.write("5")
    except OSError:
        pass
    return _status_kb("VmRSS") * 1024


def _peak_bytes() -> int:
    hwm = _status_kb("VmHWM")
    if hwm:
        return hwm * 1024
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024  # Linux: kB


def _csr_bytes(n_rows: int, nnz: int) -> int:
    """Bytes of an AIJ matrix's CSR arrays (values, column indices, row pointers)."""
    isz = np.dtype(PETSc.IntType).itemsize
    return nnz * (np.dtype(PETSc.ScalarType).itemsize + isz) + (n_rows + 1) * isz


def _maxt(comm, t: float) -> float:
    return comm.allreduce(t, op=MPI.MAX)


def bench_sph(comm, N: int, f: float, repeat: int, scheme: str = "m-sph") -> dict:
    n = int(round(np.sqrt(N)))
    cloud = create_box_cloud([[0.0, 1.0], [0.0, 1.0]], [n, n], smoothing_factor=f, comm=comm)
    k = get_kernel("cubic")
    best = None
    for _ in range(repeat):
        comm.Barrier()
        rss0 = _reset_peak()
        tracemalloc.start()
        t0 = time.perf_counter()
        # the library's default path: the neighbour search is fused into the row kernel
        op = assemble_isotropic(cloud, 1.0, scheme=scheme, kernel="cubic")
        t2 = time.perf_counter()
        _, py_peak = tracemalloc.get_traced_memory()
        tracemalloc.stop()
        rss1 = _peak_bytes()
        # PETSc creation from merged CSR arrays (MatCreateMPIAIJWithArrays, which copies), for
        # comparison with the split arrays the library hands over (op.time_petsc)
        ai, aj, av = op.A.getValuesCSR()
        comm.Barrier()
        t3 = time.perf_counter()
        B = create_aij(comm, cloud.n_owned, cloud.n_global, ai, aj, av)
        t4 = time.perf_counter()
        B.destroy()
        del ai, aj, av
        # for the breakdown: the two-stage path (stored neighbour lists, then the rows)
        _reset_peak()
        comm.Barrier()
        t0b = time.perf_counter()
        nb = find_neighbours(cloud, k.support)
        t1b = time.perf_counter()
        op2 = assemble_isotropic(cloud, 1.0, scheme=scheme, kernel="cubic", neighbours=nb)
        t2b = time.perf_counter()
        op2.destroy()
        # reference: scipy's KD-tree pair query on the same points (find_neighbours(method="kdtree") makes
        # these calls; the default method="cells" does not)
        t5 = time.perf_counter()
        radius = k.support * float(cloud.h.max()) * (1.0 + 1e-12)
        tree = cKDTree(cloud.x)
        tree_own = cKDTree(cloud.x[: cloud.n_owned]) if cloud.n_owned < cloud.n_local else tree
        tree_own.sparse_distance_matrix(tree, radius, output_type="ndarray")
        t6 = time.perf_counter()
        del tree, tree_own
        # rows of the cheapest scheme (no C, Gamma, N) on the same neighbours: the cost of the tensors
        t7 = time.perf_counter()
        opb = assemble_isotropic(cloud, 1.0, scheme="brookshaw", kernel="cubic", neighbours=nb)
        t8 = time.perf_counter()
        opb.destroy()
        mat_bytes = _csr_bytes(cloud.n_owned, int(op.A.getInfo(PETSc.Mat.InfoType.LOCAL)["nz_used"]))
        rec = {
            "n_global": cloud.n_global, "nnz": op.nnz,
            "t_total": _maxt(comm, t2 - t0),
            "t_petsc_create": _maxt(comm, op.time_petsc),
            "t_petsc_create_from_merged_csr": _maxt(comm, t4 - t3),
            "two_stage": {"t_neighbours": _maxt(comm, t1b - t0b), "t_assemble_incl_petsc": _maxt(comm, t2b - t1b),
                          "t_total": _maxt(comm, t2b - t0b)},
            "rss_growth_bytes": comm.allreduce(rss1 - rss0),
            "tracemalloc_peak_bytes": comm.allreduce(py_peak),
            "petsc_mat_bytes": comm.allreduce(mat_bytes),
            "neighbour_pairs": comm.allreduce(nb.n_pairs),
        }
        rec["t_search_and_rows"] = max(rec["t_total"] - rec["t_petsc_create"], 0.0)
        rec["t_kdtree_query"] = _maxt(comm, t6 - t5)
        rec["t_brookshaw_assemble_incl_petsc"] = _maxt(comm, t8 - t7)
        op.destroy()
        del nb
        if best is None or rec["t_total"] < best["t_total"]:
            best = rec
    return best


def bench_fem(comm, N: int, repeat: int) -> dict:
    import ufl
    from dolfinx import fem, mesh
    from dolfinx.fem.petsc import assemble_matrix, create_matrix

    nx = int(round(np.sqrt(N))) - 1
    msh = mesh.create_unit_square(comm, nx, nx)
    V = fem.functionspace(msh, ("Lagrange", 1))
    u, v = ufl.TrialFunction(V), ufl.TestFunction(V)
    a = fem.form(ufl.inner(ufl.grad(u), ufl.grad(v)) * ufl.dx)  # JIT here, not timed
    best = None
    for _ in range(repeat):
        comm.Barrier()
        rss0 = _reset_peak()
        tracemalloc.start()
        t0 = time.perf_counter()
        A = create_matrix(a)
        t1 = time.perf_counter()
        A.zeroEntries()
        assemble_matrix(A, a)
        A.assemble()
        t2 = time.perf_counter()
        _, py_peak = tracemalloc.get_traced_memory()
        tracemalloc.stop()
        rss1 = _peak_bytes()
        info = A.getInfo(PETSc.Mat.InfoType.LOCAL)
        nnz = int(A.getInfo(PETSc.Mat.InfoType.GLOBAL_SUM)["nz_used"])
        rec = {"n_global": V.dofmap.index_map.size_global, "nnz": nnz,
               "t_create_matrix": _maxt(comm, t1 - t0), "t_assemble": _maxt(comm, t2 - t1),
               "t_total": _maxt(comm, t2 - t0), "rss_growth_bytes": comm.allreduce(rss1 - rss0),
               "tracemalloc_peak_bytes": comm.allreduce(py_peak),
               "petsc_mat_bytes": comm.allreduce(_csr_bytes(A.getLocalSize()[0], int(info["nz_used"])))}
        A.destroy()
        if best is None or rec["t_total"] < best["t_total"]:
            best = rec
    return best


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--sizes", type=int, nargs="*", default=[100_000, 1_000_000])
    p.add_argument("--f", type=float, default=1.2)
    p.add_argument("--scheme", default="m-sph")
    p.add_argument("--repeat", type=int, default=2)
    p.add_argument("--out", type=Path, default=Path("comparisons/out/isotropic"))
    args, _ = p.parse_known_args(argv)
    comm = MPI.COMM_WORLD
    # warm-up: numba compilation (cached) and dolfinx JIT on tiny problems, not timed
    bench_sph(comm, 400, args.f, 1, args.scheme)
    bench_fem(comm, 400, 1)
    results = []
    for N in args.sizes:
        s = bench_sph(comm, N, args.f, args.repeat, args.scheme)
        fe = bench_fem(comm, N, args.repeat)
        ratio = (s["n_global"] / s["t_total"]) / (fe["n_global"] / fe["t_total"])
        rec = {"N": N, "ranks": comm.size, "f": args.f, "scheme": args.scheme, "sph": s, "fem": fe,
               "throughput_ratio": ratio}
        results.append(rec)
        if comm.rank == 0:
            ns, nf = s["n_global"], fe["n_global"]
            print(f"N = {N:>8d} ranks {comm.size}: SPH {ns} unknowns, nnz/row {s['nnz'] / ns:.1f}: "
                  f"total {s['t_total']:.3f} s = neighbour search fused into the rows "
                  f"{s['t_search_and_rows']:.3f} + PETSc create {s['t_petsc_create']:.3f}")
            ts = s["two_stage"]
            print(f"{'':>22s}for reference: two-stage path (stored neighbour lists) {ts['t_total']:.3f} s = "
                  f"find_neighbours {ts['t_neighbours']:.3f} + rows and create {ts['t_assemble_incl_petsc']:.3f}; "
                  f"scipy cKDTree build + pair query {s['t_kdtree_query']:.3f} s; Brookshaw rows + create "
                  f"on stored neighbours {s['t_brookshaw_assemble_incl_petsc']:.3f} s; PETSc create from "
                  f"merged CSR {s['t_petsc_create_from_merged_csr']:.3f} s")
            print(f"{'':>22s}FEM {nf} unknowns, nnz/row {fe['nnz'] / nf:.1f}: "
                  f"total {fe['t_total']:.3f} s = create_matrix {fe['t_create_matrix']:.3f} + "
                  f"assemble {fe['t_assemble']:.3f}")
            print(f"{'':>22s}throughput SPH {ns / s['t_total']:.3e}/s, FEM {nf / fe['t_total']:.3e}/s, "
                  f"ratio SPH/FEM = {ratio:.2f}")
            for name, r, nn in (("SPH", s, ns), ("FEM", fe, nf)):
                print(f"{'':>22s}{name} memory per unknown: RSS growth {r['rss_growth_bytes'] / nn:.0f} B, "
                      f"tracemalloc peak {r['tracemalloc_peak_bytes'] / nn:.0f} B, "
                      f"PETSc matrix {r['petsc_mat_bytes'] / nn:.0f} B")
    if comm.rank == 0:
        args.out.mkdir(parents=True, exist_ok=True)
        fname = args.out / f"assembly_benchmark_np{comm.size}.json"
        fname.write_text(json.dumps({"results": results}, indent=1))
        print(f"wrote {fname}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

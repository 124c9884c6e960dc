r"""Meshless discretizations of :math:`-\nabla\cdot(m \nabla u) = g` with a scalar mobility ``m``.

All schemes are written in the two-point form of Eq. (4.2)/(4.4),

.. math:: \langle \nabla\cdot(m\nabla u)\rangle_I = \sum_J T_{IJ}\,(u_J - u_I),

and assembled as the matrix of :math:`-\langle\nabla\cdot(m\nabla u)\rangle` (positive diagonal
``A_II = sum_J T_IJ``, ``A_IJ = -T_IJ``). With ``b_IJ = (r_J - r_I) . gradW_IJ / |r_J - r_I|^2``
and the corrected gradient ``g*_IJ`` of Eq. (2.36):

==========================  ===================================================================
``brookshaw``               ``T = (m_I + m_J) V_J b_IJ``, Eq. (4.14)
``brookshaw-corrected``     ``T = (tr C / n) (m_I + m_J) V_J b_IJ``, Eq. (4.28)
``schwaiger``               ``T = (tr Gamma^-1 / n) (m_I + m_J) V_J (b_IJ - N . g*_IJ)``,
                            Eqs. (4.29)-(4.32) (the bracket of (4.29) reduces to this sum)
``m-sph``                   ``T = (tr Gamma*^-1 / n) (m_I + m_J) V_J (b_IJ - N~ . g*_IJ)``,
                            Eqs. (4.44)-(4.46), (4.88), with the fallback (4.45)
``m-sph-harmonic``          as ``m-sph`` with ``m_I + m_J`` replaced by ``4 m_I m_J/(m_I + m_J)``,
                            Eqs. (4.64)-(4.65)
==========================  ===================================================================

Notes
-----
* Eq. (4.64) prints the effective mobility as ``m_I m_J / (m_I + m_J)``, half the harmonic mean,
  which would make (4.65) a quarter of (4.44) for constant ``m``. We use twice the harmonic mean,
  ``4 m_I m_J / (m_I + m_J)``, which equals ``m_I + m_J = 2m`` for constant mobility, as the
  consistency of (4.65) with (4.44) requires.
* ``Gamma*`` of Eq. (4.46) is computed with ``Gamma`` of (4.32) as its first term (identical for the
  radial gradients (2.31), (2.33), (2.34) by Lemma 4.2); this keeps (4.44) exact for quadratics on
  symmetric stencils also with (2.32). Our reading of the switch (4.45): Gamma* is used where it is definite
  (positive, or negative as it always is on one-sided 1D stencils, by Cauchy-Schwarz) with all
  Cholesky pivots above ``0.05 |tr Gamma*| / n``. Elsewhere (Gamma* singular, as at the edges of a
  lattice with f = 0.5005, or indefinite, as at most boundary particles in 2D) the row is normalised
  with Gamma. The thesis then also sets N~ = 0, which loses linear consistency at those rows (a
  residual of ~2e2 for a linear field on the unit patch); by default we keep N~, which makes these
  rows Schwaiger's and keeps every row exact for linear fields (``gamma_star_fallback="thesis"``
  gives the literal version).
* Normalisation. For a quadratic field all the corrected schemes give the bracket ``H : Gamma*``
  (Schwaiger's too, since N = N~ for radial gradients); (4.44) then multiplies by
  ``tr(Gamma*^-1)/n``. By the AM-HM inequality ``tr(G) tr(G^-1) >= n^2``, so that factor biases the
  Laplacian of ``|x|^2`` upwards wherever Gamma* is anisotropic, which is the case at every particle
  of a random cloud: the solution error then stagnates under refinement (measured on -div((1+x)
  grad u) = g, u = 1 + x^2 y, f = 1.2, 10 % perturbation: 3.0e-4, 1.2e-4, 8.9e-5, 7.6e-5 for
  n = 11..81). With ``n / tr(Gamma*)`` instead the same runs give 2.9e-4, 9.3e-5, 2.5e-5, 1.1e-5
  (order 1.6; at 30 % perturbation order 1.3 against 0.0). Schwaiger's scheme keeps the printed
  ``tr(Gamma^-1)/n``, which is the better choice for it (order 1.55 against 0.70 with
  ``n / tr Gamma``). So M-SPH uses ``normalization="inverse-trace"`` by default and both choices are
  available for every scheme.
* Dirichlet rows are identity rows; Neumann rows are Eq. (4.85) divided by ``h_I``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt
from petsc4py import PETSc

from .._parallel import raise_collectively
from ..cloud import Neighbours, PointCloud, find_neighbours
from ..cloud.neighbours import build_cells, neighbour_error
from ..kernels import get_kernel, gradient_id
from ..kernels.rows import ROW_ISOLATED, ROW_SINGULAR_C, ROW_SINGULAR_GAMMA
from . import _isotropic_jit as jit
from .assembly import SplitCSR, create_aij, create_aij_split, row_kinds, scale_dirichlet_rows

__all__ = ["ISOTROPIC_SCHEMES", "IsotropicOperator", "assemble_isotropic", "check_mobility"]

#: scheme name -> (scheme id, mobility mean id, equations)
ISOTROPIC_SCHEMES: dict[str, tuple[int, int, str]] = {
    "brookshaw": (jit.BROOKSHAW, jit.MEAN_SUM, "Eq. (4.14)"),
    "brookshaw-corrected": (jit.BROOKSHAW_CORRECTED, jit.MEAN_SUM, "Eq. (4.28)"),
    "schwaiger": (jit.SCHWAIGER, jit.MEAN_SUM, "Eqs. (4.29)-(4.32)"),
    "m-sph": (jit.MSPH, jit.MEAN_SUM, "Eqs. (4.44)-(4.46)"),
    "m-sph-harmonic": (jit.MSPH, jit.MEAN_HARMONIC, "Eqs. (4.64)-(4.65)"),
}


@dataclass
class IsotropicOperator:
    """An assembled meshless operator and what was learnt while assembling it.

    Attributes
    ----------
    A : PETSc.Mat
        ``-<div(m grad u)>`` on scheme rows, identity on Dirichlet rows, (4.85)/h on Neumann rows.
    row_kind : (n_owned,) int array
        0 scheme row, 1 Dirichlet, 2 Neumann.
    scale : (n_owned,) array
        Normalisation ``tr(Gamma^-1)/n`` (or ``tr(Gamma*^-1)/n``, ``tr(C)/n``) of each row.
    n_fallback : int
        Global number of rows where Eq. (4.45) fell back to Gamma.
    """

    A: PETSc.Mat
    cloud: PointCloud
    _neighbours: Neighbours | None
    scheme: str
    kernel: str
    gradient: str
    row_kind: npt.NDArray[np.int8]
    scale: npt.NDArray[np.float64]
    n_fallback: int
    nnz: int
    time_neighbours: float
    time_assemble: float
    fallback_rows: npt.NDArray[np.int64] = field(default_factory=lambda: np.zeros(0, np.int64))
    #: the diagonal D of the Dirichlet rows (their right-hand side is D times the boundary value)
    dirichlet_scale: float = 1.0
    #: seconds spent creating the PETSc matrix from the rows (included in ``time_assemble``)
    time_petsc: float = 0.0

    @property
    def neighbours(self) -> Neighbours:
        """The neighbour lists of the rows (searched again on first access where the assembly
        fused the search into the rows and did not keep them)."""
        if self._neighbours is None:
            self._neighbours = find_neighbours(self.cloud, get_kernel(self.kernel).support)
        return self._neighbours

    def destroy(self) -> None:
        if self.A is not None:
            self.A.destroy()
            self.A = None  # type: ignore[assignment]


def check_mobility(cloud: PointCloud, m: npt.NDArray[np.float64], name: str = "permeability") -> None:
    """Collective check that a scalar mobility is finite and positive; names the first bad particle."""
    m = np.asarray(m, dtype=np.float64)
    msg = None
    if m.shape != (cloud.n_local,):
        msg = f"{name} must have one value per local particle ({cloud.n_local}), got shape {m.shape}"
    else:
        bad = np.flatnonzero(~(np.isfinite(m[: cloud.n_owned]) & (m[: cloud.n_owned] > 0)))
        if bad.size:
            I = int(bad[0])
            kind = "NaN/inf" if not np.isfinite(m[I]) else "non-positive"
            msg = (f"{name} is {kind} ({m[I]!r}) at particle {int(cloud.global_index[I])} at "
                   f"{cloud.x[I].tolist()}; {bad.size} particle(s) affected: {name} must be > 0")
    raise_collectively(cloud.comm, msg)


def assemble_isotropic(
    cloud: PointCloud,
    mobility: npt.ArrayLike | float = 1.0,
    scheme: str = "m-sph",
    kernel: str = "cubic",
    gradient: str = "standard",
    dirichlet: npt.ArrayLike | None = None,
    neumann: npt.ArrayLike | None = None,
    neighbours: Neighbours | None = None,
    gamma_star_fallback: str = "keep-nt",
    normalization: str | None = None,
    allow_zero_rows: bool = False,
    dirichlet_diagonal: float | str = 1.0,
) -> IsotropicOperator:
    """Assemble a meshless operator for ``-div(m grad u)`` into a distributed PETSc AIJ matrix.

    Parameters
    ----------
    cloud : PointCloud
    mobility : scalar or (n_local,) array of the mobility/permeability at all local particles
        (owned and ghosts; see :meth:`PointCloud.ghost_update`), positive and finite.
    scheme : one of :data:`ISOTROPIC_SCHEMES`
    kernel : ``"cubic"``, ``"quintic"``, ``"wendland-c2"``
    gradient : kernel gradient definition, ``"standard"`` (2.31), ``"normalized-full"`` (2.32),
        ``"normalized"`` (2.33), ``"normalized-pair"`` (2.34)
    dirichlet, neumann : boolean masks over the owned particles (Dirichlet wins where both are set)
    neighbours : precomputed neighbour lists (must match the kernel support)
    gamma_star_fallback : ``"keep-nt"`` (default) or ``"thesis"``: what M-SPH rows do where
        Gamma* is not usable (see the module notes)
    normalization : ``"trace-inverse"`` (``tr(G^-1)/n`` with G = Gamma, Gamma* or C^-1, as printed
        in (4.28), (4.29), (4.44)) or ``"inverse-trace"`` (``n / tr(G)``, exact for ``|x|^2`` whatever
        the anisotropy of G); default: ``"inverse-trace"`` for the M-SPH schemes and
        ``"trace-inverse"`` for the others (see the module notes for the measurements)
    dirichlet_diagonal : the diagonal D of the Dirichlet rows (``D u_I = D g_I``: multiply their
        right-hand side by :attr:`IsotropicOperator.dirichlet_scale`), or ``"auto"`` (the mean
        diagonal of the scheme rows)
    allow_zero_rows : accept scheme rows that are identically zero (a stencil on which linear
        consistency leaves no freedom, e.g. a lattice corner with two neighbours at f < 0.71); by
        default they raise, naming the particle, since they make the matrix singular

    Raises
    ------
    ValueError
        Collectively, naming the particle: non-positive/NaN mobility, isolated or duplicate points,
        singular correction matrix (2.37) or singular Gamma (4.32) on a row that needs them.
    """
    if scheme not in ISOTROPIC_SCHEMES:
        raise ValueError(f"unknown scheme {scheme!r}: choose one of {', '.join(ISOTROPIC_SCHEMES)}")
    if gamma_star_fallback not in ("keep-nt", "thesis"):
        raise ValueError(f"gamma_star_fallback must be 'keep-nt' or 'thesis', got {gamma_star_fallback!r}")
    if normalization is None:
        normalization = "inverse-trace" if scheme.startswith("m-sph") else "trace-inverse"
    if normalization not in ("trace-inverse", "inverse-trace"):
        raise ValueError(f"normalization must be 'trace-inverse' or 'inverse-trace', got {normalization!r}")
    k = get_kernel(kernel)
    gdef = gradient_id(gradient)
    sid, mean, _ = ISOTROPIC_SCHEMES[scheme]
    m = np.broadcast_to(np.asarray(mobility, dtype=np.float64), (cloud.n_local,)).copy()
    check_mobility(cloud, m)
    t0 = time.perf_counter()
    n = cloud.n_owned
    kind = row_kinds(n, dirichlet, neumann)
    norm = jit.NORM_INVERSE_TRACE if normalization == "inverse-trace" else jit.NORM_TRACE_INVERSE
    keep = gamma_star_fallback == "keep-nt"
    normal = np.ascontiguousarray(cloud.normal, dtype=np.float64)
    status = np.zeros(n, np.int64)
    fallback = np.zeros(n, np.int64)
    scale = np.zeros(n, np.float64)
    if neighbours is None and gdef == 0 and cloud.n_local:
        # radial gradient (2.31) without given neighbours: the search is fused into the rows
        csr = _assemble_radial_cells(cloud, m, k, sid, mean, kind, normal, keep, norm, status,
                                     fallback, scale)
        return _finish(cloud, None, k, scheme, gradient, kind, csr, status, fallback, scale,
                       allow_zero_rows, dirichlet_diagonal, t0, t0)
    if neighbours is None:
        neighbours = find_neighbours(cloud, k.support)
    t1 = time.perf_counter()
    it = PETSc.IntType
    if gdef == 0:  # radial gradient (2.31): the lean path (identical rows, see assemble_rows_radial)
        n_ghost_pairs = int(np.count_nonzero(neighbours.indices >= n))
        n_d = neighbours.n_pairs - n_ghost_pairs + n
        csr = SplitCSR(np.zeros(n + 1, it), np.empty(n_d, it), np.empty(n_d),
                       np.zeros(n + 1, it), np.empty(n_ghost_pairs, it), np.empty(n_ghost_pairs))
        jit.assemble_rows_radial(n, cloud.x, cloud.volume, cloud.h, m, cloud.global_index,
                                 neighbours.indptr, neighbours.indices, k.kid, k.sigma(cloud.dim), sid,
                                 mean, kind, normal, keep, norm, csr.indptr_d, csr.cols_d, csr.vals_d,
                                 csr.indptr_o, csr.cols_o, csr.vals_o, status, fallback, scale)
    else:
        out_indptr = np.zeros(n + 1, np.int64)
        np.cumsum(np.diff(neighbours.indptr) + 1, out=out_indptr[1:])
        cols = np.empty(out_indptr[-1], it)  # written once, handed to PETSc as they are
        vals = np.empty(out_indptr[-1], np.float64)
        jit.assemble_rows_fused(n, cloud.x, cloud.volume, cloud.h, m, cloud.global_index,
                                neighbours.indptr, neighbours.indices, k.kid, k.sigma(cloud.dim), gdef,
                                sid, mean, kind, normal, keep, norm, out_indptr, cols, vals, status,
                                fallback, scale)
        csr = (out_indptr, cols, vals)
    return _finish(cloud, neighbours, k, scheme, gradient, kind, csr, status, fallback, scale,
                   allow_zero_rows, dirichlet_diagonal, t0, t1)


def _finish(cloud, neighbours, k, scheme, gradient, kind, csr, status, fallback, scale,
            allow_zero_rows, dirichlet_diagonal, t0, t1) -> IsotropicOperator:
    """Row checks (collective), Dirichlet scaling, the PETSc matrix and the operator record;
    ``csr`` is a :class:`~.assembly.SplitCSR` or merged ``(indptr, global columns, values)``."""
    comm = cloud.comm
    n = cloud.n_owned
    if allow_zero_rows:
        status[status == jit.ROW_ZERO] = 0
    raise_collectively(comm, _status_message(cloud, status, scheme, kind))
    tc = time.perf_counter()
    if isinstance(csr, SplitCSR):
        dscale = scale_dirichlet_rows(comm, csr.indptr_d, csr.cols_d, csr.vals_d, kind,
                                      dirichlet_diagonal)
        A = create_aij_split(comm, n, cloud.n_global, csr)
        nnz = csr.nnz
    else:
        indptr, cols, vals = csr
        offset = int(cloud.global_index[0]) if n else 0
        dscale = scale_dirichlet_rows(comm, indptr, cols, vals, kind, dirichlet_diagonal, offset)
        A = create_aij(comm, n, cloud.n_global, indptr, cols, vals)
        nnz = int(cols.size)
    t2 = time.perf_counter()
    fb_rows = np.flatnonzero(fallback)
    return IsotropicOperator(
        A=A, cloud=cloud, _neighbours=neighbours, scheme=scheme, kernel=k.name, gradient=gradient,
        row_kind=kind.astype(np.int8), scale=scale,
        n_fallback=int(comm.allreduce(int(fb_rows.size))), nnz=int(comm.allreduce(nnz)),
        time_neighbours=t1 - t0, time_assemble=t2 - t1, fallback_rows=fb_rows, dirichlet_scale=dscale,
        time_petsc=t2 - tc,
    )


#: ball volume over the volume of the 3^d cell stencil, for a first guess of the matrix size
_BALL_FRACTION = {1: 2.0 / 3.0, 2: np.pi / 9.0, 3: 4.0 * np.pi / 81.0}


def _grown(a, used, cap):
    return np.concatenate([a[:used], np.empty(cap - used, a.dtype)])


def _assemble_radial_cells(cloud, m, k, sid, mean, kind, normal, keep, norm, status, fallback,
                           scale) -> SplitCSR:
    """Split CSR rows of the radial schemes with the neighbour search fused in (see
    :func:`~._isotropic_jit.assemble_rows_radial_cells`); checks the cloud (duplicate or isolated
    particles) collectively. The column and value arrays are allocated from an estimate and grown
    if it falls short; the unused tail is never written, so it is never paged in."""
    n = cloud.n_owned
    support = float(k.support)
    cells = build_cells(cloud.x, cloud.h, support)
    occ = np.diff(cells[3])
    mean_occ = float(np.dot(occ, occ)) / max(cloud.n_local, 1)  # occupancy seen by a point
    per_row = 3 ** cloud.dim * mean_occ * _BALL_FRACTION[cloud.dim] * 1.3 + 2
    cap_d = int(n * per_row) + 64
    cap_o = int((cloud.n_local - n) * per_row) + 64  # each ghost is a column of ~per_row rows
    it = PETSc.IntType
    csr = SplitCSR(np.zeros(n + 1, it), np.empty(cap_d, it), np.empty(cap_d),
                   np.zeros(n + 1, it), np.empty(cap_o, it), np.empty(cap_o))
    I, od, oo = 0, 0, 0
    dup_i = dup_j = -1
    while True:
        I, od, oo, di, dj = jit.assemble_rows_radial_cells(
            I, od, oo, n, cloud.x, cloud.volume, cloud.h, m, cloud.global_index, support, 1e-12,
            k.kid, k.sigma(cloud.dim), sid, mean, kind, normal, keep, norm, cells, csr.indptr_d,
            csr.cols_d, csr.vals_d, csr.indptr_o, csr.cols_o, csr.vals_o, status, fallback, scale)
        if dup_i < 0 and di >= 0:
            dup_i, dup_j = di, dj
        if I == n:
            break
        # the estimate fell short: extrapolate from the rows done
        row_max = 3 ** cloud.dim * int(cells[5]) + 1
        if od + row_max > csr.cols_d.size:
            cap_d = max(cap_d + cap_d // 2, int(1.25 * od / max(I, 1) * n) + row_max + 64)
            csr.cols_d, csr.vals_d = _grown(csr.cols_d, od, cap_d), _grown(csr.vals_d, od, cap_d)
        if oo + row_max > csr.cols_o.size:
            cap_o = max(cap_o + cap_o // 2, int(1.25 * oo / max(I, 1) * n) + row_max + 64)
            csr.cols_o, csr.vals_o = _grown(csr.cols_o, oo, cap_o), _grown(csr.vals_o, oo, cap_o)
    counts = np.diff(csr.indptr_d) + np.diff(csr.indptr_o) - 1
    raise_collectively(cloud.comm, neighbour_error(cloud, dup_i, dup_j, counts, support))
    csr.cols_d, csr.vals_d = csr.cols_d[:od], csr.vals_d[:od]
    csr.cols_o, csr.vals_o = csr.cols_o[:oo], csr.vals_o[:oo]
    return csr


def _status_message(cloud: PointCloud, status, scheme: str, kind) -> str | None:
    bad = np.flatnonzero(status != 0)
    if not bad.size:
        return None
    I = int(bad[0])
    where = f"particle {int(cloud.global_index[I])} at {cloud.x[I].tolist()}"
    code = int(status[I])
    row = {0: "scheme", 1: "Dirichlet", 2: "Neumann"}[int(kind[I])]
    if code == ROW_ISOLATED:
        what = "is isolated (no neighbour inside its support)"
    elif code == ROW_SINGULAR_C:
        what = ("has a singular correction matrix C (Eq. (2.37)): its neighbours do not span the "
                "space (too few or collinear)")
    elif code == ROW_SINGULAR_GAMMA:
        what = f"has a singular or indefinite Gamma (Eq. (4.32)) needed by {scheme!r}"
    elif code == jit.ROW_ZERO:
        what = (f"has an identically zero {scheme!r} row: its stencil leaves no freedom to a linearly "
                "consistent scheme (e.g. a corner with only its two edge neighbours); make it a "
                "boundary-condition particle")
    else:  # pragma: no cover
        what = f"failed with status {code}"
    return (f"{where} ({row} row) {what}; {bad.size} particle(s) affected: increase "
            "smoothing_factor, or check the particle layout")

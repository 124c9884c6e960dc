"""The plane-strain passes (passes2d) and the step pair list against the generic 3x3 passes."""

import numpy as np
import pytest

from meshless_plugin.impact import LeapfrogIntegrator, TLSPHScheme, create_box_body, get_material
from meshless_plugin.impact.integrator import kick_and_bounds
from meshless_plugin.impact.pairs import build_step_pairs
from meshless_plugin.impact.passes2d import internal_forces_2d, internal_forces_2d_half

W = 0.2e-3


def _spall_2d(specialised, planes=True, physics=True):
    """Al onto Ti at 660 m/s in plane strain, 3 particles across, with damage and fracture."""
    al, ti = get_material("Al2024-T4"), get_material("Ti", D_star=5e3)
    dx = W / 3
    bodies = [create_box_body("flyer", al, [-0.6e-3, 0.0], [0.0, W], dx, [660.0, 0.0]),
              create_box_body("target", ti, [0.0, 0.0], [1.2e-3, W], dx, perturbation=0.1,
                              seed=3)]
    opts = dict(damage=True, heating=True, fracture=True, return_order=2) if physics else {}
    sc = TLSPHScheme(specialised=specialised, h_factor=1.2, **opts)
    sc.setup(bodies, 2, [(1, 0.0), (1, W)] if planes else [])
    return sc


@pytest.mark.parametrize("planes,physics", [(True, True), (False, False)])
def test_plane_strain_passes_match_generic(planes, physics):
    """Same trajectory as the generic passes to round-off, through contact, plasticity, damage
    and bond breaking."""
    runs = []
    for specialised in (True, False):
        sc = _spall_2d(specialised, planes, physics)
        assert sc.specialised == specialised
        it = LeapfrogIntegrator(sc)
        for _ in range(400):
            it.step()
        runs.append(sc)
    a, b = (sc.state for sc in runs)
    assert a.t == pytest.approx(b.t, rel=1e-12)
    for name in ("u", "v", "S", "p", "e", "eps_p", "omega", "D"):
        x, y = getattr(a, name), getattr(b, name)
        if y.size:
            assert np.abs(x - y).max() <= 1e-9 * np.abs(y).max(), name
    assert a.eps_p.max() > 0.0  # the run is plastic
    if physics:
        assert runs[0].n_failed == runs[1].n_failed > 0  # and bonds were cut
        assert runs[0].step_pairs.nbr.size == int(runs[0].pairs.active.sum())


def test_half_list_holds_each_pair_once():
    """The half list of the force pass is the directed list with (I, J) and (J, I) merged."""
    sc = _spall_2d(True)
    sp, pr = sc.step_pairs, sc.pairs
    n = sc.state.n
    full = {(i, int(j), int(c)) for i in range(n)
            for j, c in zip(pr.nbr[pr.indptr[i]:pr.indptr[i + 1]],
                            pr.code[pr.indptr[i]:pr.indptr[i + 1]])}
    owner = np.repeat(np.arange(n), np.diff(sp.half_indptr))
    half = list(zip(owner.tolist(), sp.half_nbr.tolist(), sp.half_code.tolist()))
    assert len(half) == len(set(half))
    assert all(i < j or (i == j and c) for i, j, c in half)
    merged = set(half) | {(j, i, c) for i, j, c in half}
    assert merged == full


@pytest.mark.parametrize("blocks", [1, 2, 3, 7])
def test_half_list_forces_match_gather(blocks):
    """The half-list pass with any number of per-thread buffers gives the gather forces."""
    rng = np.random.default_rng(11)
    sc = _spall_2d(True)
    st = sc.state
    n = st.n
    st.u[:, :2] = 1e-6 * rng.normal(size=(n, 2))
    st.v[:, :2] = rng.normal(size=(n, 2))
    st.F[:, :2, :2] += 1e-2 * rng.normal(size=(n, 2, 2))
    B = np.zeros((n, 3, 3))
    B[:, :2, :2] = 1e9 * rng.normal(size=(n, 2, 2))
    sp = sc.step_pairs
    assert sp.mirrored
    a1, q1, a2, q2 = np.zeros((n, 3)), np.zeros(n), np.zeros((n, 3)), np.zeros(n)
    internal_forces_2d(True, sp.indptr, sp.nbr, sp.code, sp.dX, sp.vg,
                       _gather_hgc(sc), sp.mirrored, st.V0, st.m, st.u, st.v, st.F, B, a1, q1, 1)
    buf = np.full((blocks, n, 3), np.nan)  # stale buffers must not leak into the sums
    internal_forces_2d_half(True, sp.half_indptr, sp.half_nbr, sp.half_code, sp.half_dX,
                            sp.half_vvg, sp.half_hgc, sp.mirrored, st.m, st.u, st.v, st.F, B,
                            buf, a2, q2)
    assert np.abs(a1 - a2).max() <= 1e-12 * np.abs(a1).max()
    assert np.abs(q1 - q2).max() <= 1e-12 * np.abs(q1).max()
    # momentum: the pair forces cancel (no external force)
    assert abs(np.sum(st.m * a2[:, 0])) <= 1e-12 * np.sum(st.m * np.abs(a2[:, 0]))


def _gather_hgc(sc):
    """Hourglass coefficients of the full directed list (the gather pass reads them)."""
    pr, st = sc.pairs, sc.state
    keep = pr.active != 0
    owner = np.repeat(np.arange(st.n), np.diff(pr.indptr))[keep]
    nbr = pr.nbr[keep]
    R2 = np.einsum("ij,ij->i", pr.dX[keep], pr.dX[keep])
    E = sc._E
    return (-0.25 * sc.options["hourglass"]) * st.V0[owner] * st.V0[nbr] * (
        E[owner] + E[nbr]) * pr.w[keep] / R2


def test_step_pairs_drop_broken_bonds():
    sc = _spall_2d(True)
    pr, st = sc.pairs, sc.state
    st.failed[5] = 1.0
    sc.break_bonds()
    sp = sc.step_pairs
    assert sp.nbr.size == int(pr.active.sum()) < pr.nbr.size
    owner = np.repeat(np.arange(st.n), np.diff(sp.indptr))
    assert not np.any((owner == 5) | (sp.nbr == 5))
    fresh = build_step_pairs(pr, st.V0, sc._E, 2, sc.options["hourglass"])
    assert np.array_equal(fresh.half_nbr, sp.half_nbr)


def test_fused_kick_and_bounds_match_numpy():
    """The integrator's fused half-kick returns the bounds (2.62)-(2.63) of stable_dt."""
    rng = np.random.default_rng(5)
    n = 50
    v, a = rng.normal(size=(n, 3)), rng.normal(size=(n, 3))
    a[3] = 0.0
    h, dt_loc = rng.uniform(1, 2, n), rng.uniform(1, 2, n)
    v0 = v.copy()
    dc, ta = kick_and_bounds(0.1, 3, v, a, h, dt_loc, 1)
    assert np.allclose(v, v0 + 0.05 * a, rtol=1e-14)
    amag = np.linalg.norm(a, axis=1)
    assert dc == dt_loc.min()
    assert ta == pytest.approx(np.sqrt(h[amag > 0] / amag[amag > 0]).min(), rel=1e-14)


def _numpy_pair_forces(sc, u, v, F, B):
    """Accelerations and hourglass heating written out with NumPy over the full directed list of
    ``ReferencePairs`` (an independent transcription of Eq. (2.50) and of the Ganzenmueller force
    of the ``terms`` module notes)."""
    pr, st = sc.pairs, sc.state
    keep = pr.active != 0
    I = np.repeat(np.arange(st.n), np.diff(pr.indptr))[keep]
    J = pr.nbr[keep]
    s, X = pr.sgn[keep], pr.dX[keep]
    g = (st.V0[I] * st.V0[J] * pr.gfac[keep])[:, None] * X  # V_I V_J g_IJ
    f = np.einsum("kab,kb->ka", B[I], g) + s * np.einsum("kab,kb->ka", B[J], s * g)
    dx = X + s * u[J] - u[I]
    r2 = np.einsum("ka,ka->k", dx, dx)
    dI = np.einsum("ka,ka->k", np.einsum("kab,kb->ka", F[I], X) - dx, dx)
    dJ = np.einsum("ka,ka->k", s * np.einsum("kab,kb->ka", F[J], s * X) - dx, dx)
    E = sc._E
    R2 = np.einsum("ka,ka->k", X, X)
    alpha_hg = sc.options["hourglass"]
    c = -0.25 * alpha_hg * st.V0[I] * st.V0[J] * (E[I] + E[J]) * pr.w[keep] / R2
    fh = (c * (dI + dJ) / r2)[:, None] * dx
    q = -0.5 * np.einsum("ka,ka->k", fh, v[I] - s * v[J])
    acc = np.zeros((st.n, 3))
    qh = np.zeros(st.n)
    np.add.at(acc, I, f + fh)
    np.add.at(qh, I, q)
    return acc / st.m[:, None], qh / st.m


@pytest.mark.parametrize("dim", [2, 3])
def test_force_passes_match_numpy_reference(dim):
    """The half-list force passes (2D and 3D, with the mirror images of symmetry planes) give the
    stress and hourglass forces and the hourglass heating of a NumPy transcription."""
    rng = np.random.default_rng(3)
    al = get_material("Al2024-T4")
    dx = W / 3
    if dim == 3:
        body = create_box_body("b", al, [0, 0, 0], [1e-3, W, W], dx, perturbation=0.1, seed=2)
        planes = [(1, 0.0), (1, W), (2, 0.0), (2, W)]
    else:
        body = create_box_body("b", al, [0, 0], [1e-3, W], dx, perturbation=0.1, seed=2)
        planes = [(1, 0.0), (1, W)]
    sc = TLSPHScheme()
    st = sc.setup([body], dim, planes)
    n = st.n
    u, v = np.zeros((n, 3)), np.zeros((n, 3))
    u[:, :dim] = 1e-6 * rng.normal(size=(n, dim))
    v[:, :dim] = rng.normal(size=(n, dim))
    F = np.broadcast_to(np.eye(3), (n, 3, 3)).copy()
    F[:, :dim, :dim] += 1e-2 * rng.normal(size=(n, dim, dim))
    B = np.zeros((n, 3, 3))
    B[:, :dim, :dim] = 1e9 * rng.normal(size=(n, dim, dim))
    st.u[:], st.v[:], st.F[:], sc.B[:] = u, v, F, B
    sc.compute_forces(0)  # no contact: one body
    a_ref, q_ref = _numpy_pair_forces(sc, u, v, F, B)
    assert sc.step_pairs.mirrored and np.abs(a_ref).max() > 0 and np.abs(q_ref).max() > 0
    assert np.abs(st.a - a_ref).max() <= 1e-11 * np.abs(a_ref).max()
    assert np.abs(st.q_hg - q_ref).max() <= 1e-11 * np.abs(q_ref).max()

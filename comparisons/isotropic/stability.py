r"""Stiff and extreme cases of the isotropic schemes: monotonicity (section 4.4.1) and von Neumann
growth factors (Eqs. (4.93)-(4.95), Fig. 4.11) of [Thesis]_.

Three studies:

``monotonicity``
    The operator ``A`` of ``-<div grad u>`` with every row a scheme row (no boundary conditions), on
    an ``n x n`` lattice of the unit square, uniform or perturbed (``--perturbations``), for
    ``--fs``. Per row class (interior: support inside the square; edge; corner: the support reaches
    two sides) we count the share of rows with the M-matrix sign pattern (``a_II > 0``,
    ``a_IJ <= 0``), and the share satisfying the sufficient conditions of Lemma 4.19:
    ``Gamma-bar`` strictly diagonally dominant and, with ``xi = N~ C`` (Eq. (4.92)) and
    ``s_J = 1 - xi . (r_J - r_I)``, (4.90) all ``s_J`` of one sign where Gamma* is used, (4.91) all
    ``s_J > 0`` where the row fell back to Gamma (4.45).

``contrast``
    Dirichlet problem with a sharp interface at x = 1/2 between particle columns, mobility 1 on the
    left and ``c`` (1, 1e4, 1e6, 1e8) on the right, exact solution piecewise linear in x (continuous
    flux), u = 0 at x = 0 and u = 1 at x = 1. We report the 2-norm condition number (dense, small
    sizes), the discrete maximum principle violations (values outside [0, 1]), and the error.

``vonneumann``
    Growth factors (4.95) ``lambda_j = 1 + tau e^{-i k.r_j} <L>[e^{i k.r}]_j`` for all particles j and
    wave vectors k on a grid of [-pi/h_p, pi/h_p]^2, tau = 0.25 h_p^2 (0.25 in lattice units),
    uniform and random layouts; PNG like Fig. 4.11.

Writes CSV/JSON/PNG under ``--out``::

    python comparisons/isotropic/stability.py            # a few minutes
    python comparisons/isotropic/stability.py --quick    # seconds
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
from petsc4py import PETSc

from meshless_plugin.cloud import create_box_cloud
from meshless_plugin.io import write_csv
from meshless_plugin.kernels import compute_sph_terms
from meshless_plugin.operators import assemble_isotropic

SCHEMES = ["brookshaw-corrected", "schwaiger", "m-sph", "m-sph-harmonic"]
LABEL = {"brookshaw-corrected": "CB-SPH (4.28)", "schwaiger": "S-SPH (4.29)-(4.32)",
         "m-sph": "M-SPH (4.44)-(4.46)", "m-sph-harmonic": "M-SPH harmonic (4.65)"}


def _comm_self():
    return PETSc.COMM_SELF.tompi4py()


def dense(A: PETSc.Mat) -> np.ndarray:
    ai, aj, av = A.getValuesCSR()
    n = A.getSize()[0]
    D = np.zeros((n, A.getSize()[1]))
    rows = np.repeat(np.arange(n), np.diff(ai))
    D[rows, aj] = av
    return D


def row_classes(cloud) -> np.ndarray:
    """0 interior (support inside the square), 1 edge (reaches one side), 2 corner (two sides)."""
    X = cloud.x[: cloud.n_owned]
    R = 2.0 * cloud.h[: cloud.n_owned]  # cubic spline support 2h
    hit_x = (X[:, 0] - R < 0) | (X[:, 0] + R > 1)
    hit_y = (X[:, 1] - R < 0) | (X[:, 1] + R > 1)
    return hit_x.astype(int) + hit_y.astype(int)


def _sdd(G: np.ndarray) -> np.ndarray:
    """Strict diagonal dominance of each (dim, dim) matrix (with a positive diagonal)."""
    d = np.abs(np.einsum("kii->ki", G))
    off = np.sum(np.abs(G), axis=2) - d
    return (d > off) & (np.einsum("kii->ki", G) > 0).all(axis=1)[:, None].repeat(G.shape[1], 1)


def monotonicity(n: int, f: float, perturbation: float, seed: int, scheme: str) -> dict:
    cloud = create_box_cloud([[0.0, 1.0], [0.0, 1.0]], [n, n], smoothing_factor=f,
                             perturbation=perturbation, seed=seed, comm=_comm_self())
    op = assemble_isotropic(cloud, 1.0, scheme=scheme, kernel="cubic", gradient="standard")
    D = dense(op.A)
    nb = op.neighbours
    terms = compute_sph_terms(cloud, nb, "cubic", "standard", check=False)
    no = cloud.n_owned
    diag = np.diag(D).copy()
    off = D - np.diag(diag)
    typical = float(np.median(np.abs(diag)))
    zero_row = np.max(np.abs(D), axis=1) < 1e-8 * typical  # rows that vanish (up to round-off)
    sign_ok = (diag > 1e-8 * typical) & (off.max(axis=1) <= 1e-14 * np.abs(diag))
    dd_ok = (diag > 1e-8 * typical) & (diag >= np.sum(np.abs(off), axis=1) * (1 - 1e-12))
    fb = np.zeros(no, bool)
    fb[op.fallback_rows] = True
    # Lemma 4.19, Eq. (4.92): xi = N~ C, s_J = 1 - xi . (r_J - r_I)
    xi = np.einsum("ka,kab->kb", terms.Nt, terms.C)
    rows = np.repeat(np.arange(no), np.diff(nb.indptr))
    s = 1.0 - np.einsum("kb,kb->k", xi[rows], terms.dx)
    smin = np.full(no, np.inf)
    smax = np.full(no, -np.inf)
    np.minimum.at(smin, rows, s)
    np.maximum.at(smax, rows, s)
    tol = 1e-8  # s_J is O(1); |s_J| below tol counts as zero (neither sign)
    same_sign = (smin > tol) | (smax < -tol)       # (4.90)
    positive = smin > tol                          # (4.91)
    if scheme.startswith("m-sph"):  # Gamma-bar of (4.45): Gamma* unless the row fell back
        G = np.where(fb[:, None, None], terms.Gamma, terms.Gamma_star)
    else:
        G = terms.Gamma
    sdd = _sdd(G).all(axis=1)
    if scheme.startswith("m-sph"):
        lemma = sdd & np.where(fb, positive, same_sign)
    else:  # the lemma is stated for M-SPH; for the others we report (4.91) with Gamma
        lemma = sdd & positive
    cls = row_classes(cloud)
    out = {"n": n, "f": f, "perturbation": perturbation, "seed": seed, "scheme": scheme,
           "rows": int(no), "n_fallback": int(fb.sum()), "xi_norm_mean": float(np.mean(np.linalg.norm(xi, axis=1)))}
    for name, sel in (("all", np.ones(no, bool)), ("interior", cls == 0), ("edge", cls == 1), ("corner", cls == 2)):
        k = max(int(sel.sum()), 1)
        out[f"mmatrix_sign_{name}"] = float(sign_ok[sel].sum() / k)
        out[f"diag_dominant_{name}"] = float(dd_ok[sel].sum() / k)
        out[f"lemma_{name}"] = float(lemma[sel].sum() / k)
        out[f"cond_4_90_{name}"] = float(same_sign[sel].sum() / k)
        out[f"cond_4_91_{name}"] = float(positive[sel].sum() / k)
        out[f"gamma_sdd_{name}"] = float(sdd[sel].sum() / k)
    # do the sufficient conditions predict the sign pattern? (rows where lemma holds but pattern fails)
    out["lemma_but_not_sign"] = int((lemma & ~sign_ok).sum())
    out["zero_rows"] = int(zero_row.sum())
    op.destroy()
    return out


def contrast_case(n: int, f: float, perturbation: float, seed: int, scheme: str, c: float,
                  want_cond: bool) -> dict:
    cloud = create_box_cloud([[0.0, 1.0], [0.0, 1.0]], [n, n], smoothing_factor=f,
                             perturbation=perturbation, seed=seed, comm=_comm_self())
    no = cloud.n_owned
    X = cloud.x[:no]
    m = np.where(X[:, 0] < 0.5, 1.0, c)
    a = 1.0 / (0.5 + 0.5 / c)
    ue = np.where(X[:, 0] < 0.5, a * X[:, 0], 0.5 * a + (a / c) * (X[:, 0] - 0.5))
    dmask = cloud.boundary_mask()[:no]
    op = assemble_isotropic(cloud, m, scheme=scheme, kernel="cubic", gradient="standard", dirichlet=dmask)
    b = np.where(dmask, ue, 0.0)
    D = dense(op.A)
    out = {"n": n, "f": f, "perturbation": perturbation, "seed": seed, "scheme": scheme, "contrast": c}
    try:
        uh = np.linalg.solve(D, b)
        out["error_l2"] = float(np.sqrt(np.mean((uh - ue) ** 2)))
        out["error_max"] = float(np.max(np.abs(uh - ue)))
        viol = (uh < -1e-10) | (uh > 1 + 1e-10)
        out["dmp_violations"] = int(viol.sum())
        out["dmp_overshoot"] = float(max(0.0, -uh.min(), uh.max() - 1.0))
    except np.linalg.LinAlgError:
        out.update(error_l2=np.nan, error_max=np.nan, dmp_violations=-1, dmp_overshoot=np.nan)
    if want_cond:
        out["cond2"] = float(np.linalg.cond(D))
        # also the row-scaled (Jacobi) condition number, which removes the mobility scale
        out["cond2_jacobi"] = float(np.linalg.cond(D / np.abs(np.diag(D))[:, None]))
    # M-matrix sign pattern of the scheme rows
    sr = ~dmask
    diag = np.diag(D)
    off = D - np.diag(diag)
    sign_ok = (diag > 0) & (off.max(axis=1) <= 1e-14 * np.abs(diag))
    out["mmatrix_sign_rows"] = float(sign_ok[sr].mean())
    op.destroy()
    return out


def von_neumann(n: int, f: float, perturbation: float, seed: int, scheme: str, nk: int,
                tau_lattice: float = 0.25) -> dict:
    cloud = create_box_cloud([[0.0, 1.0], [0.0, 1.0]], [n, n], smoothing_factor=f,
                             perturbation=perturbation, seed=seed, comm=_comm_self())
    op = assemble_isotropic(cloud, 1.0, scheme=scheme, kernel="cubic", gradient="standard")
    no = cloud.n_owned
    X = cloud.x[:no]
    hp = 1.0 / (n - 1)
    tau = tau_lattice * hp * hp
    ai, aj, av = op.A.getValuesCSR()
    rows = np.repeat(np.arange(no), np.diff(ai))
    ks = np.linspace(-np.pi / hp, np.pi / hp, nk)
    lam = np.empty((nk * nk, no), complex)
    q = 0
    for kx in ks:
        for ky in ks:
            ph = np.exp(1j * (kx * X[:, 0] + ky * X[:, 1]))
            Lu = -np.bincount(rows, weights=(av * ph[aj]).real, minlength=no) \
                - 1j * np.bincount(rows, weights=(av * ph[aj]).imag, minlength=no)  # <L> = -A
            lam[q] = 1.0 + tau * np.conj(ph) * Lu                                     # Eq. (4.95)
            q += 1
    cls = row_classes(cloud)
    mag = np.abs(lam)
    op.destroy()
    return {"lam": lam, "cls": cls, "summary": {
        "n": n, "f": f, "perturbation": perturbation, "scheme": scheme, "tau_lattice": tau_lattice,
        "max_abs_all": float(mag.max()), "max_abs_interior": float(mag[:, cls == 0].max()),
        "share_gt1_all": float(np.mean(mag > 1 + 1e-12)),
        "share_gt1_interior": float(np.mean(mag[:, cls == 0] > 1 + 1e-12)),
        "max_imag_interior": float(np.abs(lam[:, cls == 0].imag).max())}}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--n", type=int, default=20, help="particles per direction (even: interface between columns)")
    p.add_argument("--fs", type=float, nargs="*", default=[0.5005, 0.6006, 1.2])
    p.add_argument("--perturbations", type=float, nargs="*", default=[0.0, 0.1, 0.3])
    p.add_argument("--contrasts", type=float, nargs="*", default=[1.0, 1e4, 1e6, 1e8])
    p.add_argument("--seeds", type=int, default=5, help="random layouts per perturbation")
    p.add_argument("--nk", type=int, default=25, help="wave numbers per direction (von Neumann)")
    p.add_argument("--part", choices=["monotonicity", "contrast", "vonneumann", "all"], default="all")
    p.add_argument("--quick", action="store_true")
    p.add_argument("--out", type=Path, default=Path("comparisons/out/isotropic"))
    args, _ = p.parse_known_args(argv)
    if args.quick:
        args.n, args.seeds, args.nk = 10, 1, 7
        args.perturbations, args.contrasts = [0.0, 0.3], [1.0, 1e8]
    out = args.out
    out.mkdir(parents=True, exist_ok=True)
    command = "python comparisons/isotropic/stability.py " + " ".join(
        argv if argv is not None else __import__("sys").argv[1:])
    t0 = time.perf_counter()
    summary = {"command": command}
    if args.part in ("monotonicity", "all"):
        rows = []
        for f in args.fs:
            for pert in args.perturbations:
                for seed in range(1 if pert == 0 else args.seeds):
                    for s in SCHEMES:
                        try:
                            rows.append(monotonicity(args.n, f, pert, seed, s))
                        except ValueError as err:
                            rows.append({"n": args.n, "f": f, "perturbation": pert, "seed": seed,
                                         "scheme": s, "failed": str(err)[:200]})
        write_csv(out / "stability_monotonicity.csv", rows)
        summary["monotonicity"] = rows
        print(f"monotonicity: {len(rows)} cases [{time.perf_counter() - t0:.1f} s]", flush=True)
    if args.part in ("contrast", "all"):
        rows = []
        for f in args.fs:
            for pert in args.perturbations:
                for seed in range(1 if pert == 0 else min(args.seeds, 3)):
                    for c in args.contrasts:
                        for s in ("schwaiger", "m-sph", "m-sph-harmonic"):
                            try:
                                rows.append(contrast_case(args.n, f, pert, seed, s, c, want_cond=True))
                            except ValueError as err:
                                rows.append({"n": args.n, "f": f, "perturbation": pert, "seed": seed,
                                             "scheme": s, "contrast": c, "failed": str(err)[:200]})
        write_csv(out / "stability_contrast.csv", rows)
        summary["contrast"] = rows
        print(f"contrast: {len(rows)} cases [{time.perf_counter() - t0:.1f} s]", flush=True)
    if args.part in ("vonneumann", "all"):
        vn_rows, data = [], {}
        for pert in (0.0, 0.1):
            for s in ("brookshaw-corrected", "schwaiger", "m-sph"):
                r = von_neumann(21 if not args.quick else 10, 1.2, pert, 0, s, args.nk)
                vn_rows.append(r["summary"])
                data[(pert, s)] = r
        write_csv(out / "stability_vonneumann.csv", vn_rows)
        summary["vonneumann"] = vn_rows
        try:
            import matplotlib

            matplotlib.use("Agg")
            import matplotlib.pyplot as plt

            fig, axes = plt.subplots(2, 3, figsize=(14, 9))
            th = np.linspace(0, 2 * np.pi, 400)
            for i, pert in enumerate((0.0, 0.1)):
                for j, s in enumerate(("brookshaw-corrected", "schwaiger", "m-sph")):
                    ax = axes[i, j]
                    lam, cls = data[(pert, s)]["lam"], data[(pert, s)]["cls"]
                    for c, col, lab in ((2, "tab:red", "corner"), (1, "tab:orange", "edge"),
                                        (0, "tab:blue", "interior")):
                        L = lam[:, cls == c].ravel()
                        ax.plot(L.real, L.imag, ".", ms=1.0, color=col, alpha=0.4, label=lab)
                    ax.plot(np.cos(th), np.sin(th), "k-", lw=0.8)
                    ax.set_aspect("equal")
                    sm = data[(pert, s)]["summary"]
                    ax.set_title(f"{LABEL[s]}, {'uniform' if pert == 0 else 'random 10 %'}\n"
                                 f"max|lambda| = {sm['max_abs_all']:.3f} (interior {sm['max_abs_interior']:.3f})",
                                 fontsize=9)
                    ax.set_xlabel("Re lambda")
                    ax.set_ylabel("Im lambda")
                    ax.grid(alpha=0.3)
            axes[0, 0].legend(markerscale=8, fontsize=8)
            fig.suptitle("von Neumann growth factors (4.95), tau = 0.25 h_p^2, f = 1.2 (cf. Fig. 4.11)")
            fig.tight_layout()
            fig.savefig(out / "stability_vonneumann.png", dpi=110)
            plt.close(fig)
        except ImportError:  # pragma: no cover
            pass
        print(f"von Neumann: {len(vn_rows)} cases [{time.perf_counter() - t0:.1f} s]", flush=True)
    name = "stability.json" if args.part == "all" else f"stability_{args.part}.json"
    (out / name).write_text(json.dumps(summary, indent=1, default=float))
    print(f"done in {time.perf_counter() - t0:.1f} s; outputs in {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

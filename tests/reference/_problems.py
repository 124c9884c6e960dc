"""Shared manufactured solutions for the reference tests (not collected: leading underscore)."""

import numpy as np

K_FULL = np.array([[3.0, 1.0], [1.0, 2.0]])
K_FULL_3D = np.array([[3.0, 1.0, 0.5], [1.0, 2.0, 0.3], [0.5, 0.3, 1.5]])


def smooth_2d(K=K_FULL):
    """u = sin(pi x) cos(pi y) + x with constant full K: (u, f = -div K grad u, q(x, n) = n.K grad u)."""

    def u(x):
        return np.sin(np.pi * x[:, 0]) * np.cos(np.pi * x[:, 1]) + x[:, 0]

    def grad(x):
        return np.stack(
            [
                np.pi * np.cos(np.pi * x[:, 0]) * np.cos(np.pi * x[:, 1]) + 1.0,
                -np.pi * np.sin(np.pi * x[:, 0]) * np.sin(np.pi * x[:, 1]),
            ],
            axis=1,
        )

    def f(x):
        s, c = np.sin(np.pi * x[:, 0]), np.cos(np.pi * x[:, 1])
        uxy = -np.pi**2 * np.cos(np.pi * x[:, 0]) * np.sin(np.pi * x[:, 1])
        return -(K[0, 0] * (-np.pi**2 * s * c) + 2 * K[0, 1] * uxy + K[1, 1] * (-np.pi**2 * s * c))

    def q(x, n):
        return np.einsum("mi,ij,mj->m", n, K, grad(x))

    return u, f, q


def linear(a, c=1.0):
    """u = c + a.x, f = 0, q = n.K a for a given constant K (returns u and a factory for q)."""

    def u(x):
        return c + x @ np.asarray(a)

    def q_for(K):
        return lambda x, n: np.einsum("mi,ij,j->m", n, np.asarray(K), np.asarray(a))

    return u, q_for

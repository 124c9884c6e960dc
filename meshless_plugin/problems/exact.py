r"""Exact solutions: numpy/sympy expressions and the series solutions (4.82), (4.83) of [Thesis]_.

Expression strings are numpy expressions in ``x, y, z`` (``"x**3 + y**3"``, ``"np.sin(x)*y"``);
their gradient and Laplacian are taken **symbolically** with sympy and turned back into numpy
functions, so the source term and Neumann fluxes of a manufactured problem are exact.

Expressions are parsed within a budget before sympy sees them (:func:`check_expression`): at most
:data:`MAX_EXPRESSION_CHARS` characters and :data:`MAX_EXPRESSION_NODES` syntax nodes, an exponent a
number of magnitude at most :data:`MAX_EXPONENT` or a power-free expression (no towers such as
``9**9**9``), finite number literals, comparisons only as the condition of ``where``; sympy's work is
bounded by :data:`SYMPY_SECONDS` of wall time. An expression that is a relation (``x > 0.5``), that is
undefined (``x/0``) or whose derivatives are (``Heaviside(x - 0.5)`` needs a Dirac delta) is refused
with its key named.

Notes on the series (our reading of the thesis' typos):

* (4.82) on ``[0, L] x [0, H]`` with constant values ``psi_1`` (y = 0), ``psi_2`` (x = L),
  ``psi_3`` (y = H), ``psi_4`` (x = 0): the thesis prints the same function for the x = L and
  y = H terms; we use the four standard terms, ``sin(n pi x/L) sinh(n pi (H-y)/L)`` for y = 0,
  ``sin(n pi x/L) sinh(n pi y/L)`` for y = H, ``sin(n pi y/H) sinh(n pi x/H)`` for x = L and
  ``sin(n pi y/H) sinh(n pi (L-x)/H)`` for x = 0, each over ``sinh`` of the full length.
* (4.83): the thesis prints ``sinh(lambda_n y)``; only ``sin(lambda_n y)`` satisfies
  ``u = psi_1`` at y = 0, ``du/dy = psi_3`` at y = H and Laplace's equation, so we use that.
  ``psi_2``, ``psi_3``, ``psi_4`` are the outward normal derivatives on x = L, y = H, x = 0.
"""

from __future__ import annotations

import ast
import math
import re
import signal
import threading
import time
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any, Callable

import numpy as np
import numpy.typing as npt

__all__ = ["ExactSolution", "expression_function", "expression_solution", "dirichlet_series",
           "mixed_series", "SERIES", "check_expression", "MAX_EXPRESSION_CHARS", "MAX_EXPRESSION_NODES",
           "MAX_EXPONENT", "SYMPY_SECONDS"]

#: budget of an expression string (see the module notes)
MAX_EXPRESSION_CHARS = 2000
MAX_EXPRESSION_NODES = 400
MAX_EXPONENT = 64.0
SYMPY_SECONDS = 10.0

Array = npt.NDArray[np.float64]
_ALLOWED_NAMES = {"x", "y", "z", "pi", "e", "exp", "log", "sqrt", "sin", "cos", "tan", "sinh", "cosh",
                  "tanh", "arctan", "arctan2", "atan", "atan2", "abs", "where", "minimum", "maximum",
                  "heaviside", "Heaviside", "Abs", "Min", "Max", "Piecewise", "sign", "floor"}


@dataclass
class ExactSolution:
    """An exact solution ``u`` with its gradient and (for expressions) ``div(m grad u)``.

    ``grad(x) -> (n, dim)``; ``flux(x, normal, m)`` is ``n . m grad u`` (outward normal derivative
    times the mobility), used for Neumann data; ``source(x)`` is ``-div(m grad u)`` where known.
    """

    u: Callable[[Array], Array]
    grad: Callable[[Array], Array] | None = None
    source: Callable[[Array], Array] | None = None
    flux: Callable[[Array, Array], Array] | None = None
    description: str = ""
    #: cheap boundary data (exact on the boundary, arbitrary inside); defaults to ``u``
    dirichlet: Callable[[Array], Array] | None = None


def _clean(expr: str) -> str:
    return re.sub(r"\b(np|numpy|math)\.", "", str(expr))


def _has_pow(node: ast.AST) -> bool:
    return any(isinstance(n, ast.BinOp) and isinstance(n.op, ast.Pow) for n in ast.walk(node))


def _number(node: ast.AST) -> float | None:
    if isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.UAdd)):
        v = _number(node.operand)
        return None if v is None else (-v if isinstance(node.op, ast.USub) else v)
    if isinstance(node, ast.Constant) and isinstance(node.value, (int, float)) and not isinstance(node.value, bool):
        return float(node.value)
    return None


def check_expression(expr: str, key: str) -> None:
    """Refuse (``ValueError`` naming ``key``) an expression outside the budget of the module notes.

    >>> check_expression("sin(pi*x) * y**2", "[exact] solution")
    >>> check_expression("9**9**9", "[physics] permeability")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    ValueError: [physics] permeability = '9**9**9': an exponent must be ... (no exponent towers)
    """
    text = _clean(expr)
    where = f"{key} = {expr!r}" if len(str(expr)) <= 80 else f"{key} (an expression of {len(str(expr))} characters)"
    if len(text) > MAX_EXPRESSION_CHARS:
        raise ValueError(f"{where}: longer than {MAX_EXPRESSION_CHARS} characters")
    try:
        tree = ast.parse(text.strip(), mode="eval")
    except (SyntaxError, ValueError) as err:
        raise ValueError(f"{where}: cannot parse the expression ({getattr(err, 'msg', err)})") from None
    nodes = list(ast.walk(tree))
    unknown = sorted({n.id for n in nodes if isinstance(n, ast.Name) and n.id not in _ALLOWED_NAMES})
    if unknown:
        raise ValueError(f"{where}: unknown name(s) {', '.join(unknown)}; use x, y, z and numpy functions "
                         "(sin, exp, sqrt, where, ...)")
    if len(nodes) > MAX_EXPRESSION_NODES:
        raise ValueError(f"{where}: more than {MAX_EXPRESSION_NODES} terms")
    conditions: set[int] = set()
    for n in nodes:
        if isinstance(n, ast.Call) and isinstance(n.func, ast.Name) and n.func.id == "where" and n.args:
            conditions.add(id(n.args[0]))
    for n in nodes:
        if isinstance(n, ast.Compare) and id(n) not in conditions:
            raise ValueError(f"{where}: a comparison is not a value; use where(condition, a, b)")
        if isinstance(n, (ast.BoolOp, ast.Lambda, ast.IfExp, ast.Subscript, ast.Attribute, ast.Starred,
                          ast.List, ast.Tuple, ast.Dict, ast.Set, ast.ListComp, ast.GeneratorExp, ast.NamedExpr)):
            raise ValueError(f"{where}: {type(n).__name__} is not allowed in an expression")
        if isinstance(n, ast.Constant):
            if not isinstance(n.value, (int, float)) or isinstance(n.value, bool) or not math.isfinite(n.value):
                raise ValueError(f"{where}: {n.value!r} is not a finite number (only numbers and x, y, z)")
            if abs(float(n.value)) > 1e300:
                raise ValueError(f"{where}: the number {n.value!r} is beyond 1e300")
        if isinstance(n, ast.BinOp) and isinstance(n.op, ast.Pow):
            p = _number(n.right)
            if (p is not None and abs(p) > MAX_EXPONENT) or (p is None and _has_pow(n.right)):
                raise ValueError(f"{where}: an exponent must be a number of magnitude <= {MAX_EXPONENT:g} or an "
                                 "expression without powers (no exponent towers)")
        if isinstance(n, ast.BinOp) and isinstance(n.op, (ast.BitXor, ast.BitAnd, ast.BitOr, ast.LShift,
                                                          ast.RShift, ast.FloorDiv, ast.MatMult)):
            raise ValueError(f"{where}: operator {type(n.op).__name__} is not allowed (powers are **)")


class _OverBudget(Exception):
    pass


@contextmanager
def _time_budget(seconds: float, where: str):
    """Raise ``ValueError`` naming ``where`` when the block runs longer than ``seconds`` (wall time;
    only in the main thread, where Python can take a timer signal)."""
    if threading.current_thread() is not threading.main_thread() or not hasattr(signal, "setitimer"):
        yield
        return

    def on_alarm(signum, frame):
        raise _OverBudget()

    old = signal.signal(signal.SIGALRM, on_alarm)
    left, _ = signal.setitimer(signal.ITIMER_REAL, seconds)
    t0 = time.monotonic()
    try:
        yield
    except _OverBudget:
        raise ValueError(f"{where}: sympy needs more than {seconds:g} s for this expression") from None
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)
        if left > 0:  # an outer timer keeps running
            signal.setitimer(signal.ITIMER_REAL, max(1e-3, left - (time.monotonic() - t0)))


def _defined(e, key: str, expr: str, what: str = "") -> None:
    """Refuse a sympy result that is a relation or undefined (``zoo``, ``nan``, ``oo``, Dirac deltas)."""
    import sympy as sp

    of = f" ({what})" if what else ""
    from sympy.logic.boolalg import BooleanAtom, BooleanFunction

    if not isinstance(e, sp.Expr) or isinstance(e, (BooleanAtom, BooleanFunction)):  # a Symbol is a Boolean too
        raise ValueError(f"{key} = {expr!r}: not a number-valued expression{of}; a comparison is not a value, "
                         "use where(condition, a, b)")
    if e.has(sp.zoo, sp.nan, sp.oo, -sp.oo):
        raise ValueError(f"{key} = {expr!r}: the expression{of} is undefined (a division by zero or an "
                         "infinite value)")
    if e.has(sp.DiracDelta):
        raise ValueError(f"{key} = {expr!r}: {what or 'the expression'} holds a Dirac delta (not differentiable); "
                         "an exact solution needs two derivatives: use a smooth expression")


def _sympify(expr: str, key: str):
    import sympy as sp

    check_expression(expr, key)
    x, y, z = sp.symbols("x y z", real=True)
    text = _clean(expr)
    names = set(re.findall(r"[A-Za-z_][A-Za-z_0-9]*", text))
    unknown = sorted(n for n in names if n not in _ALLOWED_NAMES)
    if unknown:
        raise ValueError(f"{key}: unknown name(s) {', '.join(unknown)} in expression {expr!r}; "
                         "use x, y, z and numpy functions (sin, exp, sqrt, where, ...)")
    local = {"x": x, "y": y, "z": z, "pi": sp.pi, "e": sp.E, "arctan": sp.atan, "arctan2": sp.atan2,
             "abs": sp.Abs, "where": lambda c, a, b: sp.Piecewise((a, c), (b, True)),
             "minimum": sp.Min, "maximum": sp.Max, "heaviside": sp.Heaviside, "sign": sp.sign}
    try:
        with _time_budget(SYMPY_SECONDS, key):
            e = sp.sympify(text, locals=local)
    except (sp.SympifyError, SyntaxError, TypeError, AttributeError, ZeroDivisionError, OverflowError) as err:
        raise ValueError(f"{key}: cannot parse expression {expr!r}: {err}") from None
    _defined(e, key, expr)
    return e, (x, y, z)


def _lambdify(e, syms, dim: int) -> Callable[[Array], Array]:
    import sympy as sp

    f = sp.lambdify(syms, e, modules=["numpy"])

    def call(X: Array) -> Array:
        X = np.atleast_2d(X)
        cols = [X[:, a] if a < X.shape[1] else np.zeros(len(X)) for a in range(3)]
        return np.broadcast_to(np.asarray(f(*cols), dtype=np.float64), (len(X),)).copy()

    return call


def expression_function(expr: str | float, key: str, dim: int) -> Callable[[Array], Array]:
    """A numpy function of the points from a number or an expression string in x, y, z."""
    if isinstance(expr, (int, float)):
        val = float(expr)
        return lambda X: np.full(len(np.atleast_2d(X)), val)
    e, syms = _sympify(expr, key)
    with _time_budget(SYMPY_SECONDS, key):
        return _lambdify(e, syms, dim)


def expression_solution(expr: str, dim: int, mobility: Any = 1.0,
                        key: str = "[exact] solution") -> ExactSolution:
    """Exact solution from an expression; gradient and ``-div(K grad u)`` symbolically (sympy).

    ``mobility`` is a number, an expression, or a list (diagonal ``[k1, k2]`` or full ``[[..], [..]]``
    tensor of numbers/expressions).
    """
    import sympy as sp

    e, syms = _sympify(expr, key)
    if e.is_zero:
        raise ValueError(f"{key} = {expr!r}: the exact solution is zero everywhere, so the relative errors against "
                         "it are undefined; give a non-zero solution (or none)")

    def sym(v: Any, k: str):
        return sp.Float(v) if isinstance(v, (int, float)) else _sympify(v, k)[0]

    if isinstance(mobility, list):
        if all(isinstance(r, list) for r in mobility):
            Km = sp.Matrix([[sym(mobility[a][b], "[physics] permeability") for b in range(dim)] for a in range(dim)])
        else:
            Km = sp.diag(*[sym(mobility[a], "[physics] permeability") for a in range(dim)])
    else:
        Km = sym(mobility, "[physics] permeability") * sp.eye(dim)
    with _time_budget(SYMPY_SECONDS, f"{key} (with [physics] permeability)"):
        g = sp.Matrix([sp.diff(e, syms[a]) for a in range(dim)])
        q = Km * g
        src = -sum(sp.diff(q[a], syms[a]) for a in range(dim))
        for a in range(dim):
            _defined(g[a], key, expr, f"its derivative in {'xyz'[a]}")
            _defined(q[a], key, expr, f"its flux K grad u, component {'xyz'[a]}")
        _defined(src, key, expr, "its source -div(K grad u)")
        gf = [_lambdify(g[a], syms, dim) for a in range(dim)]
        qf = [_lambdify(q[a], syms, dim) for a in range(dim)]
        uf, sf = _lambdify(e, syms, dim), _lambdify(src, syms, dim)

    def grad(X: Array) -> Array:
        return np.stack([f(X) for f in gf], axis=1)

    def flux(X: Array, n: Array) -> Array:
        Q = np.stack([f(X) for f in qf], axis=1)
        return np.einsum("ij,ij->i", Q, np.atleast_2d(n)[:, :dim])

    return ExactSolution(u=uf, grad=grad, source=sf, flux=flux, description=f"u = {expr}")


def _cosh_over_sinh(a: Array, b: float) -> Array:
    """cosh(a) / sinh(b) for 0 <= a <= b without overflow."""
    return np.exp(a - b) * (1.0 + np.exp(-2.0 * a)) / (1.0 - np.exp(-2.0 * b))


def dirichlet_series(L: float = 1.0, H: float = 1.0, psi=(1.0, 0.0, 0.0, 0.0), origin=(0.0, 0.0),
                     terms: int = 2001) -> ExactSolution:
    """Series solution (4.82) of Laplace's equation with constant values on the four sides.

    ``psi = (psi_1, psi_2, psi_3, psi_4)`` on y = 0, x = L, y = H, x = 0. At boundary points the exact
    boundary values are returned (the mean of the two sides at a corner), not the slowly converging
    series.
    """
    p1, p2, p3, p4 = (float(v) for v in psi)
    ox, oy = origin
    nn = np.arange(1, terms + 1, 2, dtype=np.float64)  # odd n

    def u(X: Array) -> Array:
        X = np.atleast_2d(X)
        xs, ys = X[:, 0] - ox, X[:, 1] - oy
        out = np.zeros(len(X))
        for k0 in range(0, nn.size, 256):
            n = nn[None, k0:k0 + 256]
            a, b = n * np.pi / L, n * np.pi / H
            c = 4.0 / (n * np.pi)
            xx, yy = np.clip(xs, 0, L)[:, None], np.clip(ys, 0, H)[:, None]
            rH = n * np.pi * H / L
            rL = n * np.pi * L / H
            out += np.sum(c * np.sin(a * xx) * (p1 * _ratio(a * (H - yy), rH) + p3 * _ratio(a * yy, rH))
                          + c * np.sin(b * yy) * (p2 * _ratio(b * xx, rL) + p4 * _ratio(b * (L - xx), rL)),
                          axis=1)
        tol = 1e-12 * max(L, H)
        on = [np.abs(ys) <= tol, np.abs(xs - L) <= tol, np.abs(ys - H) <= tol, np.abs(xs) <= tol]
        vals = [p1, p2, p3, p4]
        cnt = sum(o.astype(float) for o in on)
        bsum = sum(o * v for o, v in zip(on, vals))
        bnd = cnt > 0
        out[bnd] = bsum[bnd] / cnt[bnd]
        return out

    def boundary(X: Array) -> Array:
        X = np.atleast_2d(X)
        xs, ys = X[:, 0] - ox, X[:, 1] - oy
        d = np.stack([np.abs(ys), np.abs(xs - L), np.abs(ys - H), np.abs(xs)], axis=1)
        vals = np.array([p1, p2, p3, p4])
        near = d <= d.min(axis=1, keepdims=True) + 1e-12 * max(L, H)
        return (near * vals).sum(axis=1) / near.sum(axis=1)

    return ExactSolution(u=u, dirichlet=boundary, description=f"series (4.82), psi = {psi}, L = {L}, H = {H}")


def _ratio(a: Array, b: Array) -> Array:
    """sinh(a)/sinh(b), elementwise with broadcasting, 0 <= a <= b, overflow-free."""
    return np.exp(a - b) * (1.0 - np.exp(-2.0 * a)) / (1.0 - np.exp(-2.0 * b))


def mixed_series(L: float = 1.0, H: float = 1.0, psi=(150.0, 90.0, 150.0, 200.0), origin=(0.0, 0.0),
                 terms: int = 2000) -> ExactSolution:
    """Series solution (4.83): ``u = psi_1`` on y = 0, outward fluxes psi_2 (x = L), psi_3 (y = H),
    psi_4 (x = 0). Defaults are the thesis' values (psi_1 = 150, psi_2 = 90, psi_3 = 150,
    psi_4 = 200)."""
    p1, p2, p3, p4 = (float(v) for v in psi)
    ox, oy = origin
    lam = (2.0 * np.arange(1, terms + 1) - 1.0) * np.pi / (2.0 * H)

    def u(X: Array) -> Array:
        X = np.atleast_2d(X)
        xs, ys = np.clip(X[:, 0] - ox, 0, L), np.clip(X[:, 1] - oy, 0, H)
        out = p1 + p3 * ys
        for k0 in range(0, lam.size, 256):
            lm = lam[None, k0:k0 + 256]
            xx, yy = xs[:, None], ys[:, None]
            coef = 2.0 / (H * lm * lm)
            out = out + np.sum(coef * (p2 * _cosh_over_sinh(lm * xx, lm * L)
                                       + p4 * _cosh_over_sinh(lm * (L - xx), lm * L)) * np.sin(lm * yy), axis=1)
        return out

    def flux(X: Array, n: Array) -> Array:
        # outward normal derivative from the face data: grad u = (psi_2 | -psi_4, psi_3) on the faces
        X = np.atleast_2d(X)
        n = np.atleast_2d(n)
        xs, ys = X[:, 0] - ox, X[:, 1] - oy
        tol = 1e-9 * max(L, H)
        gx = np.where(np.abs(xs - L) <= tol, p2, np.where(np.abs(xs) <= tol, -p4, 0.0))
        gy = np.where(np.abs(ys - H) <= tol, p3, 0.0)
        return n[:, 0] * gx + n[:, 1] * gy

    return ExactSolution(u=u, flux=flux, source=lambda X: np.zeros(len(np.atleast_2d(X))),
                         dirichlet=lambda X: np.full(len(np.atleast_2d(X)), p1),
                         description=f"series (4.83), psi = {psi}, L = {L}, H = {H}")


#: named series solutions usable as ``[exact] solution = "series-4.82"``
SERIES = {"series-4.82": dirichlet_series, "series-4.83": mixed_series}

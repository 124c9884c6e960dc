"""Base class of the Python preconditioners and the application context attached to a PC.

Following Firedrake's and fenicsx-pctools' ``PCBase``: :meth:`PCBase.setUp` calls
:meth:`PCBase.initialize` the first time and :meth:`PCBase.update` after that; inner PCs and KSPs
live under derived options prefixes; :meth:`PCBase.destroy` works even if ``initialize`` never ran.

Data reach a PC created from the options database (``-pc_type python -pc_python_type
meshless_plugin.pc.MultiscalePC``) through :func:`set_appctx` / :func:`set_coordinates`. They are
attached to the PETSc PC object itself (``PetscObjectCompose`` of a container holding a Python dict,
petsc4py's ``pc.setAttr``), so they may be called before or after ``KSPSetFromOptions``, every
petsc4py wrapper of the same PC (e.g. ``ksp.getPC()`` called twice) sees them, and they are freed
with the PC: a new PC never sees another PC's data, even when PETSc gives it the address of a
destroyed one.
"""

from __future__ import annotations

import contextlib
import logging
import re
import time
from collections.abc import Iterator
from typing import Any

import numpy as np
import numpy.typing as npt
from mpi4py import MPI
from petsc4py import PETSc

from .._parallel import raise_collectively

logger = logging.getLogger(__name__)

__all__ = [
    "APPCTX_ATTR",
    "PCBase",
    "coordinates_from_function_space",
    "get_appctx",
    "get_coordinates",
    "options_prefix",
    "python_pc_error",
    "python_pc_errors",
    "set_appctx",
    "set_coordinates",
]

#: name under which the application data are composed with the PETSc PC object
APPCTX_ATTR = "meshless_plugin_appctx"


def _attached(pc: PETSc.PC) -> dict[str, Any]:
    data = pc.getAttr(APPCTX_ATTR)
    return data if isinstance(data, dict) else {}


def set_appctx(pc: PETSc.PC, **data: Any) -> None:
    """Attach data (``Z=``, ``coordinates=``, ``labels=``, ``coefficient=``, ...) to ``pc``.

    The data live on the PETSc object (``pc.setAttr``) and are freed when it is destroyed; a later
    call adds to (or replaces keys of) what was attached before. The Python PC looks them up at
    set-up; keyword arguments given to its constructor take precedence.

    Examples
    --------
    >>> pc = PETSc.PC().create(PETSc.COMM_SELF)
    >>> set_appctx(pc, labels=np.array([0, 1]))
    >>> get_appctx(pc, "labels").tolist(), get_appctx(pc, "coordinates")
    ([0, 1], None)
    >>> _ = pc.destroy()
    """
    pc.setAttr(APPCTX_ATTR, {**_attached(pc), **data})


def get_appctx(pc: PETSc.PC, key: str, default: Any = None) -> Any:
    """Data attached to ``pc`` by :func:`set_appctx` (or ``default``)."""
    return _attached(pc).get(key, default)


def set_coordinates(pc: PETSc.PC, X: npt.ArrayLike) -> None:
    """Attach the coordinates of the owned fine points (rows of the operator), an ``(nloc, dim)`` array.

    For a PC made from options (``-pc_type python``); equivalent to ``set_appctx(pc, coordinates=X)``.
    Other PC types (hypre, GAMG, ...) ignore it, so a script may call it whatever PC it selects.
    PETSc's own ``pc.setCoordinates`` is not called: it is a no-op until the PC type is set and
    changes what GAMG builds, whereas this may be called before ``KSPSetFromOptions``.
    """
    X = np.ascontiguousarray(np.atleast_2d(np.asarray(X, dtype=np.float64)))
    set_appctx(pc, coordinates=X)


def get_coordinates(pc: PETSc.PC) -> npt.NDArray[np.float64] | None:
    """Coordinates attached with :func:`set_coordinates` (``None`` if none)."""
    return get_appctx(pc, "coordinates")


def coordinates_from_function_space(V: Any) -> npt.NDArray[np.float64]:
    """Coordinates of the owned degrees of freedom of a scalar dolfinx P1 (or DG0 cell-centre) space.

    Returns an ``(nloc, gdim)`` array in the order of the owned rows of matrices assembled on ``V``.
    """
    nloc = V.dofmap.index_map.size_local * V.dofmap.index_map_bs
    gdim = V.mesh.geometry.dim
    return np.ascontiguousarray(V.tabulate_dof_coordinates()[:nloc, :gdim])


def python_pc_error(exc: BaseException) -> BaseException:
    """The Python exception behind a ``PETSc.Error`` raised through a Python PC (or ``exc`` itself).

    petsc4py (3.22) turns an exception raised inside a Python PC's ``setUp``/``apply`` into PETSc's
    error code -1 and chains the original as ``__cause__`` of the ``PETSc.Error`` seen by the caller
    (one link per nested PETSc call); this follows the chain to the first exception that is not a
    ``PETSc.Error``.
    """
    seen = set()
    e: BaseException | None = exc
    while isinstance(e, PETSc.Error) and id(e) not in seen:
        seen.add(id(e))
        e = e.__cause__ or e.__context__
    return e if e is not None else exc


@contextlib.contextmanager
def python_pc_errors() -> Iterator[None]:
    """Re-raise, as itself, a Python exception raised inside a Python PC during the block.

    ``with python_pc_errors(): ksp.solve(b, x)`` raises e.g. the ``ValueError`` "MultiscalePC needs
    the fine-point coordinates ..." instead of ``PETSc.Error: error code -1``; PETSc's call stack is
    kept as a note of the exception. A PETSc error without a Python cause is re-raised unchanged.
    Errors raised with :func:`~meshless_plugin._parallel.raise_collectively` (every check of our
    PCs) are raised on every rank, so the block fails collectively.

    Examples
    --------
    >>> class Fails:
    ...     def setUp(self, pc):
    ...         raise RuntimeError("own message")
    >>> A = PETSc.Mat().createAIJ([1, 1], comm=PETSc.COMM_SELF)
    >>> A.setUp().assemble()
    >>> pc = PETSc.PC().create(PETSc.COMM_SELF)
    >>> pc.setOperators(A); pc.setType("python"); pc.setPythonContext(Fails())
    >>> try:
    ...     with python_pc_errors():
    ...         pc.setUp()
    ... except RuntimeError as e:
    ...     print(e)
    own message
    >>> _ = pc.destroy(), A.destroy()
    """
    try:
        yield
    except PETSc.Error as exc:
        cause = python_pc_error(exc)
        if cause is exc:
            raise
        stack = str(exc).strip().splitlines()
        cause.add_note("raised inside a Python PC; PETSc's stack: " + " <- ".join(
            re.sub(r"^\[\d+\]\s*", "", line.split(" at ")[0]).strip() for line in stack[1:]))
        raise cause.with_traceback(cause.__traceback__) from None


def options_prefix(pc: PETSc.PC, suffix: str) -> str:
    """``pc``'s options prefix followed by ``suffix``."""
    return (pc.getOptionsPrefix() or "") + suffix


class PCBase:
    """Base of the Python preconditioners of :mod:`meshless_plugin.pc`.

    Subclasses implement :meth:`initialize` (first set-up), :meth:`update` (operator values changed)
    and :meth:`apply`; they list the PETSc objects they own in ``_owned`` so that :meth:`destroy`
    can free them. Keyword arguments of the constructor are application data; the rest comes from
    :func:`set_appctx`.
    """

    _prefix = ""
    _owned: tuple[str, ...] = ()
    needs_python_pmat = False
    #: the options of the PC, relative to its prefix: ``(name, default, description)``; listed by
    #: ``-help`` (see :meth:`setFromOptions`) and checked against the code by tests/pc/test_defaults.py
    OPTIONS: tuple[tuple[str, Any, str], ...] = ()

    def __init__(self, **appctx: Any) -> None:
        self.appctx: dict[str, Any] = dict(appctx)
        self.initialized = False
        self.setup_count = 0
        self.setup_time = 0.0
        self._pattern_state: tuple[Any, int] | None = None

    # -- data ---------------------------------------------------------------
    def get(self, pc: PETSc.PC, key: str, default: Any = None) -> Any:
        """Constructor data, then :func:`set_appctx` data, then ``default``."""
        if key in self.appctx and self.appctx[key] is not None:
            return self.appctx[key]
        return get_appctx(pc, key, default)

    def prefix(self, pc: PETSc.PC) -> str:
        return options_prefix(pc, self._prefix)

    def options(self, pc: PETSc.PC) -> PETSc.Options:
        return PETSc.Options(self.prefix(pc))

    @classmethod
    def option_help(cls, prefix: str = "", options: PETSc.Options | None = None) -> list[str]:
        """The ``-help`` lines of the options of this PC under ``prefix`` (with the PC's own prefix),
        in PETSc's format ``-name <now value : formerly default>: description``."""
        opts = options if options is not None else PETSc.Options()
        lines = [f"{cls.__name__} options ({prefix}{cls._prefix}*, meshless_plugin.pc):"]
        for name, default, text in cls.OPTIONS:
            full = f"{prefix}{cls._prefix}{name}"
            now = opts.getString(full, None) if opts.hasName(full) else default
            lines.append(f"  -{full} <now {now} : formerly {default}>: {text}")
        return lines

    # -- PETSc entry points ------------------------------------------------
    def setFromOptions(self, pc: PETSc.PC) -> None:
        """Called by ``PCSetFromOptions``: with ``-help`` print the options of this PC and their defaults."""
        opts = PETSc.Options()
        if opts.hasName("help"):
            PETSc.Sys.Print("\n".join(self.option_help(pc.getOptionsPrefix() or "", opts)), comm=pc.comm)

    def setUp(self, pc: PETSc.PC) -> None:
        t0 = time.perf_counter()
        self._setUp(pc)
        self.setup_time = pc.comm.tompi4py().allreduce(time.perf_counter() - t0, op=MPI.MAX)

    def levels(self) -> list[tuple[int, int]]:
        """``(rows, nonzeros)`` of the operator of every level, finest first (empty before set-up)."""
        return []

    def summary(self) -> str:
        """Levels, coarse size, operator complexity (sum of the levels' nonzeros over the fine ones) and
        the last set-up time: the line ``-pc_view`` prints for every PC of :mod:`meshless_plugin.pc`."""
        lv = self.levels()
        if not lv:
            return "not set up"
        cx = sum(nz for _, nz in lv) / max(lv[0][1], 1)
        sizes = " -> ".join(str(n) for n, _ in lv)
        return (f"levels {len(lv)} ({sizes}), coarse size {lv[-1][0]}, operator complexity {cx:.3f}, "
                f"set-up {self.setup_time:.3g} s")

    def _setUp(self, pc: PETSc.PC) -> None:
        A, P_mat = pc.getOperators()
        if self.needs_python_pmat and P_mat.getType() != "python":
            raise ValueError(f"{type(self).__name__} needs a Python-type preconditioning matrix")
        pattern = (P_mat.getSize(), int(P_mat.getInfo(PETSc.Mat.InfoType.GLOBAL_SUM)["nz_used"]))
        if not self.initialized or pattern != self._pattern_state:
            if self.initialized:
                logger.info("%s: operator pattern changed, rebuilding", type(self).__name__)
                self._destroy_owned()
            self.initialize(pc)
            self.initialized = True
        else:
            self.update(pc)
        self._pattern_state = pattern
        self.setup_count += 1

    def initialize(self, pc: PETSc.PC) -> None:  # pragma: no cover - abstract
        raise NotImplementedError

    def update(self, pc: PETSc.PC) -> None:  # pragma: no cover - abstract
        raise NotImplementedError

    def apply(self, pc: PETSc.PC, x: PETSc.Vec, y: PETSc.Vec) -> None:  # pragma: no cover
        raise NotImplementedError

    def applyTranspose(self, pc: PETSc.PC, x: PETSc.Vec, y: PETSc.Vec) -> None:
        raise NotImplementedError(f"{type(self).__name__} has no transpose application")

    def view(self, pc: PETSc.PC, viewer: PETSc.Viewer | None = None) -> None:
        if viewer is None:
            return
        viewer.printfASCII(f"{type(self).__name__}: {self.describe()}\n")
        viewer.printfASCII(f"  {self.summary()}\n")

    def describe(self) -> str:
        return "not set up" if not self.initialized else ""

    def _destroy_owned(self) -> None:
        for name in self._owned:
            obj = getattr(self, name, None)
            if obj is None:
                continue
            if isinstance(obj, dict):
                obj = list(obj.values())
            if isinstance(obj, (list, tuple)):
                for o in obj:
                    if o is not None:
                        o.destroy()
            else:
                obj.destroy()
            setattr(self, name, None)

    def destroy(self, pc: PETSc.PC) -> None:
        # the data attached with set_appctx belong to the PETSc PC and go with it
        self._destroy_owned()
        self.initialized = False

    # -- helpers -------------------------------------------------------------
    def _require_coordinates(self, pc: PETSc.PC) -> npt.NDArray[np.float64]:
        X = self.get(pc, "coordinates")
        A, _ = pc.getOperators()
        nloc = A.getLocalSize()[0]
        msg = None
        if X is None:
            msg = (
                f"{type(self).__name__} needs the fine-point coordinates: pass "
                f"{type(self).__name__}(coordinates=X) or call "
                f"meshless_plugin.pc.set_coordinates(pc, X) (options prefix '{self.prefix(pc)}')."
            )
        else:
            X = np.atleast_2d(np.asarray(X, dtype=np.float64))
            if X.shape[0] != nloc:
                msg = f"coordinates have {X.shape[0]} rows but the operator has {nloc} owned rows"
        raise_collectively(pc.comm.tompi4py(), msg)
        return X

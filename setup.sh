#!/usr/bin/env bash
# Set up meshless_plugin on a fresh machine and optionally run something with it.
#
#   ./setup.sh            set up only: Debian 13 FEniCSx stack + .venv with the project installed
#   ./setup.sh test       set up, then lint (ruff), build the docs (warnings are errors), run the package's
#                         doctests and the whole test suite: serial, then under mpirun -n 2 and -n 3
#   ./setup.sh run        set up, then run the main job (the side-by-side comparison on the embedded default)
#   ./setup.sh -- CMD...  set up, then run CMD inside the environment (e.g. ./setup.sh -- python -m meshless_plugin run S.toml)
#
# The stack comes from Debian 13's packages (python3-dolfinx-real 0.9, PETSc 3.22, Open MPI 5) and belongs to
# /usr/bin/python3; the project lives in .venv made with --system-site-packages. On a Debian 12 host (dolfinx 0.5)
# everything runs inside a Debian 13 root made by ../shared/tools/debian13-root (or $DEBIAN13_ROOT_TOOL).
# Idempotent: a second call only checks and reuses what is there.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
cd "$here"

major="$(cut -d. -f1 /etc/debian_version 2>/dev/null || echo 0)"
if ! [ "$major" -ge 13 ] 2>/dev/null; then
  tool="${DEBIAN13_ROOT_TOOL:-$here/../shared/tools/debian13-root}"
  if [ -x "$tool" ]; then
    echo "setup.sh: Debian ${major} host; running inside a Debian 13 root ($tool)" >&2
    # A bind mount left in the root by an earlier run of a folder that was since deleted and made
    # again at the same path is stale (the tool only mounts where nothing is mounted): drop it.
    root="${DEBIAN13_ROOT:-${XDG_CACHE_HOME:-$HOME/.cache}/debian13-root}"
    if mountpoint -q "$root$here" 2>/dev/null && [ ! -e "$root$here/setup.sh" ]; then
      umount -l "$root$here" 2>/dev/null || true
    fi
    shared="$(dirname "$here")/shared"
    if [ -d "$shared" ] && mountpoint -q "$root$shared" 2>/dev/null && [ ! -e "$root$shared/tools" ]; then
      umount -l "$root$shared" 2>/dev/null || true
    fi
    # Two host-side quirks of the tool on a machine that never ran it (it runs under `set -o pipefail`):
    # (1) its clean-up of inherited mounts greps /proc/self/mountinfo for mounts below the root and
    #     fails when there is none, so keep one small tmpfs below the root in the host namespace;
    # (2) its mirror look-up reads /etc/apt/sources.list, which deb822-only hosts lack, so pass the
    #     mirror found in the deb822 sources (or Debian's own) unless DEBIAN13_MIRROR is set.
    if [ "$(id -u)" -eq 0 ]; then
      mkdir -p "$root/.mnt-anchor"
      mountpoint -q "$root/.mnt-anchor" || mount -t tmpfs -o size=64k anchor "$root/.mnt-anchor" 2>/dev/null || true
    fi
    if [ -z "${DEBIAN13_MIRROR:-}" ]; then
      m="$(sed -n 's/^URIs:[[:space:]]*\([^[:space:]]*\/debian\)\/*$/\1/p' /etc/apt/sources.list.d/*.sources 2>/dev/null | head -n 1 || true)"
      [ -n "$m" ] || m="$(sed -n 's/^deb[[:space:]]\+\(\[[^]]*\][[:space:]]\+\)\?\([^[:space:]]*\/debian\)\/*[[:space:]].*/\2/p' /etc/apt/sources.list 2>/dev/null | head -n 1 || true)"
      export DEBIAN13_MIRROR="${m:-http://deb.debian.org/debian}"
    fi
    exec "$tool" -- bash "$here/setup.sh" "$@"
  fi
  echo "setup.sh: this host is Debian ${major}; dolfinx >= 0.9 needs Debian 13 (trixie) or conda-forge" >&2
  echo "          (see environment.yml), or set DEBIAN13_ROOT_TOOL to a debian13-root script." >&2
  exit 1
fi

PKGS="python3-dolfinx-real python3-petsc4py-real python3-mpi4py python3-gmsh python3-meshio python3-pyvista \
python3-numba python3-scipy python3-pytest python3-matplotlib python3-tqdm python3-hypothesis python3-sympy \
python3-venv python3-pip python3-setuptools python3-psutil openmpi-bin xvfb \
python3-sphinx python3-myst-parser python3-numpydoc"
missing=""
for p in $PKGS; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing="$missing $p"
done
if [ -n "$missing" ]; then
  echo "setup.sh: installing Debian packages:$missing" >&2
  SUDO=""; [ "$(id -u)" -eq 0 ] || SUDO="sudo"
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends $missing >/dev/null
fi

/usr/bin/python3 - <<'PY'
import sys
import dolfinx
v = tuple(int(p) for p in dolfinx.__version__.split(".")[:2])
if v < (0, 9):
    sys.exit(f"setup.sh: dolfinx {dolfinx.__version__} found, meshless_plugin needs dolfinx >= 0.9")
PY

if [ ! -x .venv/bin/python ] || ! .venv/bin/python -c "import dolfinx" 2>/dev/null; then
  rm -rf .venv
  /usr/bin/python3 -m venv --system-site-packages .venv
fi
stamp=".venv/.meshless_plugin-installed"
if [ ! -f "$stamp" ] || [ pyproject.toml -nt "$stamp" ]; then
  .venv/bin/python -m pip install -q --no-build-isolation --no-deps -e . >/dev/null
  touch "$stamp"
fi
# Optional: METIS graph partitions (meshless_plugin.pc.partition_graph) through pymetis from PyPI.
if ! .venv/bin/python -c "import pymetis" 2>/dev/null; then
  .venv/bin/python -m pip install -q --retries 1 --timeout 10 pymetis >/dev/null 2>&1 \
    || echo "setup.sh: warning: could not install pymetis (no network?); METIS partitions (-*_partition metis) are unavailable" >&2
fi
export PATH="$here/.venv/bin:$PATH"
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1 OMPI_MCA_btl="self,sm" OMPI_MCA_rmaps_base_oversubscribe=1
export PRTE_MCA_rmaps_default_mapping_policy=":oversubscribe"
export PYVISTA_OFF_SCREEN=true MPLBACKEND=Agg
export OMP_NUM_THREADS="${OMP_NUM_THREADS:-1}"

mpirun_() { mpirun --oversubscribe --mca btl self,sm -n "$@"; }

case "${1:-}" in
  "") echo "setup.sh: ready; activate with: source .venv/bin/activate" ;;
  test)
    shift
    python -m pytest -q -p no:cacheprovider --color=no tests "$@"
    mpirun_ 2 python -m pytest -q -p no:cacheprovider --color=no -x tests -m "not serial_only" "$@"
    mpirun_ 3 python -m pytest -q -p no:cacheprovider --color=no -x tests -m "mpi3" "$@"
    # Then what people rely on besides the tests: the linter (ruff, the version pinned in pyproject.toml's
    # "lint" extra, from PyPI into .venv), the docs (Sphinx, warnings are errors) and the package's doctests.
    lint_req="$(python -c 'import tomllib; print(*tomllib.load(open("pyproject.toml", "rb"))["project"]["optional-dependencies"]["lint"])')"
    if [ "$(ruff --version 2>/dev/null | sed 's/^ruff /ruff==/')" != "$lint_req" ]; then
      python -m pip install -q --retries 2 --timeout 20 "$lint_req" >/dev/null \
        || { echo "setup.sh: could not install $lint_req from PyPI (needed by ./setup.sh test)" >&2; exit 1; }
    fi
    ruff check meshless_plugin tests comparisons demos docs
    python -m sphinx -E -W --keep-going -q -b html docs docs/_build/html
    python -m pytest -q -p no:cacheprovider --color=no --doctest-modules meshless_plugin
    ;;
  run)
    shift
    python -m meshless_plugin compare "$@"
    ;;
  --)
    shift
    "$@"
    ;;
  *) echo "usage: ./setup.sh [test | run | -- CMD ...]" >&2; exit 2 ;;
esac

"""The FEM stack is importable from the venv and PETSc/numpy use an optimised BLAS (environment.md:
Debian's reference BLAS made MUMPS 13× slower)."""
import re

import pytest

pytestmark = pytest.mark.fem

REFERENCE_BLAS_DIRS = ("/usr/lib/x86_64-linux-gnu/blas/", "/usr/lib/x86_64-linux-gnu/lapack/",
                       "/usr/lib/aarch64-linux-gnu/blas/", "/usr/lib/aarch64-linux-gnu/lapack/")


def test_fem_stack_imports():
    import dolfinx
    import gmsh
    import h5py
    import petsc4py
    from petsc4py import PETSc

    assert dolfinx.__version__.split(".")[:2] in (["0", "5"], ["0", "9"]) or dolfinx.__version__ >= "0.5"
    assert gmsh.__version__
    assert PETSc.Sys.getVersion() >= (3, 18)
    assert petsc4py.__version__
    assert "dist-packages" in h5py.__file__, "h5py must be Debian's (PyPI's wheel breaks with dolfinx)"


def _mapped_libraries():
    with open("/proc/self/maps") as fh:
        return {line.split()[-1] for line in fh if "/" in line.split()[-1]}


def test_blas_is_not_the_reference_blas():
    import numpy  # noqa: F401
    from petsc4py import PETSc  # noqa: F401  (loads PETSc, MUMPS and their BLAS/LAPACK)

    libs = _mapped_libraries()
    blas = sorted(p for p in libs if re.search(r"lib(open)?blas|liblapack", p))
    assert blas, "no BLAS/LAPACK library mapped after importing petsc4py.PETSc"
    reference = [p for p in blas if p.startswith(REFERENCE_BLAS_DIRS)]
    assert not reference, f"PETSc resolves the reference BLAS/LAPACK {reference}; install libopenblas0-pthread"
    assert any("openblas" in p for p in blas), f"no OpenBLAS among {blas}"

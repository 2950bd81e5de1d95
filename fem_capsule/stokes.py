"""Taylor–Hood (P2/P1) Stokes flow in the meshed box, viscosity μ = 1 (nondimensional).

    −∇·σ = 0,  ∇·u = 0,  σ = −p I + 2 ε(u),  ε(u) = ½(∇u + ∇uᵀ)         in the fluid
    weak form: a((u, p), (v, q)) = ∫ 2 ε(u):ε(v) − p ∇·v − q ∇·u dx = ∫_Γ Δf·v dS

Dirichlet data on the walls (and on the capsule for the rigid "hole" variant). In the "interface"
variant the pressure is continuous P1 separately in the outside and the inside fluid (two P1
fields, each used only on its own side, the unused degrees of freedom set to zero), so that the
pressure jump Δf·n across the membrane is represented exactly while u stays continuous. One
pressure degree of freedom (a box corner) is pinned to 0: only pressure differences matter.

One matrix assembly and one factorisation (MUMPS LDLᵀ/LU) serve any number of right-hand sides;
the iterative option is MINRES (or GMRES) with the block-diagonal preconditioner
diag(BoomerAMG on 2ε:ε, Jacobi on the pressure mass matrix).
"""
from dataclasses import dataclass
import resource
import time

import numpy as np
import ufl
from mpi4py import MPI
from petsc4py import PETSc

import dolfinx
import dolfinx.fem
import dolfinx.fem.petsc
from dolfinx.fem import dirichletbc, form, locate_dofs_geometrical, locate_dofs_topological

from .compat import function_space, lagrange_element, mixed_element, petsc_vector
from .mesh import INSIDE, MEMBRANE, OUTSIDE, WALLS

SOLVERS = ("mumps", "minres", "gmres")
# block preconditioner of the iterative solvers: BoomerAMG (3-D settings) on the velocity block,
# Jacobi on the pressure mass matrix
ITERATIVE_OPTIONS = {
    "fieldsplit_u_ksp_type": "preonly", "fieldsplit_u_pc_type": "hypre",
    "fieldsplit_u_pc_hypre_type": "boomeramg",
    "fieldsplit_u_pc_hypre_boomeramg_coarsen_type": "HMIS",
    "fieldsplit_u_pc_hypre_boomeramg_interp_type": "ext+i",
    "fieldsplit_u_pc_hypre_boomeramg_P_max": 4,
    "fieldsplit_u_pc_hypre_boomeramg_agg_nl": 1,
    "fieldsplit_u_pc_hypre_boomeramg_strong_threshold": 0.5,
    "fieldsplit_p_ksp_type": "preonly", "fieldsplit_p_pc_type": "jacobi",
}
FACTORIZATIONS = ("ldlt", "lu")


@dataclass(frozen=True)
class SolverParams:
    """Linear solver of the Taylor–Hood system.

    solver        : "mumps" (direct, default), "minres" or "gmres" (block preconditioner)
    factorization : "ldlt" (symmetric indefinite, half the memory) or "lu", for "mumps"
    rtol, max_it  : relative residual tolerance and iteration cap of the iterative solvers
    """
    solver: str = "mumps"
    factorization: str = "ldlt"
    rtol: float = 1e-10
    max_it: int = 5000

    def __post_init__(self):
        if self.solver not in SOLVERS:
            raise ValueError(f"fem.solver must be one of {SOLVERS}, got {self.solver!r}")
        if self.factorization not in FACTORIZATIONS:
            raise ValueError(f"fem.factorization must be one of {FACTORIZATIONS}, got {self.factorization!r}")
        if not (1e-14 <= self.rtol <= 1e-2):
            raise ValueError(f"fem.rtol must be in [1e-14, 1e-2], got {self.rtol!r}")
        if not (isinstance(self.max_it, (int, np.integer)) and 1 <= self.max_it <= 100000):
            raise ValueError(f"fem.max_it must be an integer in [1, 100000], got {self.max_it!r}")


def peak_memory_gb(comm=MPI.COMM_WORLD) -> float:
    """Peak resident memory (GB) of this process, summed over the ranks of `comm`.

    resource.getrusage's ru_maxrss, except that on Linux the high-water mark of the process's
    own address space (VmHWM in /proc/self/status) is preferred: ru_maxrss also keeps the peak
    of whatever the process was before execve (e.g. a large parent that forked it).
    """
    kb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    try:
        with open("/proc/self/status") as fh:
            kb = next(int(line.split()[1]) for line in fh if line.startswith("VmHWM:"))
    except (OSError, StopIteration, ValueError):
        pass
    return comm.allreduce(kb, op=MPI.SUM) / 1024.0 ** 2


def epsilon(u):
    """Rate of strain ε(u) = ½(∇u + ∇uᵀ)."""
    return ufl.sym(ufl.grad(u))


class StokesBox:
    """Taylor–Hood Stokes problem on a BoxMesh with one factorisation for many solves.

    box    : BoxMesh ("hole" or "interface" variant)
    solver : SolverParams
    Solutions are dolfinx Functions on the mixed space W = [P2³, P1] ("hole") or
    [P2³, P1_out, P1_in] ("interface"); lengths in c, μ = 1.
    """

    def __init__(self, box, solver: SolverParams = SolverParams(), log=print):
        self.box, self.params, self.log = box, solver, log
        self.mesh = mesh = box.mesh
        self.comm = mesh.comm
        t0 = time.perf_counter()
        P2 = lagrange_element(mesh, 2, (3,))
        P1 = lagrange_element(mesh, 1)
        self.n_pressures = 1 if box.variant == "hole" else 2
        self.W = function_space(mesh, mixed_element([P2] + [P1] * self.n_pressures))
        self.V, _ = self.W.sub(0).collapse()
        trial, test = ufl.TrialFunctions(self.W), ufl.TestFunctions(self.W)
        u, v = trial[0], test[0]
        self.dx = ufl.Measure("dx", domain=mesh, subdomain_data=box.cell_tags)
        self.dS = ufl.Measure("dS", domain=mesh, subdomain_data=box.facet_tags)
        # a = ∫ 2ε(u):ε(v) − p ∇·v − q ∇·u, each pressure on its own fluid
        a = 2.0 * ufl.inner(epsilon(u), epsilon(v)) * self.dx
        mass = 0
        fluids = [OUTSIDE] if self.n_pressures == 1 else [OUTSIDE, INSIDE]
        for k, marker in enumerate(fluids):
            p, q = trial[1 + k], test[1 + k]
            dxk = self.dx if self.n_pressures == 1 else self.dx(marker)
            a += -(p * ufl.div(v) + q * ufl.div(u)) * dxk
            mass += p * q * dxk
        self.a = form(a)
        self._a_prec = 2.0 * ufl.inner(epsilon(u), epsilon(v)) * self.dx + mass
        self._test_velocity = v
        self.L_zero = form(ufl.inner(dolfinx.fem.Constant(mesh, np.zeros(3, dtype=PETSc.ScalarType)), v) * self.dx)

        # Dirichlet conditions: walls, capsule (hole variant), pinned and unused pressures
        tdim, fdim = 3, 2
        mesh.topology.create_connectivity(fdim, tdim)
        ft = box.facet_tags
        self.wall_dofs = locate_dofs_topological((self.W.sub(0), self.V), fdim, ft.find(WALLS))
        self.membrane_dofs = locate_dofs_topological((self.W.sub(0), self.V), fdim, ft.find(MEMBRANE))
        self.g_wall = dolfinx.fem.Function(self.V)
        self.g_body = dolfinx.fem.Function(self.V)
        self.bcs = [dirichletbc(self.g_wall, self.wall_dofs, self.W.sub(0))]
        if box.variant == "hole":
            self.bcs.append(dirichletbc(self.g_body, self.membrane_dofs, self.W.sub(0)))
        self.bcs += self._pressure_bcs()
        self.dof_coordinates = self.V.tabulate_dof_coordinates()
        self.n_dofs = self.W.dofmap.index_map.size_global * self.W.dofmap.index_map_bs

        # assemble once, factorise once
        self.A = dolfinx.fem.petsc.assemble_matrix(self.a, bcs=self.bcs)
        self.A.assemble()
        self.b = dolfinx.fem.petsc.create_vector(self.L_zero)
        t1 = time.perf_counter()
        self.ksp = self._make_ksp()
        self.ksp.setUp()                                 # MUMPS: the factorisation

        self.setup_seconds = time.perf_counter() - t0
        self.factor_seconds = time.perf_counter() - t1
        mem = peak_memory_gb(self.comm)                  # collective: outside the rank-0 branch
        if log is not None and self.comm.rank == 0:
            log(f"stokes: {self.n_dofs} DOFs (Taylor–Hood P2/P1, {self.n_pressures} pressure field(s)), "
                f"solver {solver.solver}{'/' + solver.factorization if solver.solver == 'mumps' else ''}: "
                f"set-up {self.setup_seconds:.1f} s (factorisation/preconditioner {self.factor_seconds:.1f} s), "
                f"peak memory {mem:.2f} GB")

    # -- boundary conditions -------------------------------------------------------------------
    def _pressure_bcs(self):
        """Pin p = 0 at the box corner (L, L, L); in the interface variant also set each pressure
        field to 0 where it is unused (vertices strictly inside the other fluid)."""
        L = self.box.params.L
        fdim = 2
        bcs = []
        Q, _ = self.W.sub(1).collapse()
        corner = locate_dofs_geometrical(
            (self.W.sub(1), Q), lambda x: np.isclose(x[0], L) & np.isclose(x[1], L) & np.isclose(x[2], L))
        bcs.append(dirichletbc(dolfinx.fem.Function(Q), corner, self.W.sub(1)))
        if self.n_pressures == 2:
            ct, ft = self.box.cell_tags, self.box.facet_tags
            self.mesh.topology.create_connectivity(3, 3)     # dofs located by cells (dolfinx 0.9 needs it)
            on_membrane_facets = ft.find(MEMBRANE)
            for k, other in ((1, INSIDE), (2, OUTSIDE)):
                Qk, _ = self.W.sub(k).collapse()
                in_other = locate_dofs_topological((self.W.sub(k), Qk), 3, ct.find(other))
                on_gamma = locate_dofs_topological((self.W.sub(k), Qk), fdim, on_membrane_facets)
                unused = self._consistent(Qk, in_other[1], on_gamma[1])
                keep = np.isin(in_other[1], unused)
                dofs = [np.ascontiguousarray(in_other[0][keep]), np.ascontiguousarray(in_other[1][keep])]
                bcs.append(dirichletbc(dolfinx.fem.Function(Qk), dofs, self.W.sub(k)))
        return bcs

    @staticmethod
    def _consistent(Q, candidates, excluded):
        """Dofs of Q in `candidates` but not in `excluded`, made consistent between MPI ranks
        (a dof is excluded if any rank excludes it, and taken if any rank takes it)."""
        take = dolfinx.fem.Function(Q)
        drop = dolfinx.fem.Function(Q)
        take.x.array[candidates] = 1.0
        drop.x.array[excluded] = 1.0
        for f in (take, drop):
            vec = petsc_vector(f)
            vec.ghostUpdate(addv=PETSc.InsertMode.ADD, mode=PETSc.ScatterMode.REVERSE)
            vec.ghostUpdate(addv=PETSc.InsertMode.INSERT, mode=PETSc.ScatterMode.FORWARD)
        return np.flatnonzero((take.x.array > 0.5) & (drop.x.array < 0.5)).astype(np.int32)

    def set_velocity(self, g, dofs, values):
        """Set the Function g ∈ P2³ at the dofs [W dofs, V dofs] from values(points (N, 3)) → (N, 3).

        The V dofs are unrolled (node·3 + component), as locate_dofs_topological returns them for a
        pair of spaces; every other dof of g is set to zero."""
        vdofs = np.asarray(dofs[1])
        nodes, comps = vdofs // 3, vdofs % 3
        g.x.array[:] = 0.0
        if len(vdofs):
            uniq, inv = np.unique(nodes, return_inverse=True)
            vals = np.asarray(values(self.dof_coordinates[uniq]), dtype=float).reshape(len(uniq), 3)
            g.x.array[vdofs] = vals[inv, comps]
        g.x.scatter_forward()

    # -- solvers -------------------------------------------------------------------------------
    def _make_ksp(self):
        p = self.params
        ksp = PETSc.KSP().create(self.comm)
        ksp.setOperators(self.A)
        pc = ksp.getPC()
        if p.solver == "mumps":
            ksp.setType("preonly")
            if p.factorization == "ldlt":
                self.A.setOption(PETSc.Mat.Option.SYMMETRIC, True)
                pc.setType("cholesky")
            else:
                pc.setType("lu")
            pc.setFactorSolverType("mumps")
            pc.setFactorSetUpSolverType()
            F = pc.getFactorMatrix()
            F.setMumpsIcntl(14, 80)          # workspace relaxation (%)
            F.setMumpsIcntl(7, 5)            # METIS ordering
            return ksp
        # block-diagonal preconditioner diag(2ε:ε, pressure mass), options under a private prefix
        P = dolfinx.fem.petsc.assemble_matrix(form(self._a_prec), bcs=self.bcs)
        P.assemble()
        self.P = P
        ksp.setOperators(self.A, P)
        ksp.setType(p.solver)
        ksp.setTolerances(rtol=p.rtol, max_it=p.max_it)
        prefix = f"fem_stokes_{id(self)}_"
        ksp.setOptionsPrefix(prefix)
        pc.setType("fieldsplit")
        pc.setFieldSplitType(PETSc.PC.CompositeType.ADDITIVE)
        pc.setFieldSplitIS(("u", self._index_set([0])), ("p", self._index_set(range(1, 1 + self.n_pressures))))
        opts = PETSc.Options()
        options = dict(ITERATIVE_OPTIONS, ksp_gmres_restart=200) if p.solver == "gmres" else ITERATIVE_OPTIONS
        for key, value in options.items():
            opts[prefix + key] = value
        ksp.setFromOptions()
        ksp.setUp()
        for key in options:
            opts.delValue(prefix + key)
        return ksp

    def _index_set(self, subs):
        """Global indices (PETSc IS) of the owned dofs of the given sub-spaces of W."""
        imap = self.W.dofmap.index_map
        bs = self.W.dofmap.index_map_bs
        n_owned = imap.size_local * bs
        idx = np.concatenate([np.asarray(self.W.sub(k).collapse()[1]) for k in subs])
        idx = np.sort(idx[idx < n_owned]) + imap.local_range[0] * bs
        return PETSc.IS().createGeneral(idx.astype(np.int32), comm=self.comm)

    def solve(self, wall=None, body=None, traction=None):
        """Solve once; returns the solution Function on W.

        wall     : callable x (N, 3) → u (N, 3) on the walls (None: u = 0)
        body     : callable for the capsule velocity ("hole" variant; None: at rest)
        traction : compiled linear form ∫_Γ Δf·v dS ("interface" variant) or None
        """
        self.set_velocity(self.g_wall, self.wall_dofs, wall or (lambda x: np.zeros_like(x)))
        if self.box.variant == "hole":
            self.set_velocity(self.g_body, self.membrane_dofs, body or (lambda x: np.zeros_like(x)))
        b = self.b
        with b.localForm() as bl:
            bl.set(0.0)
        if traction is not None:
            dolfinx.fem.petsc.assemble_vector(b, traction)
        dolfinx.fem.petsc.apply_lifting(b, [self.a], bcs=[self.bcs])
        b.ghostUpdate(addv=PETSc.InsertMode.ADD, mode=PETSc.ScatterMode.REVERSE)
        dolfinx.fem.petsc.set_bc(b, self.bcs)
        wh = dolfinx.fem.Function(self.W)
        x = petsc_vector(wh)
        self.ksp.solve(b, x)
        reason = self.ksp.getConvergedReason()
        if reason < 0:
            raise RuntimeError(f"Stokes solve failed (KSP reason {reason})")
        self.last_iterations = self.ksp.getIterationNumber()
        wh.x.scatter_forward()
        return wh

    def destroy(self):
        """Free the PETSc objects (factorisation, matrices, work vector) now, not at garbage collection."""
        for name in ("ksp", "A", "P", "b"):
            obj = getattr(self, name, None)
            if obj is not None:
                obj.destroy()
                setattr(self, name, None)

    def full_matrix(self):
        """The assembled matrix of a without boundary conditions (for residual functionals)."""
        A = dolfinx.fem.petsc.assemble_matrix(self.a)
        A.assemble()
        return A

    def velocity(self, wh):
        """The velocity part of a solution as a Function on the collapsed P2³ space."""
        return wh.sub(0).collapse()

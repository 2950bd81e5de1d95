"""Every dolfinx API difference between 0.5 (Debian 12) and 0.9 (Debian 13) used by fem_capsule.

Nothing else lives here: the rest of the package calls these few functions and is otherwise
written against the API the two releases share.

| what                    | dolfinx 0.5                          | dolfinx 0.9                           |
|-------------------------|--------------------------------------|---------------------------------------|
| finite elements         | ufl.FiniteElement / VectorElement /  | basix.ufl.element / mixed_element     |
|                         | MixedElement                         |                                       |
| function space          | dolfinx.fem.FunctionSpace(mesh, el)  | dolfinx.fem.functionspace(mesh, el)   |
| PETSc vector of a u     | u.vector                             | u.x.petsc_vec                         |
| bounding-box tree       | geometry.BoundingBoxTree(mesh, dim)  | geometry.bb_tree(mesh, dim)           |
| point collisions        | geometry.compute_collisions          | geometry.compute_collisions_points    |
| geometry dofmap         | AdjacencyList (.array)               | numpy array (cells, nodes)            |
"""
import numpy as np

import dolfinx
import dolfinx.fem
import dolfinx.geometry

DOLFINX_VERSION = tuple(int(p) for p in dolfinx.__version__.split(".")[:2])
NEW_API = DOLFINX_VERSION >= (0, 7)      # basix.ufl elements, functionspace(), bb_tree, petsc_vec

if NEW_API:
    import basix.ufl
else:
    import ufl


def lagrange_element(mesh, degree: int, shape=()):
    """Continuous Lagrange element of `degree` on the cells of `mesh`; shape=(3,) for a vector."""
    if NEW_API:
        return basix.ufl.element("Lagrange", mesh.basix_cell(), degree, shape=tuple(shape))
    if shape:
        return ufl.VectorElement("Lagrange", mesh.ufl_cell(), degree, dim=shape[0])
    return ufl.FiniteElement("Lagrange", mesh.ufl_cell(), degree)


def mixed_element(elements):
    """Mixed element of the given sub-elements (e.g. Taylor–Hood [P2³, P1])."""
    if NEW_API:
        return basix.ufl.mixed_element(list(elements))
    return ufl.MixedElement(list(elements))


def function_space(mesh, element):
    """The dolfinx function space of `element` on `mesh`."""
    if NEW_API:
        return dolfinx.fem.functionspace(mesh, element)
    return dolfinx.fem.FunctionSpace(mesh, element)


def petsc_vector(u):
    """The PETSc Vec that wraps the degrees of freedom of a dolfinx Function (no copy)."""
    return u.x.petsc_vec if NEW_API else u.vector


def bounding_box_tree(mesh, dim: int, padding: float = 0.0):
    """Bounding-box tree of the mesh entities of dimension `dim` (cells: mesh.topology.dim),
    each box grown by `padding` (lengths)."""
    if NEW_API:
        return dolfinx.geometry.bb_tree(mesh, dim, padding=padding)
    return dolfinx.geometry.BoundingBoxTree(mesh, dim, padding=padding)


def candidate_cells(tree, points):
    """Adjacency list: for each point (rows of an (N, 3) array), the cells whose bounding box holds it."""
    if NEW_API:
        return dolfinx.geometry.compute_collisions_points(tree, points)
    return dolfinx.geometry.compute_collisions(tree, points)


def geometry_dofmap(mesh):
    """(cells, nodes per cell) array of indices into mesh.geometry.x (vertices first)."""
    dm = mesh.geometry.dofmap
    if NEW_API:
        return np.asarray(dm)
    return dm.array.reshape(-1, len(dm.links(0)))

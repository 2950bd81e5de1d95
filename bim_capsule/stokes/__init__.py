"""Stokes flow: single-layer boundary integral on flat-triangle meshes and its quadrature rules.

Nondimensional (lengths in c, μ = 1): the caller applies 1/Ca and adds u∞.
"""
from .quadrature import (collapsed_gauss_triangle, gauss_legendre_01, polar_vertex_rule,
                         triangle_rule, vertex_singular_rule)
from .single_layer import (mobility_matrix, nodal_density, node_normals, single_layer,
                           single_layer_reference, mobility_matrix_reference)

__all__ = ["single_layer", "mobility_matrix", "nodal_density", "node_normals",
           "single_layer_reference", "mobility_matrix_reference", "triangle_rule",
           "gauss_legendre_01", "vertex_singular_rule", "polar_vertex_rule",
           "collapsed_gauss_triangle"]

"""gmsh box [−L, L]³ around a capsule surface, as a dolfinx mesh (units of c).

Two variants (issue 5):
  "hole"      the capsule is a hole in the fluid box (problem (b), rigid particle);
  "interface" the capsule surface is an internal interface between the inside and the outside
              fluid (problem (a), prescribed traction jump).
The capsule surface is handed to gmsh as a fine triangulation, reclassified and reparametrised
(gmsh's classifySurfaces/createGeometry), and remeshed with the graded size field
h = min(h_far, min(h_s, 2πR/N) + g·d), d the distance to the surface and R the smaller principal
radius of curvature (analytic; it refines the slender tips). With geometry order 2 the mesh is
made quadratic (tet10) and every node on the capsule surface, vertices and edge midpoints, is then
moved onto the exact analytic surface (surface.snap): curved, isoparametric geometry.

Markers: cells OUTSIDE = 1, INSIDE = 2; facets WALLS = 1, MEMBRANE = 2.
"""
from dataclasses import dataclass, field, replace
import time

import numpy as np
from mpi4py import MPI

OUTSIDE, INSIDE = 1, 2          # cell markers
WALLS, MEMBRANE = 1, 2          # facet markers
VARIANTS = ("hole", "interface")
ALGORITHMS_2D = (1, 2, 5, 6)    # MeshAdapt, Automatic, Delaunay, Frontal-Delaunay
ALGORITHMS_3D = (1, 4, 10)      # Delaunay, Frontal, HXT


def _check(name, ok, allowed, value):
    if not ok:
        raise ValueError(f"fem.{name} must be {allowed}, got {value!r}")


@dataclass(frozen=True)
class MeshParams:
    """Box and mesh-size parameters (lengths in units of c).

    L        : half-width of the box [−L, L]³ (2 … 200)
    h_s      : element size at the capsule surface (0.002 … 1); None (default): 0.25 a, a quarter of
               the capsule's equatorial radius (surface.radius)
    h_far    : largest element size, reached towards the walls (h_s … 20)
    grading  : growth of the size with the distance d to the surface, h = min(h_far, h_s + g d) (0.01 … 2)
    order    : geometry order, 1 (flat tetrahedra) or 2 (curved tet10, nodes on the exact surface)
    curvature: N, elements per 2π radius of curvature R: the surface size is min(h_s, 2π R/N)
               (0 = off … 200); R is analytic for the shapes of physics.md, gmsh's estimate
               (Mesh.MeshSizeFromCurvature) for a given triangulation
    algorithm_2d, algorithm_3d : gmsh Mesh.Algorithm (1, 2, 5, 6) and Mesh.Algorithm3D (1, 4, 10);
               2-D Delaunay (5) is the default because Frontal-Delaunay (6) leaves slender
               spheroids unmeshed in gmsh 4.8 (environment.md)
    """
    L: float = 10.0
    h_s: float = None
    h_far: float = 3.0
    grading: float = 0.25
    order: int = 2
    curvature: int = 30
    algorithm_2d: int = 5
    algorithm_3d: int = 1

    def __post_init__(self):
        _check("L", 2.0 <= self.L <= 200.0, "in [2, 200]", self.L)
        if self.h_s is not None:
            _check("h_s", 0.002 <= self.h_s <= 1.0, "in [0.002, 1]", self.h_s)
        h_min = 0.002 if self.h_s is None else self.h_s
        _check("h_far", h_min <= self.h_far <= 20.0, f"in [h_s = {h_min}, 20]", self.h_far)
        _check("grading", 0.01 <= self.grading <= 2.0, "in [0.01, 2]", self.grading)
        _check("order", self.order in (1, 2), "1 or 2", self.order)
        _check("curvature", isinstance(self.curvature, (int, np.integer)) and 0 <= self.curvature <= 200,
               "an integer in [0, 200]", self.curvature)
        _check("algorithm_2d", self.algorithm_2d in ALGORITHMS_2D, f"one of {ALGORITHMS_2D}", self.algorithm_2d)
        _check("algorithm_3d", self.algorithm_3d in ALGORITHMS_3D, f"one of {ALGORITHMS_3D}", self.algorithm_3d)

    def resolved(self, surface) -> "MeshParams":
        """A copy with h_s set: the given one, or 0.25 × the surface's equatorial radius."""
        if self.h_s is not None:
            return self
        return replace(self, h_s=float(min(max(0.25 * surface.radius, 0.002), self.h_far, 1.0)))


@dataclass
class BoxMesh:
    """A meshed box: the dolfinx mesh, its cell/facet markers and the mesh statistics."""
    mesh: object
    cell_tags: object
    facet_tags: object
    variant: str
    params: MeshParams
    surface: object = None
    stats: dict = field(default_factory=dict)


def _tet_quality(p, tets):
    """Mean-ratio quality 12 (3V)^(2/3) / Σ l² of linear tetrahedra (1 = regular, 0 = flat)."""
    a, b, c, d = (p[tets[:, i]] for i in range(4))
    vol = np.abs(np.einsum("ij,ij->i", b - a, np.cross(c - a, d - a))) / 6.0
    l2 = sum(np.sum((u - v) ** 2, axis=1) for u, v in ((a, b), (a, c), (a, d), (b, c), (b, d), (c, d)))
    return 12.0 * (3.0 * vol) ** (2.0 / 3.0) / l2


# gmsh's tet10 node order: vertices 0–3, then the midpoints of these edges
GMSH_TET10_EDGES = ((0, 1), (1, 2), (2, 0), (3, 0), (3, 2), (3, 1))
# reference points where the Jacobian of a tet10 is checked: its 10 nodes and the centroid
_CHECK_POINTS = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1], [0.5, 0, 0], [0.5, 0.5, 0], [0, 0.5, 0],
                          [0, 0, 0.5], [0, 0.5, 0.5], [0.5, 0, 0.5], [0.25, 0.25, 0.25]], dtype=float)


def _inverted_tets(model, tet_type, volumes):
    """Element tags of the curved tetrahedra whose Jacobian changes sign (or vanishes) inside."""
    bad = []
    for v in volumes:
        tags = model.mesh.getElementsByType(tet_type, v)[0]
        _, det, _ = model.mesh.getJacobians(tet_type, _CHECK_POINTS.ravel(), v)
        det = np.asarray(det).reshape(len(tags), len(_CHECK_POINTS))
        ratio = det.min(axis=1) / np.abs(det).max(axis=1)
        bad.append(tags[ratio <= 1e-3])
    return np.concatenate(bad) if bad else np.zeros(0, dtype=np.int64)


def _straighten_inverted(model, params, volumes, pts, on_surface, rounds=6):
    """Make every tet10 valid whose Jacobian changes sign: first put its interior edge nodes at
    the chord midpoints (the capsule stays exact), and only if that is not enough its capsule
    edges too. Returns (cells straightened, inverted cells left)."""
    if params.order != 2:
        return 0, 0
    tet_type = model.mesh.getElementType("tetrahedron", 2)
    done = 0
    for k in range(rounds):
        bad = _inverted_tets(model, tet_type, volumes)
        if len(bad) == 0:
            break
        keep_surface = k < rounds // 2
        for tag in bad:
            nodes = np.asarray(model.mesh.getElement(int(tag))[1], dtype=np.int64)
            for (i, j), m in zip(GMSH_TET10_EDGES, nodes[4:]):
                if keep_surface and m in on_surface:
                    continue
                pts[m] = 0.5 * (pts[nodes[i]] + pts[nodes[j]])
                model.mesh.setNode(int(m), pts[m].tolist(), [])
        done += len(bad)
    return done, int(len(_inverted_tets(model, tet_type, volumes)))


def _add_box(g, L):
    """Six plane faces of [−L, L]³ in the built-in kernel; returns their surface tags."""
    pts = {(i, j, k): g.addPoint((2 * i - 1) * L, (2 * j - 1) * L, (2 * k - 1) * L)
           for i in (0, 1) for j in (0, 1) for k in (0, 1)}
    lines = {}

    def line(a, b):
        if (b, a) in lines:
            return -lines[(b, a)]
        if (a, b) not in lines:
            lines[(a, b)] = g.addLine(pts[a], pts[b])
        return lines[(a, b)]

    def face(*corners):
        loop = [line(corners[i], corners[(i + 1) % 4]) for i in range(4)]
        return g.addPlaneSurface([g.addCurveLoop(loop)])

    return [face((0, 0, 0), (0, 1, 0), (0, 1, 1), (0, 0, 1)), face((1, 0, 0), (1, 0, 1), (1, 1, 1), (1, 1, 0)),
            face((0, 0, 0), (0, 0, 1), (1, 0, 1), (1, 0, 0)), face((0, 1, 0), (1, 1, 0), (1, 1, 1), (0, 1, 1)),
            face((0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0)), face((0, 0, 1), (0, 1, 1), (1, 1, 1), (1, 0, 1))]


def _build_gmsh_model(gmsh, surface, params: MeshParams, variant: str):
    """Populate gmsh.model with the meshed box (rank 0); returns the mesh statistics (dict)."""
    x, faces = surface.triangulation()
    extent = np.abs(x).max()
    if params.L < 1.2 * extent + params.h_s:
        raise ValueError(f"fem.L = {params.L} is too small for a capsule reaching |x|∞ = {extent:.3g}")
    model = gmsh.model
    model.add("capsule_box")
    # 1. the capsule as a discrete surface, reparametrised by gmsh (patches that map to a plane)
    s = model.addDiscreteEntity(2)
    model.mesh.addNodes(2, s, np.arange(1, len(x) + 1), x.ravel())
    model.mesh.addElementsByType(s, 2, [], (faces + 1).ravel())
    model.mesh.classifySurfaces(np.pi, True, True, np.pi)
    model.mesh.createGeometry()
    capsule = [tag for dim, tag in model.getEntities(2)]
    # 2. the box and the fluid volume(s)
    g = model.geo
    walls = _add_box(g, params.L)
    outer_loop = g.addSurfaceLoop(walls)
    inner_loop = g.addSurfaceLoop(capsule)
    outside = g.addVolume([outer_loop, inner_loop])
    inside = g.addVolume([inner_loop]) if variant == "interface" else None
    g.synchronize()
    model.addPhysicalGroup(3, [outside], OUTSIDE)
    if inside is not None:
        model.addPhysicalGroup(3, [inside], INSIDE)
    model.addPhysicalGroup(2, walls, WALLS)
    model.addPhysicalGroup(2, capsule, MEMBRANE)
    # 3. size field h = min(h_far, h_surface + g d), d = distance to the capsule surface
    dist = model.mesh.field.add("Distance")
    model.mesh.field.setNumbers(dist, "FacesList", capsule)
    # the surface size h_s, refined to 2π R/N where the analytic radius of curvature R is small
    surface_size = surface.size_expression(params.h_s, params.curvature)
    gmsh_curvature = 0
    if surface_size is None:                      # no analytic curvature: gmsh's own estimate
        surface_size, gmsh_curvature = f"{params.h_s!r}", params.curvature
    size = model.mesh.field.add("MathEval")
    model.mesh.field.setString(size, "F", f"Min({params.h_far!r}, {surface_size} + {params.grading!r}*F{dist})")
    model.mesh.field.setAsBackgroundMesh(size)
    opt = gmsh.option
    opt.setNumber("Mesh.MeshSizeExtendFromBoundary", 0)
    opt.setNumber("Mesh.MeshSizeFromPoints", 0)
    opt.setNumber("Mesh.MeshSizeFromCurvature", gmsh_curvature)
    opt.setNumber("Mesh.MeshSizeMax", params.h_far)
    opt.setNumber("Mesh.Algorithm", params.algorithm_2d)
    opt.setNumber("Mesh.Algorithm3D", params.algorithm_3d)
    model.mesh.generate(3)
    if params.order == 2:
        model.mesh.setOrder(2)
    # 4. capsule nodes onto the exact surface: vertices snapped, each edge's midpoint node put at
    #    the snapped chord midpoint (gmsh's own placement on the reparametrised triangulation can
    #    be far off); tetrahedra that are still inverted are straightened
    tri_type = model.mesh.getElementType("triangle", params.order)
    tris = np.concatenate([model.mesh.getElementsByType(tri_type, t)[1] for t in capsule])
    tris = tris.reshape(-1, 3 * params.order).astype(np.int64)
    ntags, coords, _ = model.mesh.getNodes()
    pts = np.zeros((int(ntags.max()) + 1, 3))
    pts[ntags] = coords.reshape(-1, 3)
    vert = np.unique(tris[:, :3])
    snapped = surface.snap(pts[vert])
    moved = float(np.abs(snapped - pts[vert]).max(initial=0.0))
    pts[vert] = snapped
    if params.order == 2:
        mids = tris[:, 3:].ravel()
        ends = tris[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)
        new = surface.snap(0.5 * (pts[ends[:, 0]] + pts[ends[:, 1]]))
        moved = max(moved, float(np.abs(new - pts[mids]).max(initial=0.0)))
        pts[mids] = new
        vert = np.concatenate([vert, mids])
    vert = np.unique(vert)
    for t in vert:
        model.mesh.setNode(int(t), pts[t].tolist(), [])
    straightened, inverted = _straighten_inverted(model, params, [outside] + ([inside] if inside else []), pts,
                                                  set(vert.tolist()))
    off_surface = float(np.abs(surface.snap(pts[vert]) - pts[vert]).max(axis=1).max(initial=0.0))
    n_off = int((np.abs(surface.snap(pts[vert]) - pts[vert]).max(axis=1) > 1e-12).sum())
    # 5. statistics
    stats = {"capsule_nodes_moved_max": moved, "straightened_cells": straightened, "inverted_cells": inverted,
             "capsule_nodes_off_surface": n_off, "capsule_off_surface_max": off_surface,
             "capsule_nodes": int(len(vert))}
    tet_type = model.mesh.getElementType("tetrahedron", params.order)
    tets = np.concatenate([model.mesh.getElementsByType(tet_type, v)[1] for v in ([outside] + ([inside] if inside else []))])
    tets = tets.reshape(-1, 4 if params.order == 1 else 10)[:, :4].astype(np.int64)
    tris = tris[:, :3]
    edges = np.concatenate([tris[:, [0, 1]], tris[:, [1, 2]], tris[:, [2, 0]]])
    elen = np.linalg.norm(pts[edges[:, 0]] - pts[edges[:, 1]], axis=1)
    q = _tet_quality(pts, tets)
    stats.update(tetrahedra=int(len(tets)), nodes=int(len(ntags)), capsule_triangles=int(len(tris)),
                 capsule_edge_min=float(elen.min()), capsule_edge_mean=float(elen.mean()),
                 capsule_edge_max=float(elen.max()), quality_min=float(q.min()),
                 quality_mean=float(q.mean()))
    return stats


def build_box_mesh(surface, params: MeshParams = MeshParams(), variant: str = "hole",
                   comm=MPI.COMM_WORLD, log=print, verbose=False) -> BoxMesh:
    """Mesh the box [−L, L]³ around `surface` (AnalyticSurface, TriangulatedSurface or MappedSurface).

    variant : "hole" (rigid particle) or "interface" (inside and outside fluid)
    Returns a BoxMesh; gmsh runs on rank 0, the mesh is distributed over `comm`.
    Lengths in units of c. `log` (or None) receives the mesh statistics line; verbose shows
    gmsh's own log.
    """
    import gmsh
    from dolfinx.io import gmshio

    if variant not in VARIANTS:
        raise ValueError(f"mesh variant must be one of {VARIANTS}, got {variant!r}")
    params = params.resolved(surface)
    t0 = time.perf_counter()
    stats = {}
    gmsh.initialize()
    try:
        gmsh.option.setNumber("General.Terminal", int(bool(verbose)))
        if comm.rank == 0:
            stats = _build_gmsh_model(gmsh, surface, params, variant)
        mesh, cell_tags, facet_tags = gmshio.model_to_mesh(gmsh.model, comm, 0, gdim=3)
    finally:
        if comm.rank == 0:
            gmsh.model.remove()
        gmsh.finalize()
    stats = comm.bcast(stats, root=0)
    stats["geometry_order"] = int(mesh.geometry.cmap.degree)
    stats["mesh_seconds"] = time.perf_counter() - t0
    if log is not None and comm.rank == 0:
        log(f"mesh [{variant}] {surface.label}: L={params.L:g} h_s={params.h_s:g} h_far={params.h_far:g} "
            f"order={params.order}: {stats['tetrahedra']} tets, {stats['nodes']} nodes, "
            f"{stats['capsule_triangles']} capsule triangles (edge {stats['capsule_edge_min']:.3g}"
            f"…{stats['capsule_edge_max']:.3g}), quality min {stats['quality_min']:.3f} "
            f"mean {stats['quality_mean']:.3f}, capsule nodes moved ≤ {stats['capsule_nodes_moved_max']:.1e}, "
            f"{stats['straightened_cells']} cells straightened ({stats['capsule_nodes_off_surface']} of "
            f"{stats['capsule_nodes']} capsule nodes left off the surface, ≤ {stats['capsule_off_surface_max']:.1e}), "
            f"{stats['inverted_cells']} inverted, "
            f"{stats['mesh_seconds']:.1f} s")
    return BoxMesh(mesh=mesh, cell_tags=cell_tags, facet_tags=facet_tags, variant=variant,
                   params=params, surface=surface, stats=stats)

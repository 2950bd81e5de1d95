"""Geometry: icosphere triangulation, rest shapes, topology and metrics of closed meshes."""
from .icosphere import icosphere, n_nodes, n_faces
from .shapes import CapsuleShape, RestMesh, build_rest_mesh
from .topology import edges, vertex_faces, one_rings
from .metrics import (face_area_vectors, face_areas, face_normals, vertex_normals, nodal_areas,
                      enclosed_volume, surface_area, volume_centroid, edge_lengths,
                      triangle_quality, mesh_statistics)

__all__ = ["icosphere", "n_nodes", "n_faces", "CapsuleShape", "RestMesh", "build_rest_mesh",
           "edges", "vertex_faces", "one_rings", "face_area_vectors", "face_areas",
           "face_normals", "vertex_normals", "nodal_areas", "enclosed_volume", "surface_area",
           "volume_centroid", "edge_lengths", "triangle_quality", "mesh_statistics"]
from .orientation import end_to_end, body_normal, orientation_frame, place

__all__ += ["end_to_end", "body_normal", "orientation_frame", "place"]

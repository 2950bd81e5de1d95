"""Mesh connectivity of closed, outward-oriented triangulations."""
import numpy as np


def edges(faces):
    """Unique undirected edges (E, 2), each sorted (i < j), in lexicographic order."""
    e = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    e.sort(axis=1)
    return np.unique(e, axis=0)


def vertex_faces(faces, n_nodes=None):
    """CSR adjacency node → incident faces: (offsets (N+1,), face indices)."""
    n = int(faces.max()) + 1 if n_nodes is None else n_nodes
    v = faces.ravel()
    order = np.argsort(v, kind="stable")
    counts = np.bincount(v, minlength=n)
    offsets = np.concatenate([[0], np.cumsum(counts)])
    return offsets, order // 3


def one_rings(faces, n_nodes=None):
    """Neighbours of every node, as a list of int arrays (sorted by index)."""
    e = edges(faces)
    n = int(faces.max()) + 1 if n_nodes is None else n_nodes
    both = np.concatenate([e, e[:, ::-1]])
    both = both[np.lexsort((both[:, 1], both[:, 0]))]
    split = np.searchsorted(both[:, 0], np.arange(1, n))
    return np.split(both[:, 1], split)


def is_closed_manifold(faces) -> bool:
    """True when every directed edge appears once and its reverse once (closed, consistently oriented)."""
    d = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    fwd = {tuple(r) for r in d}
    return len(fwd) == len(d) and all((j, i) in fwd for i, j in fwd)

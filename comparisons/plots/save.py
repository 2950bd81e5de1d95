"""The one writer of the project's figures: STEM.png (150 dpi) and STEM.pdf."""
import os

import numpy as np

MAX_POINTS = 20000          # scatter plots are thinned to at most this many points


def save_figure(fig, stem):
    """Write a matplotlib Figure to stem.png (150 dpi) and stem.pdf (folder created; each written to a
    temporary file and renamed); return both paths."""
    folder = os.path.dirname(os.path.abspath(stem))
    os.makedirs(folder, exist_ok=True)
    paths = []
    for ext, kw in (("png", {"dpi": 150}), ("pdf", {})):
        path = f"{stem}.{ext}"
        tmp = f"{stem}.tmp-{os.getpid()}.{ext}"
        try:                        # a temporary file, then renamed: an interrupted save leaves the old figure
            fig.savefig(tmp, bbox_inches="tight", format=ext, **kw)
            os.replace(tmp, path)
        finally:
            if os.path.exists(tmp):
                os.remove(tmp)
        paths.append(path)
    return paths


def thin(n, max_points=MAX_POINTS):
    """Indices of at most max_points evenly spread samples out of n."""
    return np.arange(n) if n <= max_points else np.linspace(0, n - 1, max_points).astype(int)

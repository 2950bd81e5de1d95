"""Atomic file writes: a temporary file in the same folder, then os.replace.

A reader (or a run killed half-way) sees either the old file or the new one, never a torn one.
"""
import json
import os
import tempfile


def write_text_atomic(path, text):
    """Write text to path atomically (the folder is created if missing)."""
    path = os.fspath(path)
    folder = os.path.dirname(os.path.abspath(path))
    os.makedirs(folder, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=folder, prefix=".", suffix=".tmp")
    try:
        with os.fdopen(fd, "w") as fh:
            fh.write(text)
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def write_json_atomic(path, obj):
    """Write obj as indented JSON (NaN refused) to path atomically."""
    write_text_atomic(path, json.dumps(obj, indent=2, allow_nan=False) + "\n")

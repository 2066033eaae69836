"""A cache, in the user's cache folder, of the proofs ``verify-spheres`` starts from (issue 21).

Before its first sample ``modelctl verify-spheres`` proves two things that depend only on
the URDF (its kinematics, joint limits and collision geometry, meshes included) and its
``[self_collision]`` section: the enclosure certificate of every collision element
(:mod:`.enclosure`) and the sphere pairs that never overlap inside the joint limits
(:mod:`.pruning`). They cost seconds (the shipped arm's cylinders about 5 s, the Panda's
pruning about 3 s) and come out the same on every run, so each result is kept in a small
JSON file and read back on the next run.

The key of an entry is a SHA-256 of everything the proof reads, not of file names or
times: the triangles or primitive, its spheres, the tolerances (enclosure); the kinematic
tree, the joint intervals, each pair's two centres and limit (pruning); and the source of
the module that proves it, so a changed prover never reads an old answer. An edited URDF,
mesh or ``.toml`` therefore gets new keys, and a stale file is never used. The entries are
a cache, not a certificate of their own: anyone who can write the folder can write an
answer, as with the ``.toml`` itself.

The folder: ``$MODELCTL_CACHE_DIR`` if set, else ``$XDG_CACHE_HOME/modelctl``, else
``~/.cache/modelctl``. If it cannot be created or written, nothing is cached (the proofs run
as without the cache). Only the command line uses it (``verify-spheres``; ``--no-cache``
turns it off); the library computes every proof unless handed a :class:`ProofCache`.
"""

from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import json
import os
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

#: the environment variable that names the folder
ENV = "MODELCTL_CACHE_DIR"


def default_folder() -> Path:
    """The cache folder the environment names (see the module docstring)."""
    if os.environ.get(ENV):
        return Path(os.environ[ENV])
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "modelctl"


def digest(*parts: object) -> str:
    """SHA-256 (hex) of ``parts``: arrays by dtype, shape and bytes; dataclasses field by
    field; anything else by its ``repr``."""
    h = hashlib.sha256()

    def add(x: object) -> None:
        if isinstance(x, np.ndarray):
            a = np.ascontiguousarray(x)
            h.update(f"{a.dtype.str}{a.shape}".encode())
            h.update(a.tobytes())
        elif dataclasses.is_dataclass(x) and not isinstance(x, type):
            h.update(type(x).__name__.encode())
            for f in dataclasses.fields(x):
                add(getattr(x, f.name))
        elif isinstance(x, list | tuple):
            h.update(f"<{len(x)}>".encode())
            for y in x:
                add(y)
        else:
            h.update(repr(x).encode())
        h.update(b"|")

    for p in parts:
        add(p)
    return h.hexdigest()


def source_digest(module_file: str) -> str:
    """The digest of a module's source (part of every key of the proofs it makes)."""
    return digest(Path(module_file).read_bytes())


class ProofCache:
    """JSON entries ``KIND-KEY.json`` in ``folder`` (:func:`default_folder` if None)."""

    def __init__(self, folder: Path | None = None) -> None:
        self.folder = default_folder() if folder is None else Path(folder)
        #: entries read back and written in this process (for reports and tests)
        self.hits = 0
        self.stored = 0

    def _path(self, kind: str, key: str) -> Path:
        return self.folder / f"{kind}-{key}.json"

    def load(self, kind: str, key: str) -> Any | None:
        """The entry, or None when absent or unreadable."""
        try:
            value = json.loads(self._path(kind, key).read_text())
        except (OSError, ValueError):
            return None
        self.hits += 1
        return value

    def store(self, kind: str, key: str, value: Any) -> None:
        """Write the entry atomically; a folder that cannot be written is skipped."""
        try:
            self.folder.mkdir(parents=True, exist_ok=True)
            fd, tmp = tempfile.mkstemp(dir=self.folder, prefix=f".{kind}-", suffix=".tmp")
        except OSError:
            return
        try:
            with os.fdopen(fd, "w") as f:
                json.dump(value, f)
            os.replace(tmp, self._path(kind, key))
        except OSError:
            with contextlib.suppress(OSError):
                os.unlink(tmp)
            return
        self.stored += 1

"""Atomic file writes: every artefact goes to a temporary path in the target folder, then is renamed.

A crash mid-write leaves the previous version intact, and a rerun simply writes it again.
"""

from __future__ import annotations

import json
import os
import tempfile
from contextlib import contextmanager
from pathlib import Path


@contextmanager
def atomic_path(path: str | os.PathLike):
    """Yield a temporary path beside ``path``; on success rename it onto ``path``, else delete it."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp" + path.suffix, dir=path.parent)
    os.close(fd)
    try:
        yield Path(tmp)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def write_text(path, text: str) -> Path:
    with atomic_path(path) as tmp:
        tmp.write_text(text)
    return Path(path)


def write_json(path, obj) -> Path:
    return write_text(path, json.dumps(obj, indent=2, sort_keys=False) + "\n")


class PartialDir:
    """A folder built under ``.<name>.partial-<key>/`` beside ``final`` and swapped into place by ``commit``.

    Readers only ever see a complete folder; a crash leaves the previous version intact, and a
    rerun with the same ``key`` (a config hash) finds the partial folder and resumes in it.
    """

    def __init__(self, final: str | os.PathLike, key: str):
        self.final = Path(final)
        self.path = self.final.with_name(f".{self.final.name}.partial-{key}")
        self.path.mkdir(parents=True, exist_ok=True)

    def abandon_others(self) -> None:
        """Remove partial folders of other keys (runs with another config can never be resumed)."""
        import shutil

        for p in self.final.parent.glob(f".{self.final.name}.partial-*"):
            if p != self.path:
                shutil.rmtree(p, ignore_errors=True)

    def commit(self) -> Path:
        import shutil

        old = self.final.with_name(f".{self.final.name}.old-{os.getpid()}")
        if self.final.exists():
            os.replace(self.final, old)
        os.replace(self.path, self.final)
        shutil.rmtree(old, ignore_errors=True)
        return self.final

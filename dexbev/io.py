"""Atomic file writes: every artefact goes to a temporary path in the target folder, then is renamed.

A crash mid-write leaves the previous version intact, and a rerun simply writes it again.
"""

from __future__ import annotations

import errno
import hashlib
import json
import os
import pickle
import shutil
import tempfile
import zlib
from contextlib import contextmanager
from pathlib import Path

#: Temporary files and folders are named ``.<name>.<random>.tmp<suffix>`` or ``.<name>.tmp-<pid>``: hidden, and
#: never part of a committed folder (``PartialDir`` removes leftovers of a killed writer).
TEMP_MARK = ".tmp"


def _file_mode() -> int:
    """The mode a plain ``open()`` would give a new file under the current umask (mkstemp's is 0600)."""
    mask = os.umask(0)
    os.umask(mask)
    return 0o666 & ~mask


def user_cache_dir(kind: str) -> Path:
    """``$DEXBEV_CACHE_DIR/<kind>`` (default ``~/.cache/dexbev/<kind>``): what is derived once per machine and reused
    (decimated meshes, composed configs); safe to delete."""
    user_cache = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache"))
    return Path(os.environ.get("DEXBEV_CACHE_DIR") or user_cache / "dexbev") / kind


def is_temporary(path: Path) -> bool:
    return path.name.startswith(".") and TEMP_MARK in path.name


@contextmanager
def atomic_path(path: str | os.PathLike):
    """Yield a temporary path beside ``path``; on success rename it onto ``path``, else delete it.

    A full disk (ENOSPC) is reported with the file it was writing and the space left there.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=TEMP_MARK + path.suffix, dir=path.parent)
    os.close(fd)
    try:
        yield Path(tmp)
        if Path(tmp).exists():
            os.chmod(tmp, _file_mode())
        os.replace(tmp, path)
    except OSError as err:
        Path(tmp).unlink(missing_ok=True)
        if is_disk_full(err):
            raise DiskFullError(path) from err
        raise
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def is_disk_full(err: OSError) -> bool:
    # pyarrow's IO errors carry no errno, only the OS's message.
    return err.errno == errno.ENOSPC or "No space left on device" in str(err)


def _folder_mb(folder: Path) -> float:
    return sum(p.stat().st_size for p in folder.rglob("*") if p.is_file()) / 1e6


class DiskFullError(OSError):
    """No space left on the device while writing ``path`` (inside the partial folder ``partial``, if any)."""

    def __init__(self, path: Path, partial: Path | None = None):
        free = shutil.disk_usage(path.parent).free if path.parent.exists() else 0
        text = f"no space left on the device writing {path} ({free / 1e6:.1f} MB free in {path.parent})"
        if partial is not None and partial.exists():
            text += (
                f"; the partial folder {partial} ({_folder_mb(partial):.1f} MB) holds the work done so far: free "
                "space elsewhere and rerun to resume, or delete it"
            )
        super().__init__(errno.ENOSPC, text)
        self.path = path


def file_sha256(path: str | os.PathLike) -> str:
    """The SHA-256 of a file's bytes, in hex."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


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

    ``clean=False`` opens it for one of several writers running at once (a shard of a stage): the temporaries a
    killed writer left are then removed once, by whoever opens it first (``clean=True``) and by ``commit``, never
    while another shard may be writing.
    """

    def __init__(self, final: str | os.PathLike, key: str, clean: bool = True):
        self.final = Path(final)
        self.path = self.final.with_name(f".{self.final.name}.partial-{key}")
        self.path.mkdir(parents=True, exist_ok=True)
        if clean:
            self.remove_temporaries()

    def remove_temporaries(self) -> list[Path]:
        """Delete temporary files and folders a killed writer left in the partial folder; returns them."""
        leftovers = [p for p in self.path.rglob(".*") if is_temporary(p)]
        for p in sorted(leftovers, key=lambda p: len(p.parts), reverse=True):
            if p.is_dir():
                shutil.rmtree(p, ignore_errors=True)
            else:
                p.unlink(missing_ok=True)
        return leftovers

    def abandon_others(self) -> None:
        """Remove partial folders of other keys (runs with another config can never be resumed)."""
        for p in self.final.parent.glob(f".{self.final.name}.partial-*"):
            if p != self.path:
                shutil.rmtree(p, ignore_errors=True)

    def commit(self) -> Path:
        self.remove_temporaries()
        old = self.final.with_name(f".{self.final.name}.old-{os.getpid()}")
        if self.final.exists():
            os.replace(self.final, old)
        os.replace(self.path, self.final)
        shutil.rmtree(old, ignore_errors=True)
        return self.final


class KeptResults:
    """The results of a long job, one file per item (an episode, a seed), kept until the job's output is in place:
    a rerun after a crash or a session's end reads them and computes only the rest.

    The folder is stamped with the job's ``identity`` (a JSON-able dict: what the results depend on, not how they
    are computed); a folder left by another identity is cleared. Each item is zlib-compressed pickle, written to a
    temporary name and renamed. The object pickles as its folder, so worker processes can ``put`` into it.
    """

    STAMP = "identity.json"

    def __init__(self, folder: str | os.PathLike, identity: dict, what: str = "result"):
        self.folder, self.what = Path(folder), what
        identity = json.loads(json.dumps(identity, default=str))  # tuples and paths as JSON reads them back
        stamp = self.folder / self.STAMP
        if self.folder.exists() and (not stamp.exists() or json.loads(stamp.read_text()) != identity):
            shutil.rmtree(self.folder)
        self.folder.mkdir(parents=True, exist_ok=True)
        if not stamp.exists():
            write_json(stamp, identity)

    def path(self, key: str) -> Path:
        return self.folder / f"{key}.pkl.z"

    def get(self, key: str):
        """The kept result of ``key``, or None; a damaged file is named, with its key."""
        path = self.path(key)
        if not path.exists():
            return None
        try:
            return pickle.loads(zlib.decompress(path.read_bytes()))
        except (zlib.error, pickle.UnpicklingError, EOFError) as err:
            text = f"{path}: unreadable kept {self.what} ({err}); delete it to compute {key} again"
            raise RuntimeError(text) from err

    def put(self, key: str, result) -> None:
        with atomic_path(self.path(key)) as tmp:
            tmp.write_bytes(zlib.compress(pickle.dumps(result, protocol=5), 1))

    def __len__(self) -> int:
        return len(list(self.folder.glob("*.pkl.z")))

    def remove(self) -> None:
        shutil.rmtree(self.folder, ignore_errors=True)

    @classmethod
    def existing(cls, folder: str | os.PathLike, what: str = "result") -> KeptResults:
        """A kept folder as it is, with the identity it is stamped with."""
        stamp = Path(folder) / cls.STAMP
        if not stamp.exists():
            raise FileNotFoundError(f"{folder}: not a folder of kept results (no {cls.STAMP})")
        return cls(folder, json.loads(stamp.read_text()), what)

    def pack(self, path: str | os.PathLike) -> Path:
        """Write the identity and every kept result to one gzipped JSON file (results must be JSON-able: numbers,
        strings, lists, dicts; numpy scalars become numbers), so a job cut off on one machine can go on on another
        (``unpack``)."""
        import gzip

        items = {p.name[: -len(".pkl.z")]: self.get(p.name[: -len(".pkl.z")]) for p in self.folder.glob("*.pkl.z")}
        stamp = json.loads((self.folder / self.STAMP).read_text())
        body = json.dumps({"identity": stamp, "results": dict(sorted(items.items()))}, default=_json_scalar)
        with atomic_path(path) as tmp:
            tmp.write_bytes(gzip.compress(body.encode(), mtime=0))
        return Path(path)

    @staticmethod
    def unpack(path: str | os.PathLike, folder: str | os.PathLike) -> int:
        """Put the results of a ``pack`` file into ``folder`` where it holds none of that identity yet, or lacks
        some; returns how many it added. A folder stamped with another identity is left alone: the job that
        opens it decides which is current."""
        import gzip

        try:
            packed = json.loads(gzip.decompress(Path(path).read_bytes()))
            identity, results = packed["identity"], packed["results"]
        except (OSError, ValueError, KeyError, TypeError) as err:
            raise RuntimeError(f"{path}: not a packed folder of kept results ({err})") from err
        stamp = Path(folder) / KeptResults.STAMP
        if stamp.exists() and json.loads(stamp.read_text()) != identity:
            return 0
        kept = KeptResults(folder, identity)
        added = [key for key in results if not kept.path(key).exists()]
        for key in added:
            kept.put(key, results[key])
        return len(added)


def _json_scalar(value):
    """numpy scalars as JSON numbers (``pack``); anything else is an error naming its type."""
    if hasattr(value, "item") and getattr(value, "shape", None) == ():
        return value.item()
    raise TypeError(f"a kept result holds a {type(value).__name__}, which JSON cannot hold")


def pid_alive(pid: int) -> bool:
    """Whether a process of this host with this pid runs (another user's counts as running)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True

"""``BevCacheDataset``: a torch ``Dataset`` over one or more BEV caches, memory-mapped.

    from dexbev.data.loader import BevCacheDataset, make_dataloader
    ds = BevCacheDataset(["outputs/store/cache/sim_lift_panda"], views=False)
    loader = make_dataloader(ds, batch_size=64, shuffle=True, num_workers=2)

Each shard's fields are read a row at a time (``dexbev.data.cache_rows``: ``.npy`` rows through memory maps without
the kernel's read-around, encoded images and maps one ``pread`` and one decode each): ``__getitem__`` reads exactly
one sample's bytes into fresh arrays. Task ids are re-indexed over the union of the
caches' task lists (``tasks``).
"""

from __future__ import annotations

import queue
import threading
from collections.abc import Iterable, Iterator, Sequence
from pathlib import Path

import numpy as np
import torch

from dexbev.data.cache import bev_cell_template, bev_vertex_map, load_cache_index
from dexbev.data.cache_rows import ensure_open_files, files_held, open_field
from dexbev.geometry.bev import BevGrid

#: The fields of a BEV-only sample.
BEV_FIELDS = ("bev_rgb", "bev_height", "proprio", "arm_mask", "actions", "task_id")


class BevCacheDataset(torch.utils.data.Dataset):
    """Samples of BEV caches. ``views=True`` adds every camera's fields; ``bev_vertex=True`` adds
    the (R, R, 3) BEV vertex map built from the height map and the grid; ``embodiment=True`` adds
    ``embodiment_id``, the index of the cache's robot in ``robots`` (the sorted union over the caches). ``objects``
    names the object state's slots (a trained policy's, to read a cache of one of its tasks); by default the union of
    the caches' objects."""

    def __init__(
        self,
        roots: Sequence[str | Path] | str | Path,
        views: bool = False,
        bev_vertex: bool = False,
        fields: Sequence[str] | None = None,
        embodiment: bool = False,
        objects: Sequence[str] | None = None,
    ):
        roots = [roots] if isinstance(roots, (str, Path)) else list(roots)
        if not roots:
            raise ValueError("BevCacheDataset: no cache roots given")
        self.indexes = [load_cache_index(r) for r in roots]
        self.tasks = sorted({t for idx in self.indexes for t in idx["tasks"]})
        self.robots = sorted({idx["robot"] for idx in self.indexes})
        self._embodiment = bool(embodiment)
        self._robot_id: list[int] = []
        self._shards: list[dict] = []
        self._task_map: list[np.ndarray] = []
        counts = []
        for root, idx in zip(roots, self.indexes):
            wanted = list(fields or BEV_FIELDS)
            if fields is None:
                wanted += [k for k in idx["fields"] if ("." in k and views) or k == "bev_robot"]
            missing = [k for k in wanted if k not in idx["fields"]]
            if missing:
                raise ValueError(f"{root}: the cache has no fields {missing} (it has {sorted(idx['fields'])})")
            remap = np.array([self.tasks.index(t) for t in idx["tasks"]], np.int32)
            for shard in idx["shards"]:
                folder = Path(root) / shard["dir"]
                storage = idx.get("storage", {})
                self._shards.append({k: open_field(folder, k, storage.get(k, "npy")) for k in wanted})
                self._task_map.append(remap)
                self._robot_id.append(self.robots.index(idx["robot"]))
                counts.append(shard["samples"])
        self._offsets = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
        held = sum(files_held(reader) for shard in self._shards for reader in shard.values())
        ensure_open_files(held, f"a dataset of {len(roots)} BEV caches ({len(self._shards)} shards)")
        # The object state of several tasks: one 9-wide slot per object name (the union), zeros where a task has none.
        self.objects = union_objects(self.indexes) if objects is None else list(objects)
        for root, idx in zip(roots, self.indexes):
            unknown = [o for o in idx.get("objects", []) if o not in self.objects]
            if unknown:
                raise ValueError(f"{root}: the cache's objects {unknown} have no slot among {self.objects}")
        slots = [[self.objects.index(o) for o in idx.get("objects", [])] for idx in self.indexes]
        self._object_slots = [  # per shard; None where the cache's objects are the slots in order
            None if own == list(range(len(self.objects))) else np.array(own, np.int64)
            for own, idx in zip(slots, self.indexes)
            for _ in idx["shards"]
        ]
        self._cell_template = None
        if bev_vertex:
            g = self.indexes[0]["grid"]
            self._cell_template = bev_cell_template(BevGrid.from_config(g).cell_centers())

    def __len__(self) -> int:
        return int(self._offsets[-1])

    def locate(self, i: int) -> tuple[int, int]:
        """(shard, row) of sample ``i``."""
        if not 0 <= i < len(self):
            raise IndexError(f"sample {i} out of range (0..{len(self) - 1})")
        s = int(np.searchsorted(self._offsets, i, side="right") - 1)
        return s, i - int(self._offsets[s])

    def __getitem__(self, i: int) -> dict[str, torch.Tensor]:
        s, row = self.locate(int(i))
        shard = self._shards[s]
        out = {k: torch.from_numpy(v[row]) for k, v in shard.items()}
        slots = self._object_slots[s]
        if "object_state" in out and slots is not None:
            padded = torch.zeros(len(self.objects), 9)
            padded[slots] = out["object_state"].reshape(-1, 9)
            out["object_state"] = padded.reshape(-1)
        if "task_id" in out:
            out["task_id"] = torch.tensor(int(self._task_map[s][int(out["task_id"])]), dtype=torch.int32)
        if self._embodiment:
            out["embodiment_id"] = torch.tensor(self._robot_id[s], dtype=torch.int32)
        if self._cell_template is not None:
            out["bev_vertex"] = torch.from_numpy(bev_vertex_map(shard["bev_height"][row], self._cell_template))
        return out


def union_objects(indexes: Sequence[dict]) -> list[str]:
    """The object names of several caches in first-seen order: the object state's slots (one cache: its own)."""
    names: list[str] = []
    for idx in indexes:
        names += [o for o in idx.get("objects", []) if o not in names]
    return names


def make_dataloader(
    dataset: BevCacheDataset,
    batch_size: int = 64,
    shuffle: bool = True,
    num_workers: int = 2,
    seed: int = 0,
    drop_last: bool = True,
    sampler=None,
) -> torch.utils.data.DataLoader:
    """The recipe: worker processes each open their own memory maps (they are inherited copy-on-write),
    ``persistent_workers`` keeps them across epochs, and a seeded generator makes the order reproducible.
    A ``sampler`` (e.g. ``DistributedSampler`` under torchrun) replaces the shuffling."""
    generator = torch.Generator().manual_seed(seed)
    return torch.utils.data.DataLoader(
        dataset,
        batch_size=batch_size,
        shuffle=shuffle and sampler is None,
        sampler=sampler,
        num_workers=num_workers,
        drop_last=drop_last,
        persistent_workers=num_workers > 0,
        prefetch_factor=4 if num_workers > 0 else None,
        generator=generator,
    )


def prefetched(batches: Iterable, depth: int = 2) -> Iterator:
    """``batches`` in order, read up to ``depth`` ahead by a thread of this process. With no loader workers, the
    next batch's reads (page faults on the caches' memory maps, which hold no GIL) then overlap this step's
    compute; where the caches exceed the page cache, that is the wait of every step. The thread's CPU time is the
    process's, so a CPU-time budget still counts it. An error in the reader is raised here."""
    ready: queue.Queue = queue.Queue(maxsize=depth)
    stop, done = threading.Event(), object()

    def offer(item) -> bool:
        while not stop.is_set():  # the consumer may stop early: never block on a full queue
            try:
                ready.put(item, timeout=0.1)
                return True
            except queue.Full:
                continue
        return False

    def read() -> None:
        try:
            for batch in batches:
                if not offer(batch):
                    return
            offer(done)
        except BaseException as err:  # noqa: BLE001 -- handed to the consumer, which raises it
            offer(err)

    reader = threading.Thread(target=read, name="batch-prefetch", daemon=True)
    reader.start()
    try:
        while (item := ready.get()) is not done:
            if isinstance(item, BaseException):
                raise item
            yield item
    finally:
        stop.set()
        reader.join()

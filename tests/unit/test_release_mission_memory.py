"""``release_mission_memory`` (issue 29's soak): between two missions of one process it frees
what the mission left in reference cycles and returns to the system the C heap that glibc kept,
and touches nothing still in use; ``limit_malloc_arenas`` keeps new threads from making heaps
of their own."""

from __future__ import annotations

import ctypes
import gc
import threading
import weakref
from pathlib import Path

import numpy as np

from namo_bt.bench.worker import MALLOC_ARENAS, limit_malloc_arenas, release_mission_memory


def _rss_mb() -> float:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024.0
    raise AssertionError("no VmRSS")


class _Node:
    """A parent and child linked both ways, as py_trees' nodes are."""

    def __init__(self, parent=None):
        self.parent, self.children, self.grid = parent, [], np.ones((500, 500))
        if parent is not None:
            parent.children.append(self)


def test_a_mission_s_reference_cycles_are_freed():
    gc.disable()  # the collector's own schedule must not free them first
    try:
        root = _Node()
        _Node(root)
        gone, kept = weakref.ref(root), _Node()
        del root
        assert gone() is not None  # a cycle: its reference counts alone do not free it
        release_mission_memory()
        assert gone() is None
        assert kept.grid.sum() == 500 * 500  # what is still referenced is untouched
    finally:
        gc.enable()


def test_freed_heap_is_given_back_and_live_blocks_kept():
    libc = ctypes.CDLL("libc.so.6")
    libc.malloc.restype = ctypes.c_void_p
    libc.malloc.argtypes = [ctypes.c_size_t]
    libc.free.argtypes = [ctypes.c_void_p]
    # 100 MB of 64 KiB blocks (below glibc's mmap threshold: on the heap), touched, then all
    # freed but the last, which pins the heap's top: free() alone cannot shrink the heap
    size, n = 64 * 1024, 1600
    blocks = [libc.malloc(size) for _ in range(n)]
    assert all(blocks)
    for b in blocks:
        ctypes.memset(b, 1, size)
    for b in blocks[:-1]:
        libc.free(b)
    before = _rss_mb()
    release_mission_memory()
    after = _rss_mb()
    try:
        assert before - after > 80.0, (before, after)  # of the 100 MB freed
        assert ctypes.string_at(blocks[-1], size) == b"\x01" * size  # the block in use untouched
    finally:
        libc.free(blocks[-1])


def _heaps(libc, tmp_path: Path) -> int:
    """glibc's arenas in this process, as ``malloc_info`` lists them."""
    libc.fopen.restype = ctypes.c_void_p
    libc.fopen.argtypes = [ctypes.c_char_p, ctypes.c_char_p]
    libc.malloc_info.argtypes = [ctypes.c_int, ctypes.c_void_p]
    libc.fclose.argtypes = [ctypes.c_void_p]
    path = tmp_path / "malloc_info.xml"
    fp = libc.fopen(str(path).encode(), b"w")
    assert fp and libc.malloc_info(0, fp) == 0
    libc.fclose(fp)
    return path.read_text().count("<heap nr=")


def test_threads_started_after_the_limit_make_no_new_heaps(tmp_path):
    """Each new thread's first malloc makes a heap of its own, up to 8 a core; after
    ``limit_malloc_arenas`` they share at most two."""
    libc = ctypes.CDLL("libc.so.6")
    libc.malloc.restype = ctypes.c_void_p
    libc.malloc.argtypes = [ctypes.c_size_t]
    libc.free.argtypes = [ctypes.c_void_p]
    assert limit_malloc_arenas()
    before = _heaps(libc, tmp_path)
    together = threading.Barrier(7)

    def allocate():
        block = libc.malloc(4096)
        together.wait(10.0)  # all six hold a block at once: none can take over another's heap
        together.wait(10.0)
        libc.free(block)

    threads = [threading.Thread(target=allocate) for _ in range(6)]
    for t in threads:
        t.start()
    together.wait(10.0)
    during = _heaps(libc, tmp_path)
    together.wait(10.0)
    for t in threads:
        t.join(10.0)
    assert during <= max(before, MALLOC_ARENAS), (before, during)


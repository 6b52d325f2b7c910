"""The executor's chunking: contiguous, covering, sized for the cluster."""

from __future__ import annotations

from quadtune.parallel import MAX_CHUNK, MIN_CHUNKS, chunk_size_for, chunks


def test_chunks_are_contiguous_and_cover_the_items() -> None:
    items = list(range(10))
    assert chunks(items, 4) == [[0, 1, 2, 3], [4, 5, 6, 7], [8, 9]]
    assert [x for c in chunks(items, 3) for x in c] == items


def test_chunk_size_keeps_threads_busy_and_progress_fine() -> None:
    assert chunk_size_for(1000, 1) == 1000 // MIN_CHUNKS  # 20 chunks of 50
    assert chunk_size_for(1000, 50) == 5  # 4 chunks per thread
    assert chunk_size_for(10, 2) == 1
    assert chunk_size_for(10**6, 2) == MAX_CHUNK
    assert chunk_size_for(0, 2) == 1

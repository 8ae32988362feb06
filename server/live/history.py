"""Bounded histories for the live view: curves that cover the whole run and a head trail.

Both are appended to once per control step by the training worker, so ``append`` must cost a few
microseconds; both hold a fixed amount of memory however long the run is. They are display aids:
the complete record is metrics.csv.
"""

from __future__ import annotations

import numpy as np


class DownsampledHistory:
    """Rows of ``n_columns`` floats covering the whole run in at most ``max_points`` rows.

    Every ``stride``-th appended row is kept. When the buffer is full, every other kept row is dropped
    and the stride doubles, so the history always spans the run from its start with an even spacing.
    The most recent row is always available as :attr:`latest` (the curves end at "now").
    """

    def __init__(self, n_columns: int, max_points: int = 800) -> None:
        if max_points < 4 or max_points % 2:
            raise ValueError(f"max_points must be an even number >= 4, got {max_points}")
        self.n_columns = n_columns
        self.max_points = max_points
        self._rows = np.zeros((max_points, n_columns))
        self._n = 0
        self.stride = 1
        self._count = 0
        self.latest: tuple[float, ...] | None = None

    def __len__(self) -> int:
        return self._n

    def clear(self) -> None:
        self._n = 0
        self.stride = 1
        self._count = 0
        self.latest = None

    def append(self, row: tuple[float, ...]) -> None:
        """Add one row (a tuple of ``n_columns`` floats)."""
        self.latest = row
        if self._count % self.stride == 0:
            if self._n == self.max_points:
                half = self.max_points // 2
                self._rows[:half] = self._rows[0 : self.max_points : 2]
                self._n = half
                self.stride *= 2
            if self._count % self.stride == 0:
                self._rows[self._n] = row
                self._n += 1
        self._count += 1

    def columns(self, include_latest: bool = True) -> tuple[np.ndarray, ...]:
        """The kept rows as one array per column (copies), optionally ending with :attr:`latest`."""
        rows = self._rows[: self._n]
        if include_latest and self.latest is not None:
            last = np.asarray(self.latest, dtype=float)
            if self._n == 0 or not np.array_equal(rows[-1], last):
                rows = np.vstack((rows, last))
        return tuple(np.ascontiguousarray(rows[:, i]) for i in range(self.n_columns))


class TrailBuffer:
    """The head's path as points at least ``spacing_m`` apart, split in fixed-size chunks.

    Full chunks never change again, so a viewer receives each one once; only the current (open) chunk
    is resent (a few times a second), and small chunks keep that cheap for the server and for the
    browser, which rebuilds the chunk's geometry each time. At most
    ``max_chunks`` chunks are kept, the oldest dropped first: the trail is bounded to about
    ``spacing_m * chunk_size * max_chunks`` metres of path (200 m by default).
    """

    def __init__(self, spacing_m: float = 0.05, chunk_size: int = 50, max_chunks: int = 80) -> None:
        self.spacing_m = spacing_m
        self.chunk_size = chunk_size
        self.max_chunks = max_chunks
        self.clear()

    def clear(self) -> None:
        self.first_chunk_index = 0
        """Index (counting from the start of the run) of the oldest chunk still kept."""
        self._chunks: list[list[tuple[float, float, float]]] = [[]]
        self._last: tuple[float, float] | None = None

    def append(self, x: float, y: float, friction: float) -> bool:
        """Add the head position (m) if it is far enough from the last point; True if it was added."""
        if self._last is not None:
            dx = x - self._last[0]
            dy = y - self._last[1]
            if dx * dx + dy * dy < self.spacing_m * self.spacing_m:
                return False
        point = (x, y, friction)
        current = self._chunks[-1]
        current.append(point)
        self._last = (x, y)
        if len(current) >= self.chunk_size:
            # The next chunk starts at this chunk's last point so the line has no gap.
            self._chunks.append([point])
            if len(self._chunks) > self.max_chunks:
                self._chunks.pop(0)
                self.first_chunk_index += 1
        return True

    @property
    def n_chunks(self) -> int:
        return len(self._chunks)

    def chunk(self, index: int) -> np.ndarray:
        """Chunk ``index`` (absolute, see :attr:`first_chunk_index`) as an array (n, 3): x, y, friction."""
        points = self._chunks[index - self.first_chunk_index]
        return np.array(points, dtype=float).reshape(-1, 3)

    @property
    def last_chunk_index(self) -> int:
        return self.first_chunk_index + len(self._chunks) - 1

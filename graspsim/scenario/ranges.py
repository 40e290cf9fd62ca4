"""Lazy sweep values: ``start, stop, steps`` as a sequence that computes value k from k.

A ``[[sweep.parameters]]`` range of a billion steps holds three numbers, not
a billion floats: :class:`LinearRange` gives ``len``, indexing, slicing and
iteration, each value computed on demand exactly as ``numpy.linspace(start,
stop, steps)[k]`` computes it (``k * step + start`` in float64 with ``step =
(stop - start) / (steps - 1)``, the last value ``stop`` exactly), so lazy and
eager sweeps give the same numbers bit for bit.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from dataclasses import dataclass


@dataclass(frozen=True, eq=False)
class LinearRange(Sequence):
    """``steps`` evenly spaced values from ``start`` to ``stop`` (both included), computed on demand."""

    start: float
    stop: float
    steps: int

    def __len__(self) -> int:
        return self.steps

    def _at(self, k: int) -> float:
        start, stop, n = float(self.start), float(self.stop), self.steps
        if n == 1:
            return start
        if k == n - 1:
            return stop
        div = n - 1
        delta = stop - start
        step = delta / div
        if step == 0:  # numpy's branch for a step that underflows
            return (float(k) / div) * delta + start
        return float(k) * step + start

    def __getitem__(self, index):
        if isinstance(index, slice):
            return tuple(self._at(k) for k in range(*index.indices(self.steps)))
        k = int(index)
        if k < 0:
            k += self.steps
        if not 0 <= k < self.steps:
            raise IndexError(f"sweep value index {index} out of range for {self.steps} steps")
        return self._at(k)

    def __iter__(self) -> Iterator[float]:
        return (self._at(k) for k in range(self.steps))

    def __eq__(self, other) -> bool:
        if isinstance(other, LinearRange):
            return (self.start, self.stop, self.steps) == (other.start, other.stop, other.steps)
        if isinstance(other, Sequence) and not isinstance(other, str):
            return len(other) == self.steps and all(a == b for a, b in zip(self, other))
        return NotImplemented

    def __hash__(self) -> int:
        return hash((LinearRange, float(self.start), float(self.stop), self.steps))

    def __repr__(self) -> str:
        return f"LinearRange(start={self.start!r}, stop={self.stop!r}, steps={self.steps})"

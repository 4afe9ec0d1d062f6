"""Named blocks of a flat vector, declared once and laid end to end: the planner's decision and
parameter vectors (:mod:`slung.planner.layout`) and the model parameters ``theta``
(:func:`slung.model.system.parameter_blocks`) are each one :class:`Blocks`."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np


@dataclass(frozen=True)
class Block:
    """``size`` consecutive entries of a vector from ``start``, read as an array of ``shape``."""

    name: str
    start: int
    shape: tuple[int, ...]

    @property
    def size(self) -> int:
        return int(np.prod(self.shape, dtype=int))

    @property
    def stop(self) -> int:
        return self.start + self.size

    @property
    def slice(self) -> slice:
        return slice(self.start, self.stop)

    def view(self, vector: Any) -> Any:
        """The block of ``vector`` (numpy: a reshaped view; CasADi: the flat slice)."""
        if isinstance(vector, np.ndarray):
            return vector[self.slice].reshape(self.shape)
        return vector[self.start: self.stop]

    def offset(self, *index: int) -> int:
        """Where the sub-array ``block[index]`` (leading indices) starts in the vector."""
        inner = int(np.prod(self.shape[len(index):], dtype=int))
        lead = int(np.ravel_multi_index(index, self.shape[: len(index)])) if index else 0
        return self.start + lead * inner

    def indices(self, *index: int) -> np.ndarray:
        """Positions in the vector of the sub-array ``block[index]`` (flat, in order)."""
        first = self.offset(*index)
        return np.arange(first, first + int(np.prod(self.shape[len(index):], dtype=int)))

    def at(self, vector: Any, *index: int) -> Any:
        """The sub-array ``block[index]`` of ``vector`` (numpy: a view of its shape; CasADi: the
        flat slice), e.g. ``states.at(w, k)`` the state of node k."""
        if isinstance(vector, np.ndarray):
            return self.view(vector)[index]
        first = self.offset(*index)
        return vector[first: first + int(np.prod(self.shape[len(index):], dtype=int))]

    def item(self, vector: Any) -> Any:
        """The one entry of a block of size 1 (a CasADi scalar, a float)."""
        if self.size != 1:
            raise ValueError(f"block {self.name!r} has {self.size} entries, not one")
        return vector[self.start]


class Blocks:
    """Named blocks laid end to end (``blocks.states``, ``blocks["states"]``, ``blocks.size``)."""

    def __init__(self, *entries: tuple[str, tuple[int, ...]]) -> None:
        self._blocks: dict[str, Block] = {}
        at = 0
        for name, shape in entries:
            block = Block(name, at, tuple(int(s) for s in shape))
            self._blocks[name] = block
            at = block.stop
        self.size = at

    def __getattr__(self, name: str) -> Block:
        try:
            return self.__dict__["_blocks"][name]
        except KeyError:
            raise AttributeError(name) from None

    def __getitem__(self, name: str) -> Block:
        return self._blocks[name]

    def names(self) -> list[str]:
        return list(self._blocks)

    def pack(self, **values: Any) -> np.ndarray:
        """One vector from every block's values (each flattened; all blocks required)."""
        missing = set(self._blocks) - set(values)
        if missing or set(values) - set(self._blocks):
            raise KeyError(f"pack needs exactly the blocks {self.names()}, got {sorted(values)}")
        out = np.empty(self.size)
        for name, block in self._blocks.items():
            out[block.slice] = np.asarray(values[name], float).reshape(-1)
        return out

"""``ParamLayout``: the OCP's parameter vector as named blocks (one NLP for every scenario;
what changes from step to step is a parameter)."""

from __future__ import annotations

import casadi as ca
import numpy as np


class ParamLayout:
    """Named blocks of the parameter vector; the host fills them by name."""

    def __init__(self) -> None:
        self.blocks: dict[str, tuple[slice, tuple[int, ...]]] = {}
        self.size = 0

    def add(self, name: str, *shape: int) -> None:
        n = int(np.prod(shape))
        self.blocks[name] = (slice(self.size, self.size + n), shape)
        self.size += n

    def symbol(self, p: ca.SX, name: str) -> ca.SX:
        """Row-major view of block ``name`` as an SX matrix (or vector)."""
        sl, shape = self.blocks[name]
        flat = p[sl]
        if len(shape) == 1:
            return flat
        rows, cols = shape[0], int(np.prod(shape[1:]))
        return ca.reshape(flat, cols, rows).T

    def pack(self, values: dict[str, np.ndarray]) -> np.ndarray:
        out = np.zeros(self.size)
        for name, (sl, shape) in self.blocks.items():
            if name not in values:
                raise KeyError(f"parameter block '{name}' missing")
            v = np.asarray(values[name], dtype=float)
            if v.shape != shape:
                raise ValueError(f"parameter block '{name}': shape {v.shape}, expected {shape}")
            out[sl] = v.ravel()
        return out

"""``grid(width, height)``: the env's rectangular grid as a road network.

Node ``y * width + x`` is the cell (x, y) at coordinates (x, y); each cell has an edge of one step to each
of its four neighbours, both ways, so the travel times are the Manhattan distances."""

from __future__ import annotations

from typing import Any

import numpy as np

from masp.core.validation import fail, integer, is_int

from .network import NODES, RoadNetwork


class GridNetwork(RoadNetwork):
    """The ``width`` x ``height`` grid; ``cell_of`` and ``node_of`` turn node ids into cells and back."""

    def __init__(self, width: int, height: int) -> None:
        integer("width", width, 1, NODES)
        integer("height", height, 1, NODES)
        if width * height > NODES.value:
            fail("width * height", f"at most {NODES.value} (masp's limit on {NODES.counts})", width * height)
        self.width, self.height = int(width), int(height)
        node = np.arange(width * height).reshape(height, width)
        across = (node[:, :-1].ravel(), node[:, 1:].ravel())  # (x, y) -> (x + 1, y)
        up = (node[:-1, :].ravel(), node[1:, :].ravel())  # (x, y) -> (x, y + 1)
        sources = np.concatenate([across[0], across[1], up[0], up[1]])
        targets = np.concatenate([across[1], across[0], up[1], up[0]])
        y, x = np.divmod(np.arange(width * height), width)
        super().__init__(np.stack([x, y], axis=1), sources, targets, np.ones(len(sources), np.int32))

    def cell_of(self, node: Any) -> tuple[int, int]:
        """The (x, y) cell of ``node``."""
        y, x = divmod(self.check_node(node, "node"), self.width)
        return x, y

    def node_of(self, cell: Any) -> int:
        """The node of the (x, y) ``cell``."""
        if not (
            isinstance(cell, tuple | list | np.ndarray)
            and len(cell) == 2
            and all(is_int(c) for c in cell)
            and 0 <= cell[0] < self.width
            and 0 <= cell[1] < self.height
        ):
            shown = tuple(cell) if isinstance(cell, list | np.ndarray) else cell
            fail("cell", f"an (x, y) pair of integers in [0, {self.width - 1}] x [0, {self.height - 1}]", shown)
        return int(cell[1]) * self.width + int(cell[0])

    def __repr__(self) -> str:
        return f"GridNetwork({self.width} x {self.height})"


def grid(width: int, height: int) -> GridNetwork:
    """The ``width`` x ``height`` grid as a road network (``grid(10, 10)``: the paper's grid)."""
    return GridNetwork(width, height)

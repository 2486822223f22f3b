"""The paper's discretised interpretation of a state and its fitness terms (section 2.3, Eqs. 1-3).

A state becomes an integer matrix of object codes (index + 1, 0 for empty) sampled at cell
centres; ``Phi1`` compares it with the goal's matrix, ``Phi2`` sums the objects' distances from
their goals, ``Phi12 = g1 * Phi1 + g2 * Phi2``. The grid, the coverage rule, why numpy and not
pillow, and the other readings of the paper: docs/planners.md, "The raster and Φ".
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from rearrange.geometry import Body
from rearrange.scene import Scene

#: Cells along the longer workspace side (section 2.3: "usually 200 x 200 pixels").
DEFAULT_CELLS = 200
#: Weight of ``Phi1`` in ``Phi12`` (Eq. 3).
G1 = 1.5
#: Weight of ``Phi2`` in ``Phi12`` (Eq. 3).
G2 = 1.0

IntMatrix = NDArray[np.int32]
FlatCells = NDArray[np.intp]
PoseLike = NDArray[np.float64] | tuple[float, ...]


@dataclass(frozen=True)
class Grid:
    """A raster over the workspace: ``rows x cols`` square cells of side ``cell``."""

    xmin: float
    ymin: float
    cell: float
    rows: int
    cols: int

    @classmethod
    def for_scene(cls, scene: Scene, cells: int = DEFAULT_CELLS) -> Grid:
        """The grid with ``cells`` cells along the longer side of ``scene``'s workspace."""
        if cells < 1:
            raise ValueError("cells must be >= 1")
        w = scene.workspace
        cell = max(w.width, w.height) / cells
        # The 1e-9 keeps a side that is an exact multiple of the cell from gaining a column.
        cols = max(1, math.ceil(w.width / cell - 1e-9))
        rows = max(1, math.ceil(w.height / cell - 1e-9))
        return cls(w.xmin, w.ymin, cell, rows, cols)

    @property
    def shape(self) -> tuple[int, int]:
        """``(rows, cols)``."""
        return (self.rows, self.cols)

    def empty(self) -> IntMatrix:
        """An all-zero matrix of this grid."""
        return np.zeros(self.shape, dtype=np.int32)

    def cells(self, outline: NDArray[np.float64]) -> FlatCells:
        """Flat indices (``i * cols + j``) of the cells whose centre lies inside ``outline``.

        ``outline`` is an ``(m, 2)`` polygon. Cells off the grid are left out.
        """
        # Work in cell units, relative to the centre of the bounding window's first cell.
        u_all = (outline[:, 0] - self.xmin) / self.cell - 0.5
        v_all = (outline[:, 1] - self.ymin) / self.cell - 0.5
        j0 = max(0, math.ceil(float(u_all.min())))
        j1 = min(self.cols - 1, math.floor(float(u_all.max())))
        i0 = max(0, math.ceil(float(v_all.min())))
        i1 = min(self.rows - 1, math.floor(float(v_all.max())))
        nr, nc = i1 - i0 + 1, j1 - j0 + 1
        if nr <= 0 or nc <= 0:
            return np.zeros(0, dtype=np.intp)
        u, v = u_all - j0, v_all - i0
        u2, v2 = np.concatenate((u[1:], u[:1])), np.concatenate((v[1:], v[:1]))
        rows = np.arange(nr)
        # Half-open rule: an edge crosses scan line r when exactly one end lies above it.
        e, r = np.nonzero((v[:, None] > rows) != (v2[:, None] > rows))
        xi = u[e] + (r - v[e]) / (v2[e] - v[e]) * (u2[e] - u[e])
        # A centre j lies left of a crossing when j < xi; first such "not left" index:
        c = np.clip(np.ceil(xi).astype(np.intp), 0, nc)
        toggles = np.bincount(r * (nc + 1) + c, minlength=nr * (nc + 1)).reshape(nr, nc + 1)
        # Inside when an odd number of crossings lies to the right: suffix sums per scan line.
        right = np.cumsum(toggles[:, ::-1], axis=1)[:, ::-1][:, 1:]
        ii, jj = np.nonzero(right & 1)
        return (ii + i0) * self.cols + (jj + j0)


def footprint_cells(grid: Grid, body: Body, pose: PoseLike) -> FlatCells:
    """Flat indices of the cells ``body`` covers at ``pose`` (x, y, theta)."""
    return grid.cells(body.outline(float(pose[0]), float(pose[1]), float(pose[2])))


def rasterize(
    grid: Grid, bodies: tuple[Body, ...], poses: NDArray[np.float64]
) -> IntMatrix:
    """The matrix of a state: object ``k`` at ``poses[k]`` paints code ``k + 1`` (section 2.3)."""
    out = grid.empty()
    flat = out.reshape(-1)
    for k, body in enumerate(bodies):
        flat[footprint_cells(grid, body, poses[k])] = k + 1
    return out


def penalty(p: NDArray[np.integer], k: NDArray[np.integer]) -> NDArray[np.int64]:
    """Eq. 1's ``a`` per cell: 4 for two different objects, 1 when one side is empty, 0 if equal."""
    p = np.asarray(p)
    k = np.asarray(k)
    both = (p != 0) & (k != 0)
    return np.where(p == k, 0, np.where(both, 4, 1)).astype(np.int64)


def phi1(p: NDArray[np.integer], k: NDArray[np.integer]) -> int:
    """Eq. 1: the summed cell penalties between the state matrix ``p`` and the goal matrix ``k``."""
    return int(penalty(p, k).sum())


def phi2(poses: NDArray[np.float64], goals: NDArray[np.float64]) -> float:
    """Eq. 2: the summed Euclidean distances of every object's position from its goal position."""
    d = np.asarray(poses, dtype=float)[:, :2] - np.asarray(goals, dtype=float)[:, :2]
    return float(np.hypot(d[:, 0], d[:, 1]).sum())


def phi12(phi_1: float, phi_2: float, g1: float = G1, g2: float = G2) -> float:
    """Eq. 3: ``g1 * Phi1 + g2 * Phi2``."""
    return g1 * phi_1 + g2 * phi_2


class Raster:
    """The matrix ``P`` of a changing state against the fixed goal matrix ``K``, kept incrementally.

    Each object's painted cells are remembered, so a move repaints only the cells it leaves and
    the cells it covers, and :meth:`delta` prices a proposed move without painting it. Mutable,
    like a :class:`~rearrange.geometry.Layout`; :meth:`copy` shares everything immutable.
    """

    __slots__ = ("_cells", "_k", "_p", "bodies", "dist", "g1", "g2", "goal_cells", "goals",
                 "grid", "phi1")

    def __init__(
        self,
        scene: Scene,
        poses: NDArray[np.float64] | None = None,
        cells: int = DEFAULT_CELLS,
        g1: float = G1,
        g2: float = G2,
    ):
        self.grid = Grid.for_scene(scene, cells)
        self.bodies = scene.bodies
        self.goals = scene.goals
        self.g1, self.g2 = float(g1), float(g2)
        self.goal_cells = [footprint_cells(self.grid, b, self.goals[k])
                           for k, b in enumerate(self.bodies)]
        self._k = self.grid.empty().reshape(-1)
        for k, c in enumerate(self.goal_cells):
            self._k[c] = k + 1
        start = scene.starts if poses is None else np.asarray(poses, dtype=float)
        self._p = self.grid.empty().reshape(-1)
        self._cells: list[FlatCells] = []
        for k, b in enumerate(self.bodies):
            c = footprint_cells(self.grid, b, start[k])
            self._p[c] = k + 1
            self._cells.append(c)
        self.phi1 = phi1(self._p, self._k)
        d = start[:, :2] - self.goals[:, :2]
        self.dist = np.hypot(d[:, 0], d[:, 1])

    @property
    def matrix(self) -> IntMatrix:
        """``P``: the current state's matrix (a view; do not modify)."""
        return self._p.reshape(self.grid.shape)

    @property
    def goal_matrix(self) -> IntMatrix:
        """``K``: the goal state's matrix (a view; do not modify)."""
        return self._k.reshape(self.grid.shape)

    @property
    def phi2(self) -> float:
        """Eq. 2 of the current state."""
        return float(self.dist.sum())

    @property
    def phi12(self) -> float:
        """Eq. 3 of the current state."""
        return self.g1 * self.phi1 + self.g2 * self.phi2

    def cells(self, k: int, pose: PoseLike) -> FlatCells:
        """Cells object ``k`` would cover at ``pose``."""
        return footprint_cells(self.grid, self.bodies[k], pose)

    def _share(self, k: int, cells: FlatCells) -> int:
        """``Phi1`` that object ``k`` adds by covering ``cells`` that were empty in ``P``."""
        kk = self._k[cells]
        empty = int(np.count_nonzero(kk == 0))
        own = int(np.count_nonzero(kk == k + 1))
        # Per cell: 0 -> 1 over an empty goal cell, 1 -> 0 over its own, 1 -> 4 over another's.
        return empty - own + 3 * (len(kk) - empty - own)

    def _phi1_delta(self, k: int, new: FlatCells) -> int:
        code = k + 1
        old = self._cells[k]
        # Only cells that still hold the code are the object's: in an invalid state the footprint
        # painted last owns a shared cell (docs/planners.md, "The raster and Φ").
        leave = -self._share(k, old[self._p[old] == code])
        pn = self._p[new]
        busy = (pn != 0) & (pn != code)  # cells of another object: only in invalid states
        if not busy.any():
            return leave + self._share(k, new)
        kn = self._k[new]
        pn = np.where(pn == code, 0, pn)  # the object has left those cells first
        return leave + int(penalty(np.full_like(kn, code), kn).sum() - penalty(pn, kn).sum())

    def delta(
        self, k: int, pose: PoseLike, cells: FlatCells | None = None
    ) -> float:
        """Change of ``Phi12`` if object ``k`` moved to ``pose`` (``cells`` may be precomputed)."""
        new = self.cells(k, pose) if cells is None else cells
        d1 = self._phi1_delta(k, new)
        dist = math.hypot(float(pose[0]) - self.goals[k, 0], float(pose[1]) - self.goals[k, 1])
        return self.g1 * d1 + self.g2 * (dist - float(self.dist[k]))

    def move(
        self, k: int, pose: PoseLike, cells: FlatCells | None = None
    ) -> None:
        """Move object ``k`` to ``pose``: repaint its old and new cells, update the terms."""
        new = self.cells(k, pose) if cells is None else cells
        self.phi1 += self._phi1_delta(k, new)
        code = k + 1
        old = self._cells[k]
        self._p[old[self._p[old] == code]] = 0
        self._p[new] = code
        self._cells[k] = new
        self.dist[k] = math.hypot(float(pose[0]) - self.goals[k, 0],
                                  float(pose[1]) - self.goals[k, 1])

    def copy(self) -> Raster:
        """An independent copy (cell arrays are never modified in place, so they are shared)."""
        new = Raster.__new__(Raster)
        new.grid, new.bodies, new.goals = self.grid, self.bodies, self.goals
        new.g1, new.g2 = self.g1, self.g2
        new.goal_cells, new._k = self.goal_cells, self._k
        new._p = self._p.copy()
        new._cells = list(self._cells)
        new.phi1 = self.phi1
        new.dist = self.dist.copy()
        return new

    @property
    def base(self) -> float:
        """``g1 * |K != 0|``: the part of ``Phi12`` that no object's pose changes."""
        return self.g1 * int(np.count_nonzero(self._k))

    def term(self, k: int, pose: PoseLike) -> float:
        """Object ``k``'s own share of ``Phi12`` at ``pose``, for states without shared cells.

        In such a state ``Phi12 = base + sum_k term(k, pose_k)``: a cell covered by ``k`` costs
        1 over an empty goal cell, 0 over its own and 4 over another's; every goal cell that no
        object covers costs 1, counted in :attr:`base` minus the goal cells the objects cover.
        So per covered cell ``k`` adds 1, -1 or 3, plus ``g2`` times its distance to the goal.
        """
        share = self._share(k, self.cells(k, pose))
        dist = math.hypot(float(pose[0]) - self.goals[k, 0], float(pose[1]) - self.goals[k, 1])
        return self.g1 * share + self.g2 * dist

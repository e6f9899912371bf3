"""Host-side bounding volume hierarchy: a binned SAH build in vectorised numpy, flattened depth-first.

The build is breadth-wise: every node of one tree level is split at once, with the triangles of the
level held in one array sorted by node, so each level costs a handful of O(T) numpy passes
(``reduceat``, ``bincount``, ``minimum.at``) instead of a Python loop over nodes. A 1M-triangle mesh
builds in a few seconds on two cores (see ``benchmarks/raycast.py``).

Splits are chosen by the surface area heuristic over ``bins`` centroid bins per axis (Wald 2007, "On
fast construction of SAH-based bounding volume hierarchies"). A node becomes a leaf when it holds at
most ``max_leaf_size`` triangles, or when splitting costs more than intersecting (only allowed below
``max_leaf_size``, so leaves never exceed it). Nodes whose centroids coincide, or that sit at
``max_depth``, are split at the median of their triangle list, which keeps the depth bounded and so
the traversal stack of the device code (``nbvtai.sim.raycast``) finite.

The result, :class:`BVH`, is flattened in depth-first order: an inner node's left child is the next
node, its right child is stored explicitly; a leaf holds a contiguous range of the triangles in leaf
order, and ``triangle_order`` maps that order back to the mesh's triangle indices.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

MAX_LEAF_SIZE = 4
"""At most this many triangles in a leaf."""
MAX_DEPTH = 48
"""Deepest level; below it nodes are split at the median. The device traversal stack is sized from it."""
TRAVERSAL_COST = 1.0
"""Cost of visiting an inner node, relative to one ray-triangle test (SAH)."""


@dataclass
class BVH:
    """A flattened BVH over one mesh's triangles, in depth-first order.

    Node ``n`` is a leaf when ``count[n] > 0``; it then holds the leaf-order triangles
    ``first[n] .. first[n] + count[n] - 1``. Otherwise its children are ``n + 1`` and ``first[n]``.
    """

    bounds_min: np.ndarray
    """(M, 3) float32 lower corner of each node's box, metres."""
    bounds_max: np.ndarray
    """(M, 3) float32 upper corner of each node's box, metres."""
    first: np.ndarray
    """(M,) int32: right child (inner node) or first leaf-order triangle (leaf)."""
    count: np.ndarray
    """(M,) int32: triangles in the leaf, 0 for an inner node."""
    triangle_order: np.ndarray
    """(T,) int32: mesh triangle index of each leaf-order triangle."""
    depth: int
    """Levels below the root (0 for a single leaf)."""

    @property
    def num_nodes(self) -> int:
        return int(self.first.shape[0])

    @property
    def num_triangles(self) -> int:
        return int(self.triangle_order.shape[0])

    @property
    def nbytes(self) -> int:
        """Host bytes of the node arrays and the triangle order."""
        return int(
            self.bounds_min.nbytes
            + self.bounds_max.nbytes
            + self.first.nbytes
            + self.count.nbytes
            + self.triangle_order.nbytes
        )


def _segment_starts(sorted_keys: np.ndarray) -> np.ndarray:
    """Start index of every run of equal values in a sorted key array (non-empty)."""
    return np.flatnonzero(np.concatenate(([True], sorted_keys[1:] != sorted_keys[:-1])))


_BIN_STEPS = (4, 8, 16, 32, 64)
"""Bin counts for node size classes: nodes of up to 4 b triangles use b bins (capped by ``bins``)."""


def _sah_sweep(
    columns: np.ndarray,
    seg: np.ndarray,
    counts: np.ndarray,
    cmin: np.ndarray,
    cmax: np.ndarray,
    bins: int,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Best binned-SAH split of each node along its longest centroid axis (Wald 2007).

    Args:
        columns: (9, E) float32, each element's box (min xyz, max xyz) and centroid, metres.
        seg: (E,) node of each element, in 0 .. len(counts) - 1.
        counts: (nodes,) elements per node.
        cmin, cmax: (nodes, 3) centroid bounds per node.
        bins: bins along the axis.

    Returns:
        Per node: the cost A_L N_L + A_R N_R of the best split (inf when every centroid falls in one bin),
        its axis, and the last bin on the left side; per element: its bin along its node's axis.
    """
    num_nodes = counts.size
    cextent = cmax - cmin
    axis = np.argmax(cextent, axis=1)
    nodes = np.arange(num_nodes)
    extent = cextent[nodes, axis]
    scale = np.where(extent > 0, bins / np.where(extent > 0, extent, 1.0), 0.0).astype(np.float32)
    offset = cmin[nodes, axis].astype(np.float32)
    coordinate = columns[6 + axis[seg], np.arange(seg.size)]
    bin_index = np.clip((coordinate - offset[seg]) * scale[seg], 0, bins - 1).astype(np.int64)
    # Bin arrays are bin-major (bins, nodes), so the sweeps along the bins run over contiguous rows.
    key = bin_index * num_nodes + seg
    bin_count = np.bincount(key, minlength=num_nodes * bins).reshape(bins, num_nodes)
    left_count = np.cumsum(bin_count[:-1], axis=0)
    right_count = counts[None, :] - left_count
    left_extent, right_extent = [], []
    for c in range(3):  # 1-D ufunc.at takes numpy's fast path; the 2-D form does not
        bin_min = np.full(num_nodes * bins, np.inf, dtype=np.float32)
        bin_max = np.full(num_nodes * bins, -np.inf, dtype=np.float32)
        np.minimum.at(bin_min, key, columns[c])
        np.maximum.at(bin_max, key, columns[3 + c])
        bin_min = bin_min.reshape(bins, num_nodes)
        bin_max = bin_max.reshape(bins, num_nodes)
        left_extent.append(np.maximum.accumulate(bin_max[:-1]) - np.minimum.accumulate(bin_min[:-1]))
        right_extent.append(np.maximum.accumulate(bin_max[:0:-1])[::-1] - np.minimum.accumulate(bin_min[:0:-1])[::-1])
    with np.errstate(invalid="ignore", over="ignore"):
        ex, ey, ez = left_extent
        cost = (ex * ey + ey * ez + ez * ex) * left_count
        ex, ey, ez = right_extent
        cost += (ex * ey + ey * ez + ez * ex) * right_count
    cost[(left_count == 0) | (right_count == 0)] = np.inf
    best_bin = np.argmin(cost, axis=0)
    return cost[best_bin, nodes], axis, best_bin, bin_index


def build_bvh(
    triangle_vertices: np.ndarray,
    max_leaf_size: int = MAX_LEAF_SIZE,
    bins: int = 16,
    max_depth: int = MAX_DEPTH,
    sah_leaves: bool = False,
) -> BVH:
    """Build a binned-SAH BVH over triangles given by their corners.

    Args:
        triangle_vertices: (T, 3, 3) corner positions in metres (``Mesh.triangle_vertices()``), T >= 1.
        max_leaf_size: at most this many triangles per leaf.
        bins: centroid bins per axis for the SAH sweep.
        max_depth: levels below which nodes are split at the median instead of by SAH.
        sah_leaves: let the SAH split nodes of up to ``max_leaf_size`` triangles further when that is
            cheaper; False makes every such node a leaf (fewer, fuller leaves; faster build).

    Returns:
        The flattened :class:`BVH`; its boxes are exact float32 bounds of the float32 corners.
    """
    corners = np.asarray(triangle_vertices, dtype=np.float32)
    if corners.ndim != 3 or corners.shape[1:] != (3, 3) or corners.shape[0] == 0:
        raise ValueError(f"triangle_vertices must have shape (T, 3, 3) with T >= 1, got {corners.shape}")
    if not np.all(np.isfinite(corners)):
        raise ValueError("triangle_vertices contain NaN or infinite coordinates")
    if max_leaf_size < 1 or bins < 2:
        raise ValueError(f"need max_leaf_size >= 1 and bins >= 2, got {max_leaf_size} and {bins}")
    num_triangles = corners.shape[0]
    lo_all = corners.min(axis=1)
    hi_all = corners.max(axis=1)
    centroid_all = (0.5 * (lo_all.astype(np.float64) + hi_all)).astype(np.float32)
    # Boxes and centroids travel with the working set, in its order, as contiguous rows (9, n): the
    # per-level partition permutes them locally, which is far cheaper than gathering by triangle index.
    columns = np.ascontiguousarray(np.concatenate([lo_all, hi_all, centroid_all], axis=1).T)

    # Per-level working set: the triangles of not-yet-final nodes, sorted (contiguous) by node.
    tri = np.arange(num_triangles, dtype=np.int64)
    seg = np.zeros(num_triangles, dtype=np.int64)  # index into this level's node list
    level_node_ids = np.zeros(1, dtype=np.int64)  # breadth-first ids of this level's nodes

    # Breadth-first node records, filled level by level.
    bfs_min: list[np.ndarray] = []
    bfs_max: list[np.ndarray] = []
    bfs_left: list[np.ndarray] = []  # left child's bfs id, -1 for a leaf
    bfs_right: list[np.ndarray] = []
    bfs_count: list[np.ndarray] = []
    leaf_tri: list[np.ndarray] = []  # triangles of leaves, with the bfs id of their leaf
    leaf_of_tri: list[np.ndarray] = []
    next_id = 1
    depth = 0

    while tri.size:
        starts = _segment_starts(seg)
        num_nodes = starts.size
        counts = np.diff(np.append(starts, tri.size))
        node_min = np.minimum.reduceat(columns[0:3], starts, axis=1).T
        node_max = np.maximum.reduceat(columns[3:6], starts, axis=1).T
        cmin = np.minimum.reduceat(columns[6:9], starts, axis=1).T.astype(np.float64)
        cmax = np.maximum.reduceat(columns[6:9], starts, axis=1).T.astype(np.float64)
        node_extent = (node_max - node_min).astype(np.float64)
        node_area = node_extent[:, 0] * node_extent[:, 1] + node_extent[:, 1] * node_extent[:, 2]
        node_area += node_extent[:, 2] * node_extent[:, 0]

        # Nodes small enough for a leaf become leaves unless the SAH is asked whether to split them.
        forced_leaf = (counts <= 1) | ((counts <= max_leaf_size) & (not sah_leaves))
        # Small nodes get fewer bins: the sweep costs O(nodes x bins), and near the leaves nodes are
        # many and small, so 16 bins there would cost far more than the triangles themselves.
        best_cost = np.full(num_nodes, np.inf, dtype=np.float32)
        best_axis = np.zeros(num_nodes, dtype=np.int64)
        best_bin = np.zeros(num_nodes, dtype=np.int64)
        bin_index = np.zeros(tri.size, dtype=np.int64)
        group_of_node = np.digitize(counts, [4 * b for b in _BIN_STEPS if b < bins])
        group_of_node[forced_leaf] = -1
        for group in np.unique(group_of_node[group_of_node >= 0]):
            nodes = np.flatnonzero(group_of_node == group)
            local = np.full(num_nodes, -1, dtype=np.int64)
            local[nodes] = np.arange(nodes.size)
            elements = np.flatnonzero(local[seg] >= 0)
            whole = elements.size == tri.size
            cost, axis, k, index = _sah_sweep(
                columns if whole else columns[:, elements],
                seg if whole else local[seg[elements]],
                counts[nodes],
                cmin[nodes],
                cmax[nodes],
                min(bins, _BIN_STEPS[group]),
            )
            best_cost[nodes], best_axis[nodes], best_bin[nodes] = cost, axis, k
            bin_index[elements] = index

        with np.errstate(invalid="ignore", divide="ignore"):
            split_cost = TRAVERSAL_COST + best_cost / np.where(node_area > 0, node_area, 1.0)
        # SAH leaf test (Wald 2007): stop when intersecting all triangles is cheaper than splitting.
        is_leaf = forced_leaf | ((counts <= max_leaf_size) & ((split_cost >= counts) | ~np.isfinite(best_cost)))
        median = ~is_leaf & (~np.isfinite(best_cost) | (depth >= max_depth))

        # Children: ids are handed out in node order, left before right.
        inner = np.flatnonzero(~is_leaf)
        left_id = np.full(num_nodes, -1, dtype=np.int64)
        right_id = np.full(num_nodes, -1, dtype=np.int64)
        left_id[inner] = next_id + 2 * np.arange(inner.size)
        right_id[inner] = left_id[inner] + 1
        next_id += 2 * inner.size
        bfs_min.append(node_min)
        bfs_max.append(node_max)
        bfs_left.append(left_id)
        bfs_right.append(right_id)
        bfs_count.append(np.where(is_leaf, counts, 0))

        elem_leaf = is_leaf[seg]
        leaf_tri.append(tri[elem_leaf])
        leaf_of_tri.append(level_node_ids[seg[elem_leaf]])

        # Partition every inner node's triangles: SAH side, or the first half of the list (median).
        keep = np.flatnonzero(~elem_leaf)
        if keep.size == 0:
            break
        seg = seg[keep]
        goes_left = bin_index[keep] <= best_bin[seg]
        if median.any():
            in_median = median[seg]
            rank = keep[in_median] - starts[seg[in_median]]
            goes_left[in_median] = rank < counts[seg[in_median]] // 2
        # A stable partition inside each node by prefix sums (no sort): left side first, then right,
        # so the next level's nodes are contiguous and ordered as their ids (left, right per parent).
        inner_rank = np.cumsum(~is_leaf) - 1  # index of each inner node among the inner nodes
        start_of = np.zeros(num_nodes, dtype=np.int64)
        start_of[inner] = np.concatenate(([0], np.cumsum(counts[inner])[:-1]))
        node_start = start_of[seg]
        left_total = np.bincount(seg, weights=goes_left, minlength=num_nodes).astype(np.int64)
        left_before = np.cumsum(goes_left) - goes_left  # lefts before this element, level-wide
        left_rank = left_before - left_before[node_start]
        local_rank = np.arange(keep.size) - node_start
        new_pos = node_start + np.where(goes_left, left_rank, left_total[seg] + local_rank - left_rank)
        # One gather per array: source index of every new position.
        source = np.empty_like(keep)
        source[new_pos] = keep
        tri = tri[source]
        columns = columns[:, source]
        new_seg = np.empty_like(seg)
        new_seg[new_pos] = 2 * inner_rank[seg] + (~goes_left)
        seg = new_seg
        level_node_ids = np.stack([left_id[inner], right_id[inner]], axis=1).reshape(-1)
        depth += 1

    node_min = np.concatenate(bfs_min)
    node_max = np.concatenate(bfs_max)
    left = np.concatenate(bfs_left)
    right = np.concatenate(bfs_right)
    count = np.concatenate(bfs_count)
    num_nodes = node_min.shape[0]
    levels = np.cumsum([0] + [len(x) for x in bfs_min])

    # Depth-first order: subtree sizes bottom-up, then index(left) = index(parent) + 1 and
    # index(right) = index(parent) + 1 + size(left), top-down, one level at a time.
    size = np.ones(num_nodes, dtype=np.int64)
    for lv in range(len(bfs_min) - 1, -1, -1):
        ids = np.arange(levels[lv], levels[lv + 1])
        ids = ids[left[ids] >= 0]
        size[ids] = 1 + size[left[ids]] + size[right[ids]]
    dfs = np.zeros(num_nodes, dtype=np.int64)
    for lv in range(len(bfs_min)):
        ids = np.arange(levels[lv], levels[lv + 1])
        ids = ids[left[ids] >= 0]
        dfs[left[ids]] = dfs[ids] + 1
        dfs[right[ids]] = dfs[ids] + 1 + size[left[ids]]

    # Triangles in leaf order: leaves sorted by depth-first index.
    leaf_tri_all = np.concatenate(leaf_tri)
    leaf_dfs = dfs[np.concatenate(leaf_of_tri)]
    order = np.argsort(leaf_dfs, kind="stable")
    triangle_order = leaf_tri_all[order].astype(np.int32)

    out_min = np.empty((num_nodes, 3), dtype=np.float32)
    out_max = np.empty((num_nodes, 3), dtype=np.float32)
    out_first = np.empty(num_nodes, dtype=np.int32)
    out_count = np.empty(num_nodes, dtype=np.int32)
    out_min[dfs] = node_min
    out_max[dfs] = node_max
    out_count[dfs] = count
    is_leaf_dfs = out_count > 0
    leaf_first = np.cumsum(np.where(is_leaf_dfs, out_count, 0)) - out_count
    out_first[:] = leaf_first
    inner_ids = np.flatnonzero(left >= 0)
    out_first[dfs[inner_ids]] = dfs[right[inner_ids]]
    return BVH(
        bounds_min=out_min,
        bounds_max=out_max,
        first=out_first,
        count=out_count,
        triangle_order=triangle_order,
        depth=len(bfs_min) - 1,
    )


def check_bvh(bvh: BVH, triangle_vertices: np.ndarray) -> None:
    """Raise AssertionError unless ``bvh`` is a valid BVH of ``triangle_vertices`` (T, 3, 3).

    Checks: every triangle lies in exactly one leaf; leaves are contiguous and in depth-first order;
    each node's box contains its children's boxes and its triangles; leaves hold at most
    ``MAX_LEAF_SIZE`` triangles; every node is reachable from the root exactly once.
    """
    corners = np.asarray(triangle_vertices, dtype=np.float32)
    num_triangles = corners.shape[0]
    order = bvh.triangle_order
    assert order.shape == (num_triangles,), "triangle_order has the wrong length"
    assert np.array_equal(np.sort(order), np.arange(num_triangles)), "a triangle is missing or repeated"
    leaf = bvh.count > 0
    assert bvh.count.max() <= MAX_LEAF_SIZE, "a leaf holds too many triangles"
    leaf_first = bvh.first[leaf]
    leaf_count = bvh.count[leaf]
    assert leaf_first[0] == 0 and np.array_equal(leaf_first[1:], np.cumsum(leaf_count)[:-1]), (
        "leaves are not contiguous in depth-first order"
    )
    assert leaf_count.sum() == num_triangles, "leaf ranges do not cover the triangles"
    # Leaf boxes contain their triangles.
    leaf_ids = np.repeat(np.flatnonzero(leaf), leaf_count)
    tri_lo = corners[order].min(axis=1)
    tri_hi = corners[order].max(axis=1)
    assert np.all(bvh.bounds_min[leaf_ids] <= tri_lo) and np.all(bvh.bounds_max[leaf_ids] >= tri_hi), (
        "a leaf box does not contain its triangles"
    )
    # Inner boxes contain both children; the children indices form a tree over all nodes.
    inner = np.flatnonzero(~leaf)
    left, right = inner + 1, bvh.first[inner].astype(np.int64)
    assert np.all(right > left) and np.all(right < bvh.num_nodes), "a right child index is out of range"
    children = np.concatenate([left, right])
    assert np.array_equal(np.sort(children), np.arange(1, bvh.num_nodes)), "a node has no parent or two"
    for child in (left, right):
        assert np.all(bvh.bounds_min[inner] <= bvh.bounds_min[child]), "a child box sticks out of its parent"
        assert np.all(bvh.bounds_max[inner] >= bvh.bounds_max[child]), "a child box sticks out of its parent"

"""Vectorised forward passes for neat-python feed-forward genomes.

``compile_genome`` turns one genome into topologically ordered layers, each one matrix
product over every row of the dataset (used to predict with the champion);
``evaluate_population`` evaluates a whole population at once as one graph (the fitness
function).  Both follow ``neat.nn.FeedForwardNetwork``: only enabled connections count,
a node without incoming connections outputs ``activation(bias)``, and a node's value is
``activation(bias + response * sum(w * x))`` with neat-python's activation constants.
They equal its ``activate`` to ~1e-14 (the sums are merely added in another order).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


def sigmoid(z: FloatArray) -> FloatArray:
    """neat-python's sigmoid: ``1 / (1 + exp(-5z))`` with ``5z`` clamped to [-60, 60].

    (Computed as ``1 / (1 + exp(clamp(-5z)))``: ``-clamp(5z) == clamp(-5z)`` exactly.)
    """
    out = np.array(z, dtype=np.float64)
    _sigmoid_in_place(out)
    return out


def _sigmoid_in_place(z: FloatArray) -> None:
    """:func:`sigmoid`, overwriting ``z``."""
    z *= -5.0
    np.clip(z, -60.0, 60.0, out=z)
    np.exp(z, out=z)
    z += 1.0
    np.reciprocal(z, out=z)


def _tanh(z: FloatArray) -> FloatArray:
    return np.tanh(np.clip(2.5 * z, -60.0, 60.0))


def _relu(z: FloatArray) -> FloatArray:
    return np.where(z > 0.0, z, 0.0)


def _identity(z: FloatArray) -> FloatArray:
    return z


def _clamped(z: FloatArray) -> FloatArray:
    return np.clip(z, -1.0, 1.0)


# neat-python's activation functions, vectorised (its activations.py, same constants).
ACTIVATIONS: dict[str, Callable[[FloatArray], FloatArray]] = {
    "sigmoid": sigmoid,
    "tanh": _tanh,
    "relu": _relu,
    "identity": _identity,
    "clamped": _clamped,
}


@dataclass(frozen=True)
class Layer:
    """Nodes that depend only on the inputs and on earlier layers."""

    fan_in: int  # reads the first fan_in columns of the value matrix
    weights: FloatArray  # (fan_in, width)
    bias: FloatArray  # (width,)
    response: FloatArray  # (width,)
    activation: str


@dataclass(frozen=True)
class LayeredNetwork:
    """A genome compiled to matrix layers; ``activate`` evaluates many rows at once."""

    n_inputs: int
    layers: tuple[Layer, ...]
    output_columns: tuple[int, ...]  # value-matrix column of each output node

    @property
    def n_columns(self) -> int:
        return self.n_inputs + sum(layer.weights.shape[1] for layer in self.layers)

    def activate(self, X: FloatArray) -> FloatArray:
        """Outputs for every row of ``X`` (rows, n_inputs): an array (rows, n_outputs)."""
        X = np.asarray(X, dtype=np.float64)
        if X.ndim != 2 or X.shape[1] != self.n_inputs:
            raise ValueError(f"expected an array of shape (rows, {self.n_inputs}), got {X.shape}")
        values = np.empty((X.shape[0], self.n_columns))
        values[:, : self.n_inputs] = X
        column = self.n_inputs
        for layer in self.layers:
            width = layer.weights.shape[1]
            z = values[:, : layer.fan_in] @ layer.weights
            values[:, column : column + width] = ACTIVATIONS[layer.activation](
                layer.bias + layer.response * z
            )
            column += width
        return values[:, list(self.output_columns)]


def _incoming(genome: Any) -> dict[int, list[tuple[int, float]]]:
    incoming: dict[int, list[tuple[int, float]]] = {}
    for (source, target), gene in genome.connections.items():
        if gene.enabled:
            incoming.setdefault(target, []).append((source, gene.weight))
    return incoming


def _depths(
    incoming: dict[int, list[tuple[int, float]]], inputs: set[int], outputs: Sequence[int]
) -> dict[int, int]:
    """Depth of every node the outputs need (inputs 0; a node 1 + its deepest source)."""
    depth: dict[int, int] = dict.fromkeys(inputs, 0)
    on_path: set[int] = set()
    for output in outputs:
        stack = [output]
        while stack:
            node = stack[-1]
            if node in depth:
                stack.pop()
                continue
            pending = [s for s, _ in incoming.get(node, ()) if s not in depth]
            if pending:
                if node in on_path:
                    raise ValueError(f"genome has a cycle through node {node}")
                on_path.add(node)
                stack.extend(pending)
                continue
            on_path.discard(node)
            depth[node] = 1 + max((depth[s] for s, _ in incoming.get(node, ())), default=0)
            stack.pop()
    return depth


def compile_genome(genome: Any, genome_config: Any) -> LayeredNetwork:
    """Compile a feed-forward neat-python genome (e.g. ``DefaultGenome``) to layers."""
    input_keys: list[int] = genome_config.input_keys
    output_keys: list[int] = genome_config.output_keys
    incoming = _incoming(genome)
    depth = _depths(incoming, set(input_keys), output_keys)
    n_inputs = len(input_keys)
    column = {key: i for i, key in enumerate(input_keys)}
    by_depth: dict[int, list[int]] = {}
    for node, d in depth.items():
        if d > 0:
            by_depth.setdefault(d, []).append(node)
    layers: list[Layer] = []
    for d in sorted(by_depth):
        nodes = sorted(by_depth[d])
        # Nodes of one layer may use different activations; split into one layer each.
        for activation in sorted({genome.nodes[n].activation for n in nodes}):
            group = [n for n in nodes if genome.nodes[n].activation == activation]
            fan_in = len(column)
            if activation not in ACTIVATIONS:
                raise NotImplementedError(f"activation {activation!r} is not vectorised")
            rows: list[int] = []
            cols: list[int] = []
            values: list[float] = []
            for j, node in enumerate(group):
                gene = genome.nodes[node]
                if gene.aggregation != "sum":
                    raise NotImplementedError(f"aggregation {gene.aggregation!r} is not vectorised")
                for source, weight in incoming.get(node, ()):
                    rows.append(column[source])
                    cols.append(j)
                    values.append(weight)
            weights = np.zeros((fan_in, len(group)))
            weights[rows, cols] = values  # (source, target) pairs are unique
            layers.append(
                Layer(
                    fan_in=fan_in,
                    weights=weights,
                    bias=np.array([genome.nodes[n].bias for n in group], dtype=np.float64),
                    response=np.array([genome.nodes[n].response for n in group], dtype=np.float64),
                    activation=activation,
                )
            )
            for node in group:
                column[node] = len(column)
    return LayeredNetwork(
        n_inputs=n_inputs,
        layers=tuple(layers),
        output_columns=tuple(column[k] for k in output_keys),
    )


GENOMES_PER_PASS = 100  # ~1.5x faster than one pass over 500 genomes (cache)
BLOCKS_ABOVE = 2048  # rows; on more, each pass runs on blocks of ROWS_PER_BLOCK rows (cache)
ROWS_PER_BLOCK = 256


@dataclass
class _PopulationGraph:
    """Every genome's nodes and enabled connections, numbered into one graph."""

    bias: list[float]
    response: list[float]
    activation: list[str]
    outputs: list[int]  # node of each genome's first output
    input_edges: tuple[list[int], list[int], list[float]]  # (input column, node, weight)
    node_edges: tuple[list[int], list[int], list[float]]  # (node, node, weight)
    n_inputs: int


def _population_graph(genomes: list[Any], genome_config: Any) -> _PopulationGraph:
    inputs = {key: i for i, key in enumerate(genome_config.input_keys)}
    output = genome_config.output_keys[0]
    graph = _PopulationGraph([], [], [], [], ([], [], []), ([], [], []), len(inputs))
    in_src, in_dst, in_w = graph.input_edges
    node_src, node_dst, node_w = graph.node_edges
    for genome in genomes:
        ids: dict[int, int] = {}
        for key, node in genome.nodes.items():
            if node.aggregation != "sum":
                raise NotImplementedError(f"aggregation {node.aggregation!r} is not vectorised")
            ids[key] = len(graph.bias)
            graph.bias.append(node.bias)
            graph.response.append(node.response)
            graph.activation.append(node.activation)
        graph.outputs.append(ids[output])
        for (source, target), gene in genome.connections.items():
            if not gene.enabled:
                continue
            column = inputs.get(source)
            if column is None:
                node_src.append(ids[source])
                node_dst.append(ids[target])
                node_w.append(gene.weight)
            else:
                in_src.append(column)
                in_dst.append(ids[target])
                in_w.append(gene.weight)
    return graph


def _levels(n_nodes: int, sources: NDArray[np.intp], targets: NDArray[np.intp]) -> NDArray[np.intp]:
    """Longest-path depth of every node (1 = reads only inputs, or nothing)."""
    level = np.ones(n_nodes, dtype=np.intp)
    for _ in range(n_nodes + 1):
        relaxed = level.copy()
        np.maximum.at(relaxed, targets, level[sources] + 1)
        if np.array_equal(relaxed, level):
            return level
        level = relaxed
    raise ValueError("a genome has a cycle")


def evaluate_population(
    genomes: Iterable[Any], genome_config: Any, X: FloatArray, *, n_jobs: int = 1
) -> FloatArray:
    """First output of every genome on every row: an array (n_genomes, rows).

    The whole population is evaluated as one graph: every node reading the inputs gets
    its input sum from one matrix product ``X @ W`` over all genomes at once; then, depth
    by depth, the sums over links from hidden nodes are added and the nodes activated.
    Nodes the outputs do not need are computed too, which cannot change an output.
    Genomes go in passes of ``GENOMES_PER_PASS`` so the value matrix stays in cache; on
    more than ``BLOCKS_ABOVE`` rows each pass's plan (its numbered graph) is built once
    and run on blocks of rows, for the same reason, and sums the links between nodes rank
    by rank (:meth:`_Plan.run`: equal to the single pass up to rounding, ~1e-14); up to
    ``BLOCKS_ABOVE`` rows (the paper's sizes) it is the single pass, bit for bit.
    ``n_jobs`` threads run the passes (numpy releases the GIL in the products and the
    activations); every pass is computed the same way whatever ``n_jobs`` is.  The
    products are small: run it with BLAS limited to one thread
    (``threadpoolctl.threadpool_limits(1, "blas")``, as ``NEATClassifier.fit`` does).
    """
    X = np.asarray(X, dtype=np.float64)
    genomes = list(genomes)
    X_t = np.ascontiguousarray(X.T)  # keeps OpenBLAS on its fast path for the small product
    blocks = [X_t]
    by_rank = X.shape[0] > BLOCKS_ABOVE
    if by_rank:
        blocks = [
            np.ascontiguousarray(X_t[:, i : i + ROWS_PER_BLOCK])
            for i in range(0, X.shape[0], ROWS_PER_BLOCK)
        ]
    starts = range(0, len(genomes), GENOMES_PER_PASS)
    if not genomes:
        return np.empty((0, X.shape[0]))
    out = np.empty((len(genomes), X.shape[0]))

    def one_pass(first: int) -> None:
        plan = _plan(_population_graph(genomes[first : first + GENOMES_PER_PASS], genome_config))
        column = 0
        for block in blocks:
            width = block.shape[1]
            rows = slice(column, column + width)
            out[first : first + plan.n_genomes, rows] = plan.run(block, by_rank=by_rank)
            column += width

    if n_jobs > 1 and len(starts) > 1:
        with ThreadPoolExecutor(min(n_jobs, len(starts))) as pool:
            list(pool.map(one_pass, starts))
    else:
        for first in starts:
            one_pass(first)
    return out


@dataclass(frozen=True)
class _Plan:
    """A population graph numbered by depth, ready to run on any block of rows."""

    n_genomes: int
    input_weights: FloatArray  # (n_nodes, n_inputs)
    bounds: NDArray[np.intp]  # node rows of each depth: bounds[d]..bounds[d + 1]
    sources: NDArray[np.intp]  # links between nodes, sorted by target
    targets: NDArray[np.intp]
    link_weights: FloatArray  # (n_links, 1)
    link_bounds: NDArray[np.intp]  # links into each depth
    links: tuple[_Links, ...]  # the same links into each depth, grouped by rank
    bias: FloatArray  # (n_nodes, 1)
    response: FloatArray  # (n_nodes, 1)
    activation: NDArray[np.str_]
    outputs: NDArray[np.intp]  # node row of each genome's output

    def run(self, X_t: FloatArray, *, by_rank: bool = False) -> FloatArray:
        """Every genome's output on the rows of ``X_t`` (n_inputs, rows): (n_genomes, rows).

        ``by_rank`` sums each node's links from hidden nodes rank by rank (the k-th links
        of all nodes at once), ~3x faster on many rows than ``np.add.reduceat`` and equal
        to it up to the order of the additions (~1e-14).
        """
        # values[node] is one contiguous row; it holds the node's input sum until activated.
        values = self.input_weights @ X_t
        for depth in range(len(self.bounds) - 1):
            start, stop = self.bounds[depth], self.bounds[depth + 1]
            z = values[start:stop]  # a view: activated in place
            if by_rank:
                self._add_links_by_rank(values, z, self.links[depth])
            else:
                self._add_links(values, z, depth)
            z *= self.response[start:stop]
            z += self.bias[start:stop]
            names = self.activation[start:stop]
            if (names == "sigmoid").all():
                _sigmoid_in_place(z)
                continue
            for name in np.unique(names):
                if name not in ACTIVATIONS:
                    raise NotImplementedError(f"activation {name!r} is not vectorised")
                rows = np.flatnonzero(names == name)
                z[rows] = ACTIVATIONS[name](z[rows])
        return values[self.outputs]

    def _add_links(self, values: FloatArray, z: FloatArray, depth: int) -> None:
        first, last = self.link_bounds[depth], self.link_bounds[depth + 1]
        if last > first:
            linked = self.targets[first:last]
            contributions = values[self.sources[first:last]] * self.link_weights[first:last]
            starts = np.flatnonzero(np.r_[True, linked[1:] != linked[:-1]])
            rows = linked[starts] - self.bounds[depth]
            z[rows] += np.add.reduceat(contributions, starts, axis=0)

    @staticmethod
    def _add_links_by_rank(values: FloatArray, z: FloatArray, links: _Links) -> None:
        if links.ranks:
            _, sources, weights = links.ranks[0]
            sums = values[sources] * weights
            for slots, sources, weights in links.ranks[1:]:
                sums[slots] += values[sources] * weights
            z[links.rows] += sums


@dataclass(frozen=True)
class _Links:
    """The links into one depth's nodes, grouped by their rank among a target's links."""

    rows: NDArray[np.intp]  # the targets (rows within the depth) that have links, ascending
    # per rank k: (which targets have a k-th link, its source nodes, its weights (n, 1))
    ranks: tuple[tuple[NDArray[np.intp], NDArray[np.intp], FloatArray], ...]


def _depth_links(
    sources: NDArray[np.intp], targets: NDArray[np.intp], weights: FloatArray, start: int
) -> _Links:
    """Links sorted by target (stably) into the nodes of a depth starting at row ``start``."""
    if targets.size == 0:
        return _Links(np.empty(0, dtype=np.intp), ())
    rows, first, counts = np.unique(targets, return_index=True, return_counts=True)
    group = np.repeat(np.arange(rows.size), counts)
    rank = np.arange(targets.size) - first[group]
    ranks = []
    for k in range(int(counts.max())):
        mine = np.flatnonzero(rank == k)
        ranks.append((group[mine], sources[mine], weights[mine]))
    return _Links((rows - start).astype(np.intp), tuple(ranks))


def _plan(graph: _PopulationGraph) -> _Plan:
    n_nodes = len(graph.bias)
    sources = np.asarray(graph.node_edges[0], dtype=np.intp)
    targets = np.asarray(graph.node_edges[1], dtype=np.intp)
    level = _levels(n_nodes, sources, targets)
    # Renumber nodes by depth, so that each depth is a contiguous block of rows.
    by_level = np.argsort(level, kind="stable")
    position = np.empty(n_nodes, dtype=np.intp)
    position[by_level] = np.arange(n_nodes)
    n_levels = int(level.max(initial=1))
    bounds = np.searchsorted(level[by_level], np.arange(1, n_levels + 2))

    in_src, in_dst, in_w = graph.input_edges
    weights = np.zeros((n_nodes, graph.n_inputs))
    weights[position[np.asarray(in_dst, dtype=np.intp)], in_src] = in_w  # pairs are unique

    sources, targets = position[sources], position[targets]
    order = np.argsort(targets, kind="stable")
    sources, targets = sources[order], targets[order]
    link_weights = np.asarray(graph.node_edges[2], dtype=np.float64)[order, None]
    link_bounds = np.searchsorted(targets, bounds)
    links = tuple(
        _depth_links(
            sources[link_bounds[d] : link_bounds[d + 1]],
            targets[link_bounds[d] : link_bounds[d + 1]],
            link_weights[link_bounds[d] : link_bounds[d + 1]],
            int(bounds[d]),
        )
        for d in range(n_levels)
    )
    return _Plan(
        n_genomes=len(graph.outputs),
        input_weights=weights,
        bounds=bounds,
        sources=sources,
        targets=targets,
        link_weights=link_weights,
        link_bounds=link_bounds,
        links=links,
        bias=np.asarray(graph.bias, dtype=np.float64)[by_level, None],
        response=np.asarray(graph.response, dtype=np.float64)[by_level, None],
        activation=np.asarray(graph.activation)[by_level],
        outputs=position[graph.outputs],
    )

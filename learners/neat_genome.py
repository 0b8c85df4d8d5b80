"""ANJI's genome on neat-python 2.0: small-weight connection deletion, homologous starts.

The paper's runs used ANJI, whose connection-removal mutation deletes the connections of
smallest weight.  ``ANJIGenome`` keeps neat-python's ``DefaultGenome`` (with
``DefaultNodeGene``/``DefaultConnectionGene``) and changes five things, each documented on
its method: deletion, the numbering of starting hidden nodes, a crossover without
redundant cycle tests, an inlined weight mutation (same random draws, ~3x faster), and
ANJI's compatibility distance for speciation.
"""

from __future__ import annotations

import random
from itertools import count
from typing import Any, TextIO

from neat.genes import DefaultConnectionGene
from neat.genome import DefaultGenome

REMOVE_CONNECTION_MAX_WEIGHT = 100.0  # Table 2: only connections with |w| below may be deleted


def _new_connection(key: tuple[int, int], innovation: int) -> Any:
    """``DefaultConnectionGene(key, innovation=...)`` without its argument asserts (hot path)."""
    gene = DefaultConnectionGene.__new__(DefaultConnectionGene)
    gene.key = key
    gene.innovation = innovation
    return gene


def _crossover_connection(cg1: Any, cg2: Any) -> Any:
    """``BaseGene.crossover`` for two ``DefaultConnectionGene``s, with the same draws."""
    child = _new_connection(cg1.key, cg1.innovation)
    child.weight = cg1.weight if random.random() > 0.5 else cg2.weight
    child.enabled = cg1.enabled if random.random() > 0.5 else cg2.enabled
    # NEAT's rule: a gene disabled in either parent is disabled in the child with p = 0.75.
    if (not cg1.enabled or not cg2.enabled) and random.random() < 0.75:
        child.enabled = False
    return child


def _copy_connection(cg: Any) -> Any:
    child = _new_connection(cg.key, cg.innovation)
    child.weight = cg.weight
    child.enabled = cg.enabled
    return child


class ANJIGenome(DefaultGenome):
    """A ``DefaultGenome`` whose connection deletion follows ANJI.

    ANJI deletes the connections with the *smallest* weights, assuming they matter least,
    and never one whose weight reaches "remove connection max weight".  neat-python's own
    ``mutate_delete_connection`` picks uniformly.  After a deletion, hidden nodes left with
    no connection gene at all are removed (ANJI's prune mutation); that never changes the
    network's output.
    """

    @classmethod
    def parse_config(cls, param_dict: dict[str, Any]) -> Any:
        max_weight = float(param_dict.pop("conn_delete_max_weight", REMOVE_CONNECTION_MAX_WEIGHT))
        config = super().parse_config(param_dict)
        config.conn_delete_max_weight = max_weight
        return config

    @classmethod
    def write_config(cls, f: TextIO, config: Any) -> None:
        super().write_config(f, config)
        f.write(f"conn_delete_max_weight = {config.conn_delete_max_weight}\n")

    def configure_new(self, config: Any) -> None:
        """A starting genome whose hidden nodes are numbered like every other one's.

        neat-python numbers the ``num_hidden`` starting nodes from one shared counter, so
        no two starting genomes share a hidden node or a hidden connection: each becomes
        its own species and never reproduces.  ANJI clones its first population from one
        chromosome; here every starting genome uses the keys right after the outputs.
        """
        n_outputs = len(config.output_keys)
        config.node_indexer = count(n_outputs)
        super().configure_new(config)
        config.node_indexer = count(n_outputs + config.num_hidden)

    def configure_crossover(self, genome1: Any, genome2: Any, config: Any) -> None:
        """neat-python's crossover, without its cycle test on every inherited gene.

        Genes are lined up by innovation number; matching genes inherit attributes from
        either parent, all others come from the fitter parent.  The child's connections are
        therefore a subset of the fitter parent's, which is acyclic, so neat-python's
        ``creates_cycle`` call per gene (quadratic in genome size) never rejects one.
        """
        if genome1.fitness > genome2.fitness:
            parent1, parent2 = genome1, genome2
        else:
            parent1, parent2 = genome2, genome1
        by_innovation = {cg.innovation: cg for cg in parent2.connections.values()}
        for key, cg1 in parent1.connections.items():
            cg2 = by_innovation.get(cg1.innovation)
            if cg2 is not None and cg2.key == key:
                self.connections[key] = _crossover_connection(cg1, cg2)
            else:
                self.connections[key] = _copy_connection(cg1)
        for key, ng1 in parent1.nodes.items():
            ng2 = parent2.nodes.get(key)
            self.nodes[key] = ng1.copy() if ng2 is None else ng1.crossover(ng2)

    def mutate(self, config: Any) -> None:
        """neat-python's mutation (no single-structural mode) with ANJI's deletion."""
        if config.single_structural_mutation:
            raise ValueError("ANJIGenome does not support single_structural_mutation")
        if random.random() < config.node_add_prob:
            self.mutate_add_node(config)
        if random.random() < config.node_delete_prob:
            self.mutate_delete_node(config)
        if random.random() < config.conn_add_prob:
            self.mutate_add_connection(config)
        if random.random() < config.conn_delete_prob:
            self.delete_smallest_connection(config.conn_delete_max_weight)
            self.prune_unconnected_hidden(config.output_keys)
        self._mutate_connections(config)
        for ng in self.nodes.values():
            ng.mutate(config)

    def _mutate_connections(self, config: Any) -> None:
        """``DefaultConnectionGene.mutate`` for every connection, inlined (same draws)."""
        weight_attribute, enabled_attribute = DefaultConnectionGene._gene_attributes
        rate, power = config.weight_mutate_rate, config.weight_mutate_power
        replace = rate + config.weight_replace_rate
        low, high = config.weight_min_value, config.weight_max_value
        toggle_on = config.enabled_mutate_rate + config.enabled_rate_to_true_add
        toggle_off = config.enabled_mutate_rate + config.enabled_rate_to_false_add
        for cg in self.connections.values():
            r = random.random()
            if r < rate:
                cg.weight = max(min(cg.weight + random.gauss(0.0, power), high), low)
            elif r < replace:
                cg.weight = weight_attribute.init_value(config)
            if toggle_on > 0.0 or toggle_off > 0.0:
                cg.enabled = enabled_attribute.mutate_value(cg.enabled, config)

    def distance(self, other: Any, config: Any) -> float:
        """ANJI's compatibility distance (its ``ChromosomeMaterial.distance``).

        ``mismatched / N + c * mean |value difference of common genes|`` where genes are
        nodes and connections, a gene's value is its weight (a node's: its bias, the weight
        of its link to an always-on input), ``N`` is the larger genome's gene count plus
        the input nodes ANJI also counts, the mismatch coefficient is
        ``compatibility_disjoint_coefficient`` (ANJI's excess and disjoint, both 1.0) and
        ``c`` is ``compatibility_weight_coefficient`` (ANJI's common coefficient, 0.04).
        neat-python's own distance averages nodes and connections separately and adds the
        two, so one new hidden node in a small genome alone exceeds a 0.2 threshold.
        """
        common = 0
        diff = 0.0
        for key, cg in self.connections.items():
            og = other.connections.get(key)
            if og is not None:
                common += 1
                diff += abs(cg.weight - og.weight)
        for key, ng in self.nodes.items():
            on = other.nodes.get(key)
            if on is not None:
                common += 1
                diff += abs(ng.bias - on.bias)
        own = len(self.connections) + len(self.nodes)
        theirs = len(other.connections) + len(other.nodes)
        largest = max(own, theirs) + config.num_inputs
        mean_diff = diff / common if common else 0.0
        return float(
            config.compatibility_disjoint_coefficient * (own + theirs - 2 * common) / largest
            + config.compatibility_weight_coefficient * mean_diff
        )

    def delete_smallest_connection(self, max_weight: float) -> tuple[int, int] | None:
        """Delete the enabled connection of smallest |weight| below ``max_weight``.

        Disabled genes do not act (ANJI has none), so deleting one would not simplify the
        network.  Returns the deleted key, or None when no connection qualifies.
        """
        candidates = [
            (abs(cg.weight), key)
            for key, cg in self.connections.items()
            if cg.enabled and abs(cg.weight) < max_weight
        ]
        if not candidates:
            return None
        _, key = min(candidates)
        del self.connections[key]
        return key

    def prune_unconnected_hidden(self, output_keys: list[int]) -> None:
        """Remove hidden nodes that no connection gene touches."""
        touched = {k for key in self.connections for k in key}
        for node in [n for n in self.nodes if n not in output_keys and n not in touched]:
            del self.nodes[node]

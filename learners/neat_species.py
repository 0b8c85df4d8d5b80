"""neat-python's speciation with ANJI's genome distance computed by numpy.

``DefaultSpeciesSet.speciate`` computes population x species distances in pure Python,
which with the paper's threshold (0.2, many species) took ~90 % of a run.
``VectorisedSpeciesSet`` keeps its algorithm and ordering exactly (existing species pick
the closest genome as their new representative, then genomes in ascending key order join
the closest species below the threshold or found a new one) and computes each
representative's distances (:meth:`ANJIGenome.distance`) to all genomes in one numpy pass.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from neat.species import DefaultSpeciesSet, Species
from numpy.typing import NDArray


class GenomeDistances:
    """:meth:`ANJIGenome.distance` among many genomes, by numpy.

    Node and connection genes share one table aligned by gene key (a node's key is an int,
    a connection's a pair), holding each gene's value: a connection's weight or a node's
    bias.  Arrays are (genes, genomes), so a representative's genes are whole rows.
    """

    def __init__(self, genomes: list[Any], genome_config: Any):
        self.mismatch_coefficient = genome_config.compatibility_disjoint_coefficient
        self.weight_coefficient = genome_config.compatibility_weight_coefficient
        self.n_inputs = genome_config.num_inputs
        index: dict[Any, int] = {}
        rows: list[int] = []
        cols: list[int] = []
        values: list[float] = []
        for c, genome in enumerate(genomes):
            for key, gene in genome.connections.items():
                rows.append(index.setdefault(key, len(index)))
                cols.append(c)
                values.append(gene.weight)
            for key, gene in genome.nodes.items():
                rows.append(index.setdefault(key, len(index)))
                cols.append(c)
                values.append(gene.bias)
        shape = (len(index), len(genomes))
        self.present = np.zeros(shape, dtype=bool)
        self.present[rows, cols] = True
        self.values = np.zeros(shape)
        self.values[rows, cols] = values
        self.size = self.present.sum(axis=0).astype(np.float64)

    def from_row(self, column: int, upto: int) -> NDArray[np.float64]:
        """Distances of genome ``column`` to genomes ``0 .. upto-1``."""
        genes = np.flatnonzero(self.present[:, column])
        if len(genes) == self.present.shape[0]:  # every gene: slices, not gathered copies
            match, values = self.present[:, :upto], self.values[:, :upto]
        else:
            match, values = self.present[genes, :upto], self.values[genes, :upto]
        own = self.values[genes, column : column + 1]
        diff = np.einsum("kn,kn->n", np.abs(values - own), match)
        common = match.sum(axis=0).astype(np.float64)
        mean_diff = np.divide(diff, common, out=np.zeros_like(diff), where=common > 0)
        mismatched = self.size[:upto] + self.size[column] - 2.0 * common
        largest = np.maximum(self.size[:upto], self.size[column]) + self.n_inputs
        return (
            self.mismatch_coefficient * mismatched / largest + self.weight_coefficient * mean_diff
        )


class VectorisedSpeciesSet(DefaultSpeciesSet):
    """``DefaultSpeciesSet`` whose ``speciate`` computes ANJI distances with numpy."""

    def speciate(self, config: Any, population: dict[int, Any], generation: int) -> None:
        threshold = self.species_set_config.compatibility_threshold
        gids = sorted(population)
        old_sids = sorted(self.species)
        n = len(gids)
        genomes = [population[g] for g in gids]
        old_reps = [self.species[sid].representative for sid in old_sids]
        distances = GenomeDistances(genomes + old_reps, config.genome_config)

        # rep_distance[:, j]: distance of every genome to the j-th new representative.
        rep_distance = np.empty((n, len(old_sids) + n))
        rep_sids: list[int] = []
        rep_rows: list[int] = []
        unspeciated = np.ones(n, dtype=bool)
        members: dict[int, list[int]] = {}
        for k, sid in enumerate(old_sids):
            if not unspeciated.any():
                break
            d = np.where(unspeciated, distances.from_row(n + k, n), np.inf)
            i = int(np.argmin(d))  # first minimum = lowest key, as neat-python's min()
            unspeciated[i] = False
            rep_distance[:, len(rep_sids)] = distances.from_row(i, n)
            rep_sids.append(sid)
            rep_rows.append(i)
            members[sid] = [gids[i]]

        for i in (int(j) for j in np.flatnonzero(unspeciated)):
            to_reps = rep_distance[i, : len(rep_sids)]
            close = to_reps < threshold
            if close.any():
                sid = rep_sids[int(np.argmin(np.where(close, to_reps, np.inf)))]
                members[sid].append(gids[i])
            else:
                sid = next(self.indexer)
                rep_distance[:, len(rep_sids)] = distances.from_row(i, n)
                rep_sids.append(sid)
                rep_rows.append(i)
                members[sid] = [gids[i]]

        self.genome_to_species = {}
        for sid, row in sorted(zip(rep_sids, rep_rows, strict=True)):
            species = self.species.get(sid)
            if species is None:
                species = Species(sid, generation)
                self.species[sid] = species
            for gid in members[sid]:
                self.genome_to_species[gid] = sid
            species.update(genomes[row], {gid: population[gid] for gid in members[sid]})

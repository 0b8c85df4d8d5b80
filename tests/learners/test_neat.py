"""NEAT decision maker: forward pass, ANJI genome, speciation, estimator contract, runs."""

from __future__ import annotations

import copy
import random
from itertools import count
from typing import Any

import neat
import numpy as np
import pandas as pd
import pytest
from neat.genes import DefaultConnectionGene
from neat.species import DefaultSpeciesSet
from sklearn.model_selection import StratifiedKFold, cross_val_score
from sklearn.utils.estimator_checks import parametrize_with_checks

from learners.neat_classifier import NEATClassifier, genome_size
from learners.neat_config import REGIMES, config_text, load_config, regime_settings
from learners.neat_network import compile_genome, evaluate_population
from learners.neat_species import GenomeDistances
from sim.features import FEATURE_NAMES

N_INPUTS = len(FEATURE_NAMES)


def _config(regime: str = "blended", population_size: int = 20, **genome: float) -> Any:
    config = load_config(
        config_text(
            num_inputs=N_INPUTS,
            population_size=population_size,
            regime=regime,  # type: ignore[arg-type]
            hidden_start=4,
        )
    )
    for name, value in genome.items():
        setattr(config.genome_config, name, value)
    return config


def _new_genome(config: Any, key: int = 1) -> Any:
    config.genome_config.innovation_tracker = neat.InnovationTracker()
    genome = config.genome_type(key)
    genome.configure_new(config.genome_config)
    return genome


def td_odc_data(n: int = 300, seed: int = 0) -> tuple[pd.DataFrame, np.ndarray]:
    """13 features; the label depends only on td and ODC (a linear boundary)."""
    rng = np.random.default_rng(seed)
    X = pd.DataFrame(rng.uniform(0.0, 10.0, size=(n, N_INPUTS)), columns=list(FEATURE_NAMES))
    X["td"] = rng.uniform(0.0, 30.0, n)
    X["ODC"] = rng.uniform(0.0, 20.0, n)
    y = np.where(X["td"] / 30.0 + X["ODC"] / 20.0 > 1.0, "D", "C")
    return X, y


# --- vectorised forward pass -------------------------------------------------------------


def _mutated_genomes(n: int, seed: int) -> list[tuple[Any, Any]]:
    """Genomes of every regime after many structural and weight mutations."""
    rng = random.Random(seed)
    random.seed(seed)
    out = []
    for regime in REGIMES:
        config = _config(
            regime,
            node_add_prob=0.3,
            conn_add_prob=0.5,
            conn_delete_prob=0.2,
            enabled_mutate_rate=0.1,
        )
        for k in range(n // len(REGIMES) + 1):
            genome = _new_genome(config, k)
            for _ in range(rng.randint(0, 40)):
                genome.mutate(config.genome_config)
                if rng.random() < 0.1:
                    genome.mutate_delete_node(config.genome_config)  # leaves dangling nodes
                if rng.random() < 0.1:
                    genome.mutate_delete_connection()
            out.append((genome, config))
    return out


def test_forward_pass_equals_neat_feed_forward_network_on_mutated_genomes() -> None:
    X = np.random.default_rng(1).normal(0.5, 2.0, size=(25, N_INPUTS))
    genomes = _mutated_genomes(240, seed=7)
    hidden = disabled = 0
    for genome, config in genomes:
        reference = neat.nn.FeedForwardNetwork.create(genome, config)
        expected = np.array([reference.activate(row) for row in X])
        got = compile_genome(genome, config.genome_config).activate(X)
        np.testing.assert_allclose(got, expected, rtol=0, atol=1e-9)
        hidden += len(genome.nodes) > 1
        disabled += any(not cg.enabled for cg in genome.connections.values())
    assert len(genomes) >= 200 and hidden > 100 and disabled > 100


def test_population_evaluation_equals_per_genome_networks() -> None:
    X = np.random.default_rng(2).random((30, N_INPUTS))
    config = _config("complexification", population_size=40)
    population = neat.Population(config, seed=3)
    genomes = list(population.population.values()) + [g for g, _ in _mutated_genomes(30, 4)[:10]]
    got = evaluate_population(genomes, config.genome_config, X)
    for genome, row in zip(genomes, got, strict=True):
        net = neat.nn.FeedForwardNetwork.create(genome, config)
        np.testing.assert_allclose(row, [net.activate(x)[0] for x in X], rtol=0, atol=1e-9)


# --- ANJI genome ------------------------------------------------------------------------


def test_anji_deletion_removes_the_smallest_weight_enabled_connection() -> None:
    config = _config("simplification", conn_delete_prob=1.0, weight_mutate_rate=0.0)
    genome = _new_genome(config)
    keys = sorted(genome.connections)
    for i, key in enumerate(keys):
        genome.connections[key].weight = 5.0 + i
    genome.connections[keys[3]].weight = -150.0  # above "remove connection max weight"
    genome.connections[keys[7]].weight = 0.01
    genome.connections[keys[7]].enabled = False  # disabled genes do not act
    genome.connections[keys[9]].weight = -0.2
    genome.connections[keys[11]].weight = 0.3
    genome.mutate(config.genome_config)
    assert keys[9] not in genome.connections
    assert genome.delete_smallest_connection(100.0) == keys[11]
    for cg in genome.connections.values():
        cg.weight = 150.0
    assert genome.delete_smallest_connection(100.0) is None


def test_pruning_removes_hidden_nodes_without_connections() -> None:
    config = _config("simplification")
    genome = _new_genome(config)
    hidden = [k for k in genome.nodes if k != 0]
    for key in [k for k in genome.connections if hidden[0] in k]:
        del genome.connections[key]
    genome.prune_unconnected_hidden(config.genome_config.output_keys)
    assert hidden[0] not in genome.nodes and hidden[1] in genome.nodes


def test_starting_genomes_share_their_hidden_nodes() -> None:
    config = _config("simplification", population_size=30)
    population = neat.Population(config, seed=0)
    node_sets = {frozenset(g.nodes) for g in population.population.values()}
    assert node_sets == {frozenset(range(5))}  # output 0 and hidden 1..4
    assert len(population.species.species) == 1


def test_inlined_weight_mutation_draws_like_neat_python() -> None:
    config = _config("simplification", enabled_mutate_rate=0.3)
    genome = _new_genome(config)
    twin = copy.deepcopy(genome)
    state = random.getstate()
    genome._mutate_connections(config.genome_config)
    random.setstate(state)
    for cg in twin.connections.values():
        DefaultConnectionGene.mutate(cg, config.genome_config)
    for key, cg in genome.connections.items():
        other = twin.connections[key]
        assert (cg.weight, cg.enabled) == (other.weight, other.enabled)


def test_crossover_child_has_the_fitter_parents_connections() -> None:
    config = _config("blended", node_add_prob=0.5, conn_add_prob=0.5, conn_delete_prob=0.5)
    a, b = _new_genome(config, 1), _new_genome(config, 2)
    for _ in range(10):
        a.mutate(config.genome_config)
        b.mutate(config.genome_config)
    a.fitness, b.fitness = 0.9, 0.4
    child = config.genome_type(3)
    child.configure_crossover(a, b, config.genome_config)
    assert set(child.connections) == set(a.connections) and set(child.nodes) == set(a.nodes)
    for key, cg in child.connections.items():
        other = b.connections.get(key)
        assert cg.weight in (a.connections[key].weight, getattr(other, "weight", None))


# --- speciation -------------------------------------------------------------------------


def test_vectorised_speciation_matches_neat_python() -> None:
    X = np.random.default_rng(0).random((60, N_INPUTS))
    y = X[:, 0] + X[:, 3] > 1.0
    config = _config("blended", population_size=120, enabled_mutate_rate=0.05)
    population = neat.Population(config, seed=5)
    species_set = population.species
    species_set.species_set_config.compatibility_threshold = 0.1  # more species to sort into
    for _ in range(4):
        genomes = list(population.population.values())
        outputs = evaluate_population(genomes, config.genome_config, X)
        for genome, fit in zip(genomes, ((outputs > 0.5) == y).mean(axis=1), strict=True):
            genome.fitness = float(fit)
        population.population = population.reproduction.reproduce(
            config, species_set, config.pop_size, population.generation
        )
        next_id = next(species_set.indexer)
        reference = DefaultSpeciesSet(species_set.species_set_config, species_set.reporters)
        reference.species = copy.deepcopy(species_set.species)
        reference.indexer = count(next_id)
        species_set.indexer = count(next_id)
        reference.speciate(config, population.population, population.generation)
        species_set.speciate(config, population.population, population.generation)
        assert species_set.genome_to_species == reference.genome_to_species
        assert {s: v.representative.key for s, v in species_set.species.items()} == {
            s: v.representative.key for s, v in reference.species.items()
        }
        population.generation += 1
    assert len(species_set.species) > 3


def test_vectorised_distance_equals_anji_genome_distance() -> None:
    genomes = [g for g, _ in _mutated_genomes(30, seed=11)]
    config = _config("blended")
    table = GenomeDistances(genomes, config.genome_config)
    for row, genome in enumerate(genomes):
        expected = [genome.distance(other, config.genome_config) for other in genomes]
        np.testing.assert_allclose(table.from_row(row, len(genomes)), expected, atol=1e-12)
    a, b = genomes[0], copy.deepcopy(genomes[0])
    assert a.distance(b, config.genome_config) == 0.0


# --- configuration ----------------------------------------------------------------------


def test_regimes_follow_table_3() -> None:
    rates = {
        r: (s.conn_add_prob, s.conn_delete_prob, s.node_add_prob)
        for r in REGIMES
        for s in [regime_settings(r, 5)]
    }
    assert rates == {
        "complexification": (0.03, 0.0, 0.01),
        "simplification": (0.0, 0.04, 0.0),
        "blended": (0.03, 0.02, 0.01),
    }
    assert [regime_settings(r, 5).num_hidden for r in REGIMES] == [0, 5, 3]
    genome_config = _config("simplification").genome_config
    assert genome_config.weight_mutate_rate == 0.8 and genome_config.weight_mutate_power == 1.5
    assert genome_config.conn_delete_max_weight == 100.0 and genome_config.feed_forward


# --- the estimator ----------------------------------------------------------------------


# Every check passes with tiny settings; none is skipped.  (check_array_api_input skips
# itself unless SCIPY_ARRAY_API is set, as for every estimator.)
@parametrize_with_checks([NEATClassifier(population_size=20, generations=3)])
def test_sklearn_estimator_contract(estimator: Any, check: Any) -> None:
    check(estimator)


def test_history_has_one_entry_per_generation_and_a_rising_champion() -> None:
    X, y = td_odc_data(120)
    clf = NEATClassifier(regime="complexification", population_size=40, generations=8).fit(X, y)
    assert clf.n_generations_ == len(clf.history_) == 8 and not clf.cancelled_
    assert [h["generation"] for h in clf.history_] == list(range(1, 9))
    champion = [h["champion_fitness"] for h in clf.history_]
    assert champion == sorted(champion)
    assert champion[-1] == pytest.approx(clf.champion_.fitness)
    assert clf.champion_.fitness == pytest.approx(np.mean(clf.predict(X) == y))
    assert set(clf.classes_) == {"C", "D"}
    assert clf.history_[0]["mean_genome_size"] == N_INPUTS  # minimal start: 13 connections


def test_simplification_starts_with_hidden_nodes_and_never_grows() -> None:
    X, y = td_odc_data(120)
    clf = NEATClassifier(regime="simplification", population_size=40, generations=10)
    clf.fit(X, y)
    start = N_INPUTS * 5 + 5 + N_INPUTS + 5  # full_direct with 5 hidden, plus the 5 nodes
    sizes = [h["mean_genome_size"] for h in clf.history_]
    assert sizes[0] == start and max(sizes) <= start and sizes[-1] < start
    assert genome_size(clf.champion_, [0]) <= start


def test_same_seed_same_run_and_global_random_untouched() -> None:
    X, y = td_odc_data(100)
    random.seed(123)
    state = random.getstate()
    a = NEATClassifier(regime="blended", population_size=30, generations=5, seed=4).fit(X, y)
    assert random.getstate() == state
    b = NEATClassifier(regime="blended", population_size=30, generations=5, seed=4).fit(X, y)
    c = NEATClassifier(regime="blended", population_size=30, generations=5, seed=5).fit(X, y)
    assert a.history_ == b.history_ and a.history_ != c.history_
    np.testing.assert_array_equal(a.predict_proba(X), b.predict_proba(X))


def test_should_stop_cancels_between_generations() -> None:
    X, y = td_odc_data(80)
    reports: list[tuple[int, int, float]] = []
    clf = NEATClassifier(
        population_size=20,
        generations=50,
        progress=lambda done, total, best: reports.append((done, total, best)),
        should_stop=lambda: len(reports) >= 3,
    ).fit(X, y)
    assert clf.cancelled_ and clf.n_generations_ == 3
    assert [(d, t) for d, t, _ in reports] == [(1, 50), (2, 50), (3, 50)]
    assert reports[-1][2] == clf.champion_.fitness
    assert clf.predict(X).shape == (80,)


def test_rejects_more_than_two_classes_and_bad_parameters() -> None:
    X = np.random.default_rng(0).random((30, 3))
    with pytest.raises(ValueError, match="Only binary"):
        NEATClassifier(population_size=10, generations=1).fit(X, np.arange(30) % 3)
    with pytest.raises(ValueError, match="regime"):
        NEATClassifier(regime="sideways").fit(X, np.arange(30) % 2)  # type: ignore[arg-type]


@pytest.mark.slow
def test_short_run_learns_td_and_odc() -> None:
    X, y = td_odc_data(300)
    clf = NEATClassifier(regime="complexification", population_size=100, generations=30)
    cv = StratifiedKFold(n_splits=3, shuffle=True, random_state=0)
    assert cross_val_score(clf, X, y, cv=cv).mean() >= 0.85
    assert clf.fit(X, y).score(X, y) >= 0.85

"""neat-python 2.0 configuration for the paper's NEAT runs (its Tables 2 and 3).

The paper evolved its decision maker with ANJI; this module maps ANJI's settings onto
neat-python's config keys, with :class:`ANJIGenome` (ANJI's deletion and distance) and
:class:`VectorisedSpeciesSet` (neat-python's speciation, distances by numpy).

Mapping of Table 2 (common settings):

- population 500, 150 generations: ``pop_size`` and the generation count of the run;
- weight mutation rate 0.8, stdev 1.5: ``weight_mutate_rate``/``weight_mutate_power``
  (per connection per offspring, as in ANJI); biases mutate the same way, since a bias is a
  weight from an always-on input;
- remove connection max weight 100: ``conn_delete_max_weight`` of :class:`ANJIGenome`;
- survival rate 0.2: ``survival_threshold``; elitism: ``elitism = 1`` per species plus
  ``species_elitism`` so the champion's species is never dropped as stagnant;
- speciation threshold 0.2: ``compatibility_threshold`` on ANJI's distance
  (:meth:`ANJIGenome.distance`: mismatched genes / genome size + 0.04 x mean weight
  difference of common genes, ANJI's coefficients 1.0/1.0/0.04), so 0.2 means "a fifth of
  the genes differ, or the common weights differ by 5 on average".  A population of 500
  then holds ~10-25 species.  On neat-python's own distance (node and connection parts
  averaged separately, bias differences counted again) the same 0.2 split it into ~170
  species of two or three genomes, most of them elites, and one new hidden node in a
  minimal genome alone exceeded it;
- sigmoid activation, no recurrence: ``activation_default = sigmoid``, ``feed_forward``;
- weights are bounded by ANJI's default ``weight.max``/``weight.min`` of +-500.

Table 3 (the regimes) sets ``conn_add_prob``, ``conn_delete_prob`` and ``node_add_prob``;
neat-python applies them once per offspring (ANJI applies its rates per gene).  Other
choices the paper leaves open: connections are never toggled (``enabled_mutate_rate`` 0;
ANJI has no disabled genes), node responses stay 1, stagnant species (no improvement in
20 generations) are dropped except the best two, and nodes are never deleted directly
(hidden nodes left without connections are pruned).
"""

from __future__ import annotations

import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import neat

from learners.neat_genome import REMOVE_CONNECTION_MAX_WEIGHT, ANJIGenome
from learners.neat_species import VectorisedSpeciesSet

Regime = Literal["complexification", "simplification", "blended"]
REGIMES: tuple[Regime, ...] = ("complexification", "simplification", "blended")

WEIGHT_LIMIT = 500.0  # ANJI's default weight.max (and -weight.min)


@dataclass(frozen=True)
class RegimeSettings:
    """The distinct settings of one regime (paper, Table 3) and its starting population."""

    conn_add_prob: float
    conn_delete_prob: float
    node_add_prob: float
    initial_connection: str  # neat-python's initial_connection value
    num_hidden: int


def regime_settings(regime: Regime, hidden_start: int) -> RegimeSettings:
    """Table 3's mutation rates and a starting population for ``regime``.

    Complexification starts minimal (every input wired to the output, no hidden node),
    simplification from a fully connected net with ``hidden_start`` hidden nodes, blended
    from a fully connected net with half as many hidden nodes.  (A random half of the
    connections, neat-python's ``partial_direct 0.5``, would make the starting genomes so
    unlike each other that each became a species of one and none reproduced.)
    """
    if regime == "complexification":
        return RegimeSettings(0.03, 0.0, 0.01, "full_direct", 0)
    if regime == "simplification":
        return RegimeSettings(0.0, 0.04, 0.0, "full_direct", hidden_start)
    if regime == "blended":
        return RegimeSettings(0.03, 0.02, 0.01, "full_direct", (hidden_start + 1) // 2)
    raise ValueError(f"unknown regime {regime!r}; expected one of {REGIMES}")


def config_text(
    *,
    num_inputs: int,
    population_size: int,
    regime: Regime,
    hidden_start: int,
    compatibility_threshold: float = 0.2,
    species_elitism: int = 2,
    max_stagnation: int = 20,
    enabled_mutate_rate: float = 0.0,
) -> str:
    """The neat-python config file for one run (every key spelled out, as 2.0 requires)."""
    r = regime_settings(regime, hidden_start)
    w = WEIGHT_LIMIT
    return f"""\
[NEAT]
fitness_criterion      = max
fitness_threshold      = 1.0
no_fitness_termination = True
pop_size               = {population_size}
reset_on_extinction    = True

[{ANJIGenome.__name__}]
num_inputs              = {num_inputs}
num_outputs             = 1
num_hidden              = {r.num_hidden}
feed_forward            = True
initial_connection      = {r.initial_connection}
compatibility_disjoint_coefficient = 1.0
compatibility_weight_coefficient   = 0.04
conn_add_prob           = {r.conn_add_prob}
conn_delete_prob        = {r.conn_delete_prob}
conn_delete_max_weight  = {REMOVE_CONNECTION_MAX_WEIGHT}
node_add_prob           = {r.node_add_prob}
node_delete_prob        = 0.0
single_structural_mutation = False
structural_mutation_surer  = False
activation_default      = sigmoid
activation_options      = sigmoid
activation_mutate_rate  = 0.0
aggregation_default     = sum
aggregation_options     = sum
aggregation_mutate_rate = 0.0
bias_init_mean          = 0.0
bias_init_stdev         = 1.0
bias_init_type          = gaussian
bias_max_value          = {w}
bias_min_value          = {-w}
bias_mutate_power       = 1.5
bias_mutate_rate        = 0.8
bias_replace_rate       = 0.0
response_init_mean      = 1.0
response_init_stdev     = 0.0
response_init_type      = gaussian
response_max_value      = 1.0
response_min_value      = 1.0
response_mutate_power   = 0.0
response_mutate_rate    = 0.0
response_replace_rate   = 0.0
weight_init_mean        = 0.0
weight_init_stdev       = 1.0
weight_init_type        = gaussian
weight_max_value        = {w}
weight_min_value        = {-w}
weight_mutate_power     = 1.5
weight_mutate_rate      = 0.8
weight_replace_rate     = 0.0
enabled_default         = True
enabled_mutate_rate     = {enabled_mutate_rate}
enabled_rate_to_true_add  = 0.0
enabled_rate_to_false_add = 0.0

[{VectorisedSpeciesSet.__name__}]
compatibility_threshold = {compatibility_threshold}

[DefaultStagnation]
species_fitness_func = max
max_stagnation       = {max_stagnation}
species_elitism      = {species_elitism}

[DefaultReproduction]
elitism            = 1
survival_threshold = 0.2
min_species_size   = 1
"""


def load_config(text: str) -> Any:
    """A fresh ``neat.Config`` from config text (neat-python reads only files)."""
    with tempfile.TemporaryDirectory(prefix="giveway-neat-") as tmp:
        path = Path(tmp) / "neat.ini"
        path.write_text(text)
        return neat.Config(
            ANJIGenome,
            neat.DefaultReproduction,
            VectorisedSpeciesSet,
            neat.DefaultStagnation,
            str(path),
        )

"""NEAT as a scikit-learn classifier: the paper's neuroevolved decision maker (§5).

neat-python draws all its randomness from the global ``random`` module.  ``fit`` seeds it
through ``neat.Population(config, seed=...)`` and restores the previous global state when
it returns, so code outside the fit sees no change; but anything else using ``random``
*during* a fit (another thread) would interleave with it.  Run fits in their own process
or worker when they must be reproducible.
"""

from __future__ import annotations

import random
from collections.abc import Callable
from typing import Any

import numpy as np
from neat import Population
from neat.reporting import BaseReporter
from numpy.typing import ArrayLike, NDArray
from sklearn.base import BaseEstimator, ClassifierMixin
from sklearn.preprocessing import MinMaxScaler
from sklearn.utils.multiclass import check_classification_targets, type_of_target
from sklearn.utils.validation import check_is_fitted, validate_data
from threadpoolctl import threadpool_limits

from learners.neat_config import REGIMES, Regime, config_text, load_config
from learners.neat_network import LayeredNetwork, compile_genome, evaluate_population

Progress = Callable[[int, int, float], None]  # (generations done, generations, champion fitness)
ShouldStop = Callable[[], bool]
FITNESS_FUNCTIONS = ("accuracy", "mse")


class _Cancelled(Exception):
    pass


def genome_size(genome: Any, output_keys: list[int]) -> int:
    """Complexity of a genome: its enabled connections plus its hidden nodes."""
    enabled = sum(1 for gene in genome.connections.values() if gene.enabled)
    hidden = sum(1 for key in genome.nodes if key not in output_keys)
    return enabled + hidden


class _Recorder(BaseReporter):
    """Records the curves of Figures 3-4, reports progress and honours cancellation."""

    def __init__(self, generations: int, progress: Progress | None, should_stop: ShouldStop | None):
        self.generations = generations
        self.progress = progress
        self.should_stop = should_stop
        self.history: list[dict[str, float | int]] = []
        self.champion: Any = None

    def post_evaluate(self, config: Any, population: Any, species: Any, best_genome: Any) -> None:
        if self.champion is None or best_genome.fitness > self.champion.fitness:
            self.champion = best_genome
        genomes = population.values()
        outputs = config.genome_config.output_keys
        self.history.append(
            {
                "generation": len(self.history) + 1,
                "champion_fitness": float(self.champion.fitness),
                "mean_fitness": float(np.mean([g.fitness for g in genomes])),
                "mean_genome_size": float(np.mean([genome_size(g, outputs) for g in genomes])),
                "n_species": len(species.species),
            }
        )
        if self.progress is not None:
            self.progress(len(self.history), self.generations, float(self.champion.fitness))
        if self.should_stop is not None and self.should_stop():
            raise _Cancelled


class NEATClassifier(ClassifierMixin, BaseEstimator):
    """A binary classifier evolved by NEAT (neat-python) with the paper's settings.

    ``fit`` min-max scales the features on the training data (the paper fed NEAT all 13
    normalised features) and evolves ``population_size`` feed-forward sigmoid networks for
    ``generations`` generations with the Table 2 settings and the Table 3 rates of
    ``regime``.  The network has one output; ``output > 0.5`` predicts ``classes_[1]``.

    Parameters
    ----------
    regime : "complexification", "simplification" (the default: the paper kept its
        champion) or "blended" (paper, Table 3).
    population_size, generations : Table 2 gives 500 and 150.
    seed : seeds neat-python's global ``random`` for the fit (restored afterwards).
    hidden_start : hidden nodes of the simplification start (blended starts with half).
    fitness : "accuracy" (training accuracy, the default and what ``history_`` plots) or
        "mse" (1 - mean squared error of the output against the 0/1 label).
    compatibility_threshold : speciation threshold on ANJI's distance (Table 2: 0.2).
    progress : called after each generation with (generations done, generations,
        champion fitness), e.g. to report "generation 37/150 · best 0.78".
    should_stop : polled after each generation; returning True ends the fit there with the
        champion so far (``cancelled_`` is then True).
    n_jobs : threads evaluating the population (default 1); the result is the same for any.

    Attributes
    ----------
    classes_ : the two labels.
    champion_ : the fittest neat-python genome seen.
    network_ : ``champion_`` compiled for the vectorised forward pass.
    history_ : one dict per generation: generation (1-based), champion_fitness (best so
        far), mean_fitness, mean_genome_size (enabled connections + hidden nodes, averaged
        over the population; the paper's Figure 3) and n_species.
    n_generations_ : generations evaluated; cancelled_ : whether should_stop ended the fit.
    scaler_ : the fitted ``MinMaxScaler``.
    """

    # neat-python draws from the global ``random``: parallel CV folds need processes.
    fold_workers = "processes"

    def __init__(
        self,
        regime: Regime = "simplification",
        population_size: int = 500,
        generations: int = 150,
        seed: int = 0,
        hidden_start: int = 5,
        fitness: str = "accuracy",
        compatibility_threshold: float = 0.2,
        progress: Progress | None = None,
        should_stop: ShouldStop | None = None,
        n_jobs: int | None = None,
    ) -> None:
        self.regime = regime
        self.population_size = population_size
        self.generations = generations
        self.seed = seed
        self.hidden_start = hidden_start
        self.fitness = fitness
        self.compatibility_threshold = compatibility_threshold
        self.progress = progress
        self.should_stop = should_stop
        self.n_jobs = n_jobs

    def __sklearn_tags__(self) -> Any:
        tags = super().__sklearn_tags__()
        tags.classifier_tags.multi_class = False
        return tags

    def _check_params(self) -> None:
        if self.regime not in REGIMES:
            raise ValueError(f"regime must be one of {REGIMES}, got {self.regime!r}")
        if self.fitness not in FITNESS_FUNCTIONS:
            raise ValueError(f"fitness must be one of {FITNESS_FUNCTIONS}, got {self.fitness!r}")
        if self.population_size < 2 or self.generations < 1 or self.hidden_start < 0:
            raise ValueError("need population_size >= 2, generations >= 1, hidden_start >= 0")

    def fit(self, X: ArrayLike, y: ArrayLike) -> NEATClassifier:
        """Evolve the networks on (X, y); y must hold exactly two classes."""
        self._check_params()
        X_checked, y_checked = validate_data(self, X, y)
        check_classification_targets(y_checked)
        y_type = type_of_target(y_checked, input_name="y")
        if y_type != "binary":
            raise ValueError(
                f"Only binary classification is supported. The type of the target is {y_type}."
            )
        self.classes_, y_index = np.unique(y_checked, return_inverse=True)
        if len(self.classes_) != 2:
            raise ValueError(
                f"NEATClassifier needs exactly two classes, got {len(self.classes_)} class(es)"
            )
        self.scaler_ = MinMaxScaler().fit(X_checked)
        features = self.scaler_.transform(X_checked).astype(np.float64)
        config = load_config(
            config_text(
                num_inputs=features.shape[1],
                population_size=self.population_size,
                regime=self.regime,
                hidden_start=self.hidden_start,
                compatibility_threshold=self.compatibility_threshold,
            )
        )
        evaluate = self._fitness_function(features, y_index.astype(np.float64))
        recorder = _Recorder(self.generations, self.progress, self.should_stop)
        global_state = random.getstate()
        try:
            population = Population(config, seed=self.seed)
            population.add_reporter(recorder)
            # Many small matrix products: BLAS threads would only add synchronisation.
            with threadpool_limits(limits=1, user_api="blas"):
                population.run(evaluate, self.generations)
            self.cancelled_ = False
        except _Cancelled:
            self.cancelled_ = True
        finally:
            random.setstate(global_state)
        self.champion_ = recorder.champion
        self.history_ = recorder.history
        self.n_generations_ = len(recorder.history)
        self.network_: LayeredNetwork = compile_genome(self.champion_, config.genome_config)
        return self

    def _fitness_function(
        self, features: NDArray[np.float64], target: NDArray[np.float64]
    ) -> Callable[[list[tuple[int, Any]], Any], None]:
        positive = target > 0.5

        def evaluate(genomes: list[tuple[int, Any]], config: Any) -> None:
            outputs = evaluate_population(
                (g for _, g in genomes), config.genome_config, features, n_jobs=self.n_jobs or 1
            )
            if self.fitness == "accuracy":
                scores = ((outputs > 0.5) == positive).mean(axis=1)
            else:
                scores = 1.0 - ((outputs - target) ** 2).mean(axis=1)
            for (_, genome), score in zip(genomes, scores, strict=True):
                genome.fitness = float(score)

        return evaluate

    def _output(self, X: ArrayLike) -> NDArray[np.float64]:
        check_is_fitted(self, "network_")
        X_checked = validate_data(self, X, reset=False)
        return self.network_.activate(self.scaler_.transform(X_checked))[:, 0]

    def predict_proba(self, X: ArrayLike) -> NDArray[np.float64]:
        """The network's sigmoid output as P(classes_[1]); columns follow ``classes_``."""
        p = self._output(X)
        return np.column_stack([1.0 - p, p])

    def predict(self, X: ArrayLike) -> NDArray[Any]:
        """``classes_[1]`` where the network's output exceeds 0.5, else ``classes_[0]``."""
        positive = self._output(X) > 0.5
        return self.classes_[positive.astype(np.intp)]

"""``giveway reproduce``: the paper's whole method, end to end, with scripted operators.

:func:`reproduce` records a training set and per-scenario test decisions from a family
of bot operators (:mod:`learners.reproduce_data`: perceptual by default, or paper-like),
fits the paper's preprocessing, random forest, SVM and NEAT (three regimes,
simplification's champion chosen, §5), scores each model per scenario (Table 4), leaves
each participant out in turn, compares each learner on the unseen scenario c with each
operator's own consistency (:mod:`learners.reproduce_analysis`) and writes
``report.json`` (this run beside the paper's numbers; no wall-clock values, so the same
seed gives the same file), ``timings.json``, ``report.html``
(:mod:`learners.reproduce_report`), the decision tables and the models.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable, Iterator, Mapping
from concurrent.futures import ProcessPoolExecutor
from contextlib import contextmanager
from dataclasses import asdict, dataclass
from multiprocessing import get_context
from pathlib import Path
from queue import Empty
from typing import Any, cast

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from learners.dataset import fingerprint, load_decisions
from learners.evaluation import confusion_json, scenario_table, stratified_cv
from learners.models import save_model
from learners.neat_classifier import NEATClassifier
from learners.neat_config import Regime
from learners.pipelines import make_preprocessing, make_rf_pipeline, make_svm_pipeline
from learners.report import info_gain_section, json_ready, neat_section, rf_section, svm_section
from learners.reproduce_analysis import (
    ceiling_section,
    cue_proxies,
    lopo_section,
    pca_components,
    replay,
    scene_matrix,
)
from learners.reproduce_data import FAMILIES, Phase, record_phase_pools, train_quotas
from sim.features import FEATURE_NAMES
from sim.paper_operators import INFORMATIVE, UNINFORMATIVE, paper_like_profile
from sim.perceptual_operators import perceptual_profile

__all__ = ["PAPER", "ReproduceConfig", "reproduce"]

Progress = Callable[[float, str], None]  # (fraction done in [0, 1], what is happening)
REGIMES: tuple[Regime, ...] = ("complexification", "simplification", "blended")
CHOSEN_REGIME: Regime = "simplification"
MODELS = ("svm", "rf", "neat")  # Table 4's row order
_NEAT_SHARE = {"complexification": 1.0, "simplification": 2.5, "blended": 1.5}  # relative cost
REPORT_VERSION = 2
UNSEEN = "c"  # the scenario no model trains on
SCENE_RF = "rf_scene"  # the ceiling's reference forest, trained on the scene cues

# The paper's numbers (human operators), for the report to put beside this run's.
PAPER: dict[str, Any] = {
    "participants": 12,
    "decisions": {"total": 303, "C": 176, "D": 127},
    "info_gain": {
        "td": 0.249,
        "delta_mission": 0.212,
        "ODC": 0.208,
        "RCC": 0.166,
        "delta_social": 0.0567,
    },
    "info_gain_dropped": ["RDD", "OCD", "RCD", "delta_smax", "Nd"],
    "rf": {"best_n_estimators": 35, "best_oob_error": 0.2743},
    "svm": {"log2_C": 15, "log2_gamma": 3},
    "confusion": {"rf": [[144, 32], [44, 83]], "svm": [[170, 6], [70, 57]]},
    "neat": {"population": 500, "generations": 150, "chosen_regime": "simplification"},
    "table4": {
        "svm": {"a": 0.76, "b": 0.8864, "c": 0.2609, "d": 0.4894},
        "rf": {"a": 0.76, "b": 0.8336, "c": 0.3043, "d": 0.4893},
        "neat": {"a": 0.75, "b": 0.7442, "c": 0.5909, "d": 0.7391},
    },
}


@dataclass(frozen=True)
class ReproduceConfig:
    """What one reproduction runs; :meth:`paper` and :meth:`quick_look` are the presets."""

    participants: int = 12
    seed: int = 0
    train_decisions: int = 303  # the paper's dataset size
    test_decisions: int = 100  # per scenario a-d
    min_crossings: int = 1  # per participant and scenario of a phase
    population: int = 500  # NEAT, Table 2
    generations: int = 150  # NEAT, Table 2
    cv_folds: int = 10
    quick: bool = False
    operators: str = "perceptual"  # the family, one of learners.reproduce_data.FAMILIES
    lopo_population: int = 200  # NEAT in each leave-one-participant-out fold
    lopo_generations: int = 50

    def __post_init__(self) -> None:
        if self.operators not in FAMILIES:
            raise ValueError(f"operators must be one of {FAMILIES}, got {self.operators!r}")

    @classmethod
    def paper(
        cls, *, participants: int = 12, seed: int = 0, operators: str = "perceptual"
    ) -> ReproduceConfig:
        """The paper's settings."""
        return cls(participants=participants, seed=seed, operators=operators)

    @classmethod
    def quick_look(
        cls, *, participants: int = 12, seed: int = 0, operators: str = "perceptual"
    ) -> ReproduceConfig:
        """A first look in a few minutes: fewer crossings, a small and short NEAT run."""
        return cls(
            participants=participants,
            seed=seed,
            test_decisions=30,
            min_crossings=0,
            population=60,
            generations=12,
            quick=True,
            operators=operators,
            lopo_population=40,
            lopo_generations=8,
        )

    def phases(self) -> tuple[Phase, Phase]:
        """The training phase (90 % a and b, 10 % d) and the test phase (a, b, c, d alike)."""
        train = train_quotas(self.train_decisions)
        test = dict.fromkeys("abcd", self.test_decisions)
        family = self.operators
        return (
            Phase("train", train, self.participants, self.seed, self.min_crossings, family),
            Phase("test", test, self.participants, self.seed, self.min_crossings, family),
        )


class _Stages:
    """Maps progress inside weighted stages onto one fraction; records each stage's time."""

    def __init__(self, progress: Progress | None, weights: Mapping[str, float]) -> None:
        self.progress = progress
        self.weights = dict(weights)
        self.total = sum(self.weights.values())
        self.done = 0.0
        self.seconds: dict[str, float] = {}

    def report(self, stage: str, fraction: float, message: str) -> None:
        if self.progress is not None:
            share = self.weights[stage] * min(max(fraction, 0.0), 1.0)
            self.progress(min((self.done + share) / self.total, 1.0), message)

    @contextmanager
    def stage(self, stage: str, message: str) -> Iterator[None]:
        self.report(stage, 0.0, message)
        start = time.perf_counter()
        yield
        self.seconds[stage] = round(time.perf_counter() - start, 3)
        self.done += self.weights[stage]
        self.report(stage, 0.0, f"{message}: done")


def _expected_crossings(config: ReproduceConfig) -> int:
    """About how many crossings the two phases play (~30 decisions each)."""
    least = config.min_crossings * config.participants
    train = sum(max(least, -(-q // 30)) for q in train_quotas(config.train_decisions).values())
    return train + 4 * max(least, -(-config.test_decisions // 30))


def _weights(config: ReproduceConfig) -> dict[str, float]:
    """Rough seconds per stage on a 2-core machine, for an even progress bar."""
    neat = max(config.population * config.generations / (500 * 150), 0.01) * 60.0
    lopo_neat = config.lopo_population * config.lopo_generations / (500 * 150) * 60.0
    return {
        "record": 2.0 * _expected_crossings(config),
        "preprocess": 1.0,
        "rf": 5.0,
        "svm": 40.0,
        **{f"neat-{r}": neat * _NEAT_SHARE[r] for r in REGIMES},
        "score": 2.0,
        "lopo": config.participants * (1.0 + lopo_neat * _NEAT_SHARE[CHOSEN_REGIME]),
        "ceiling": 2.0,
    }


class _QueueStep:
    """A NEAT progress callback that forwards to a manager queue (picklable across processes)."""

    def __init__(self, queue: Any, regime: str) -> None:
        self.queue = queue
        self.regime = regime

    def __call__(self, done: int, total: int, best: float) -> None:
        self.queue.put((self.regime, done, total, best))


def _fit_neat(
    regime: Regime,
    X: NDArray[np.float64],
    y: NDArray[np.str_],
    config: ReproduceConfig,
    step: Callable[[int, int, float], None] | None = None,
) -> NEATClassifier:
    """One NEAT regime with the run's population, generations and seed."""
    model = NEATClassifier(
        regime=regime,
        population_size=config.population,
        generations=config.generations,
        seed=config.seed,
        progress=step,
    ).fit(X, y)
    return model.set_params(progress=None)  # callbacks do not pickle


def _train_neat(
    X: NDArray[np.float64],
    y: NDArray[np.str_],
    config: ReproduceConfig,
    jobs: int,
    stages: _Stages,
) -> dict[str, NEATClassifier]:
    """The three regimes, one process each when ``jobs`` > 1 (neat-python's global random)."""
    if jobs <= 1:
        models: dict[str, NEATClassifier] = {}
        for regime in REGIMES:
            stage = f"neat-{regime}"

            def step(done: int, total: int, best: float, stage: str = stage) -> None:
                stages.report(
                    stage, done / total, f"{stage}: generation {done}/{total}, {best:.3f}"
                )

            with stages.stage(stage, stage):
                models[regime] = _fit_neat(regime, X, y, config, step)
        return models
    share = {r: _NEAT_SHARE[r] / sum(_NEAT_SHARE.values()) for r in REGIMES}
    progress = dict.fromkeys(REGIMES, 0.0)
    context = get_context("forkserver")
    with (
        stages.stage("neat", "NEAT: three regimes in parallel"),
        context.Manager() as manager,
        ProcessPoolExecutor(min(jobs, len(REGIMES)), mp_context=context) as pool,
    ):
        queue = manager.Queue()
        futures = {
            r: pool.submit(_fit_neat, r, X, y, config, _QueueStep(queue, r)) for r in REGIMES
        }
        while not all(f.done() for f in futures.values()) or not queue.empty():
            try:
                regime, done, total, best = queue.get(timeout=0.2)
            except Empty:
                continue
            progress[regime] = done / total
            fraction = sum(share[r] * progress[r] for r in REGIMES)
            stages.report("neat", fraction, f"neat-{regime}: generation {done}/{total}, {best:.3f}")
        return {r: f.result() for r, f in futures.items()}


def _dataset_summary(frame: pd.DataFrame) -> dict[str, Any]:
    labels = frame["label"].astype(str)
    return {
        "n": int(len(frame)),
        "labels": {m: int((labels == m).sum()) for m in ("C", "D")},
        "scenarios": {
            str(s): {
                "n": int(len(group)),
                "C": int((group["label"] == "C").sum()),
                "D": int((group["label"] == "D").sum()),
            }
            for s, group in frame.groupby("scenario", sort=True)
        },
        "participants": {
            str(p): int(n) for p, n in frame["participant"].value_counts().sort_index().items()
        },
        "crossings": int(frame["run"].nunique()),
    }


def _info_gain(section: dict[str, Any], family: str) -> dict[str, Any]:
    """The learners' IG section with the paper's value and the operators' use of each feature."""
    for row in section["features"]:
        name = row["feature"]
        row["paper"] = PAPER["info_gain"].get(name, 0.0)
        row["role"] = (
            "not read"  # perceptual operators read the page, never a feature
            if family == "perceptual"
            else "informative"
            if name in INFORMATIVE
            else "uninformative"
            if name in UNINFORMATIVE
            else "other"
        )
    gains = {row["feature"]: row["info_gain"] for row in section["features"]}
    order = [row["feature"] for row in section["features"]]
    paper_top = list(PAPER["info_gain"])
    section["ranking"] = {
        "order": order,
        "selected": [row["feature"] for row in section["features"] if row["selected"]],
        "paper_top5_in_top5": sum(f in order[:5] for f in paper_top),
        "paper_top5_mean": float(np.mean([gains[f] for f in paper_top])),
        "paper_dropped_mean": float(np.mean([gains[f] for f in PAPER["info_gain_dropped"]])),
    }
    if family == "paper-like":
        pairs = [gains[i] > gains[u] for i in INFORMATIVE for u in UNINFORMATIVE]
        section["ranking"] |= {
            "top_is_informative": order[0] in INFORMATIVE,
            "informative_mean": float(np.mean([gains[f] for f in INFORMATIVE])),
            "uninformative_mean": float(np.mean([gains[f] for f in UNINFORMATIVE])),
            "pairs_ordered": float(np.mean(pairs)),  # share of (informative, uninformative)
        }
    return section


def _operators(config: ReproduceConfig) -> list[dict[str, Any]]:
    out: list[dict[str, Any]] = []
    for p in range(config.participants):
        name = f"p{p + 1:02d}"
        if config.operators == "perceptual":
            out.append({"participant": name, **perceptual_profile(p, config.seed).traits()})
            continue
        profile = paper_like_profile(p, config.seed)
        out.append(
            {
                "participant": name,
                "weights": dict(profile.weights),
                "scales": dict(profile.scales),
                "bias": profile.bias,
                "lapse": profile.lapse,
            }
        )
    return out


def _oracle_accuracy(frame: pd.DataFrame, config: ReproduceConfig) -> float:
    """How often each operator's own most likely move is the move it made (the ceiling)."""
    p, _ = replay(frame, config.operators, config.seed)
    likely = np.where(p > 0.5, "D", "C")
    return float(np.mean(likely == frame["label"].astype(str).to_numpy()))


def _record(
    config: ReproduceConfig, out: Path, jobs: int, stages: _Stages
) -> tuple[pd.DataFrame, pd.DataFrame, pd.DataFrame]:
    """The training and test decisions (written as CSV beside the report) and every
    decision played in the unseen scenario during the test phase (for the ceiling)."""
    expected = _expected_crossings(config)
    frames: list[pd.DataFrame] = []
    pools: list[pd.DataFrame] = []
    with stages.stage("record", "recording decisions"):
        for phase in config.phases():
            before = sum(int(f["run"].nunique()) for f in frames)

            def crossed(
                done: int, scheduled: int, phase: Phase = phase, before: int = before
            ) -> None:
                message = f"recording {phase.name} decisions: crossing {done}/{scheduled}"
                stages.report("record", min((before + done) / expected, 0.99), message)

            kept, pool = record_phase_pools(phase, jobs=jobs, done=crossed)
            frames.append(kept)
            pools.append(pool)
    train, test = frames
    unseen = pools[1][pools[1]["scenario"] == UNSEEN].reset_index(drop=True)
    train.to_csv(out / "decisions_train.csv", index=False)
    test.to_csv(out / "decisions_test.csv", index=False)
    return train, test, unseen


def _fit_rf_svm(
    X: NDArray[np.float64], y: NDArray[np.str_], config: ReproduceConfig, jobs: int, stages: _Stages
) -> tuple[dict[str, Any], dict[str, Any]]:
    """RF and SVM with the paper's model selection, then 10-fold CV of the chosen settings.

    Returns the fitted pipelines and the report sections ``rf``, ``svm``, ``cv``, ``confusion``.
    """
    seed, n_jobs, folds = config.seed, (jobs if jobs > 1 else None), config.cv_folds
    models: dict[str, Any] = {}
    sections: dict[str, Any] = {"cv": {}, "confusion": {}}
    results = {}
    with stages.stage("rf", "random forest: OOB error by size"):
        models["rf"] = make_rf_pipeline(seed=seed, n_jobs=n_jobs).fit(X, y)
        sections["rf"] = rf_section(models["rf"]["classify"]) | {"paper": PAPER["rf"]}
        size = sections["rf"]["best_n_estimators"]
        fixed_rf = make_rf_pipeline(sizes=(size,), seed=seed, n_jobs=n_jobs)
        results["rf"] = stratified_cv(fixed_rf, X, y, n_splits=folds, seed=seed, n_jobs=n_jobs)
    with stages.stage("svm", "SVM: grid of C × γ"):
        models["svm"] = make_svm_pipeline(cv=folds, seed=seed, n_jobs=n_jobs).fit(X, y)
        grid = models["svm"]["classify"]
        sections["svm"] = svm_section(grid) | {"paper": PAPER["svm"]}
        fixed_svm = make_svm_pipeline(
            C_grid=(grid.best_C_,), gamma_grid=(grid.best_gamma_,), seed=seed, n_jobs=n_jobs
        )
        results["svm"] = stratified_cv(fixed_svm, X, y, n_splits=folds, seed=seed, n_jobs=n_jobs)
    for name, result in results.items():
        paper = np.asarray(PAPER["confusion"][name])
        sections["confusion"][name] = {
            "this_run": confusion_json(result.confusion),
            "paper": confusion_json(paper),
        }
        sections["cv"][name] = {
            "accuracy": result.accuracy,
            "n_splits": result.n_splits,
            "paper": float(np.trace(paper) / paper.sum()),
        }
    return models, sections


def _save_models(
    models: Mapping[str, Any], out: Path, digest: str, table: Mapping[str, Any], seed: int
) -> None:
    """Each fitted model as a directory ``giveway simulate --operator model:DIR`` can load."""
    for name, model in models.items():
        save_model(
            model,
            out / "models" / name,
            learner=name.split("-")[0],
            metrics={"table4": table.get(name)},
            dataset_fingerprint=digest,
            extra={"trained_on": ["a", "b", "d"], "seed": seed, "study": "reproduce"},
        )


def _lopo(
    config: ReproduceConfig,
    X: NDArray[np.float64],
    y: NDArray[np.str_],
    participants: NDArray[np.str_],
    sections: Mapping[str, Any],
    jobs: int,
    stages: _Stages,
) -> dict[str, Any]:
    """Leave each participant out in turn: RF and SVM as chosen on all, NEAT's champion regime."""
    seed = config.seed
    best = sections["svm"]["best"]
    estimators = {
        "rf": make_rf_pipeline(sizes=(sections["rf"]["best_n_estimators"],), seed=seed),
        "svm": make_svm_pipeline(
            C_grid=(2.0 ** best["log2_C"],), gamma_grid=(2.0 ** best["log2_gamma"],), seed=seed
        ),
        "neat": NEATClassifier(
            regime=CHOSEN_REGIME,
            population_size=config.lopo_population,
            generations=config.lopo_generations,
            seed=seed,
        ),
    }
    with stages.stage("lopo", "leaving one participant out"):
        result = lopo_section(
            estimators,
            X,
            y,
            participants,
            n_jobs=jobs if jobs > 1 else None,
            done=lambda name: stages.report("lopo", 0.0, f"leave-one-out: {name} done"),
        )
    return {
        "models": result,
        "neat_budget": {
            "population": config.lopo_population,
            "generations": config.lopo_generations,
            "regime": CHOSEN_REGIME,
        },
        "paper_cv": {m: sections["cv"][m]["paper"] for m in ("rf", "svm")},
        "this_run_cv": {m: sections["cv"][m]["accuracy"] for m in ("rf", "svm")},
    }


def _operators_section(
    config: ReproduceConfig, train: pd.DataFrame, test: pd.DataFrame
) -> dict[str, Any]:
    section: dict[str, Any] = {
        "family": config.operators,
        "model": "perceptual (sim.perceptual_operators)"
        if config.operators == "perceptual"
        else "paper-like (sim.paper_operators)",
        "participants": _operators(config),
        "oracle_accuracy": {
            "train": _oracle_accuracy(train, config),
            "test": _oracle_accuracy(test, config),
        },
    }
    if config.operators == "paper-like":
        section |= {"informative": list(INFORMATIVE), "uninformative": list(UNINFORMATIVE)}
    else:
        section["reaction_time_ms"] = {
            "median": float(np.median(train["reaction_time_ms"].astype(float))),
            "p90": float(np.percentile(train["reaction_time_ms"].astype(float), 90)),
        }
    return section


def _pca(prep: Any, X: NDArray[np.float64], y: NDArray[np.str_], ig: Mapping[str, Any]) -> Any:
    selected = [f for f in FEATURE_NAMES if f in ig["ranking"]["selected"]]
    return {
        "n_components": int(prep["pca"].n_components_),
        "explained_variance_ratio": prep["pca"].explained_variance_ratio_all_.tolist(),
        "input_features": selected,
        "components": pca_components(prep, X, y, selected),
    }


def reproduce(
    out_dir: str | Path,
    config: ReproduceConfig | None = None,
    *,
    jobs: int = 1,
    progress: Progress | None = None,
) -> dict[str, Any]:
    """Run the paper's protocol with scripted operators; write and return the report.

    ``jobs`` worker processes play crossings and run the NEAT regimes and the
    leave-one-participant-out folds, and threads fit the forests and the SVM grid; the
    report is the same for any ``jobs``.  Workers are started by a fork server, so a
    script that calls this with ``jobs`` > 1 needs the ``if __name__ == "__main__":`` guard.
    """
    config = config or ReproduceConfig.paper()
    jobs = max(int(jobs), 1)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    weights = _weights(config)
    if jobs > 1:  # the regimes run side by side
        weights["neat"] = sum(weights.pop(f"neat-{r}") for r in REGIMES) / min(jobs, 3)
    stages = _Stages(progress, weights)
    wall = time.perf_counter()

    train_frame, test_frame, unseen_frame = _record(config, out, jobs, stages)
    X_frame, y, meta = load_decisions(train_frame)
    X = X_frame.to_numpy(dtype=np.float64)
    Xt_frame, yt, meta_t = load_decisions(test_frame)
    Xt = Xt_frame.to_numpy(dtype=np.float64)
    scenarios = meta_t["scenario"].to_numpy(dtype=str)

    with stages.stage("preprocess", "information gain, PCA"):
        prep = make_preprocessing().fit(X, y)
        ig = _info_gain(info_gain_section(prep["select"], FEATURE_NAMES), config.operators)
        ig["cue_proxies"] = cue_proxies(train_frame)
        pca = _pca(prep, X, y, ig)
    models, sections = _fit_rf_svm(X, y, config, jobs, stages)
    neat_models = _train_neat(X, y, config, jobs, stages)
    models["neat"] = neat_models[CHOSEN_REGIME]
    neat = neat_section(neat_models, CHOSEN_REGIME)

    with stages.stage("score", "scoring the test decisions per scenario"):
        table = scenario_table({m: models[m] for m in MODELS}, Xt, yt, scenarios)
        by_regime = scenario_table(dict(neat_models), Xt, yt, scenarios)["accuracy"]
        table["paper"] = PAPER["table4"]
        neat["table4_by_regime"] = by_regime
        digest = fingerprint(X_frame, y, meta)
        accuracies = table["accuracy"] | {f"neat-{r}": a for r, a in by_regime.items()}
        saved = models | {f"neat-{r}": m for r, m in neat_models.items()}
        _save_models(saved, out, digest, accuracies, config.seed)
    participants = meta["participant"].to_numpy(dtype=str)
    lopo = _lopo(config, X, y, participants, sections, jobs, stages)
    with stages.stage("ceiling", "each learner against each operator's consistency"):
        trained = {m: models[m] for m in MODELS}
        scene_models = {}
        if config.operators == "perceptual":  # a forest that sees the picture, for reference
            size = sections["rf"]["best_n_estimators"]
            forest = make_rf_pipeline(sizes=(size,), seed=config.seed)
            scene_models[SCENE_RF] = forest.fit(scene_matrix(train_frame), y)
        ceiling = ceiling_section(
            unseen_frame, trained, config.operators, config.seed, scene_models
        )
        ceiling["paper_table4"] = {m: PAPER["table4"][m][UNSEEN] for m in MODELS}

    report = json_ready(
        {
            "report_version": REPORT_VERSION,
            "config": asdict(config),
            "paper": PAPER,
            "operators": _operators_section(config, train_frame, test_frame),
            "dataset": {
                "train": _dataset_summary(train_frame),
                "test": _dataset_summary(test_frame),
                "fingerprint": digest,
            },
            "info_gain": ig,
            "pca": pca,
            **sections,
            "neat": neat,
            "table4": table,
            "lopo": lopo,
            "ceiling": ceiling,
        }
    )
    (out / "report.json").write_text(json.dumps(report, indent=2, allow_nan=False) + "\n")
    timings: dict[str, Any] = {"wall_s": round(time.perf_counter() - wall, 3), "jobs": jobs}
    timings["stages_s"] = stages.seconds
    (out / "timings.json").write_text(json.dumps(timings, indent=2) + "\n")
    from learners.reproduce_report import write_html  # matplotlib only when drawing

    write_html(report, out / "report.html", timings=timings)
    return cast(dict[str, Any], report)

"""What ``giveway reproduce`` says beyond Table 4: which features carry the operators'
decisions, how the learners fare on a participant they never saw (leave one out), and
how close they come, on the unseen scenario c, to each operator's own consistency.

An operator's *consistency* is how often it makes the same move again when replayed on
the same situation with a different noise (lapse) draw; its *most likely move* is the
move a learner that knew the operator's rule exactly would predict.  Neither can be
measured for people from one session, but both are known for a scripted operator.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from learners.evaluation import leave_one_participant_out
from learners.reproduce_data import SCENE_COLUMNS
from sim.features import FEATURE_NAMES
from sim.paper_operators import paper_like_profile
from sim.perceptual_operators import perceptual_profile
from sim.perceptual_scene import Scene

__all__ = [
    "REPLAY_STREAM",
    "ceiling_section",
    "cue_proxies",
    "lopo_section",
    "pca_components",
    "replay",
    "scene_matrix",
]

REPLAY_STREAM = 1  # the noise stream of the replay (the recording used stream 0)
PFunc = Callable[[Mapping[str, Any]], float]  # a decision row -> the operator's P(D)


def _participant_index(participant: str) -> int:
    return int(participant[1:]) - 1  # "p01" -> 0


def _p_defect(family: str, seed: int) -> Callable[[str], PFunc]:
    """Per participant id, the function from a recorded row to that operator's P(D)."""
    cache: dict[str, PFunc] = {}

    def for_participant(participant: str) -> PFunc:
        if participant not in cache:
            k = _participant_index(participant)
            if family == "perceptual":
                profile = perceptual_profile(k, seed)
                names = [c.removeprefix("scene_") for c in SCENE_COLUMNS]

                def p(row: Mapping[str, Any], profile: Any = profile) -> float:
                    cues = {n: row[f"scene_{n}"] for n in names}
                    cues["cone_on_path"] = bool(cues["cone_on_path"])
                    cues["urgent"] = bool(cues["urgent"])
                    return float(profile.p_defect(Scene(**cues)))
            else:
                paper = paper_like_profile(k, seed)

                def p(row: Mapping[str, Any], profile: Any = paper) -> float:
                    return float(profile.p_defect({f: row[f] for f in FEATURE_NAMES}))

            cache[participant] = p
        return cache[participant]

    return for_participant


def replay(
    frame: pd.DataFrame, family: str, seed: int
) -> tuple[NDArray[np.float64], NDArray[np.str_]]:
    """Each row's P(D) under its operator and the move of a replay with another draw."""
    p_of = _p_defect(family, seed)
    probabilities, moves = [], []
    for row in frame.to_dict("records"):
        p = p_of(str(row["participant"]))(row)
        key = [seed, _participant_index(str(row["participant"])), int(row["seed"])]
        rng = np.random.default_rng(
            [*key, REPLAY_STREAM, int(row["conflict_index"]), int(row["game_index"])]
        )
        probabilities.append(p)
        moves.append("D" if rng.random() < p else "C")
    return np.asarray(probabilities), np.asarray(moves, dtype=str)


def scene_matrix(frame: pd.DataFrame) -> NDArray[np.float64]:
    """The recorded scene cues as numbers (yes/no as 1/0), in SCENE_COLUMNS order."""
    return frame[list(SCENE_COLUMNS)].astype(float).to_numpy(dtype=np.float64)


def ceiling_section(
    frame: pd.DataFrame,
    models: Mapping[str, Any],
    family: str,
    seed: int,
    scene_models: Mapping[str, Any] | None = None,
) -> dict[str, Any]:
    """Per operator on ``frame`` (scenario c): each learner's accuracy beside the ceiling.

    ``models`` read the 13 features; ``scene_models`` (named as they should appear) read
    the scene cues instead, a reference for what the picture itself allows.
    """
    X = frame[list(FEATURE_NAMES)].to_numpy(dtype=np.float64)
    y = frame["label"].astype(str).to_numpy()
    p, replayed = replay(frame, family, seed)
    likely = np.where(p > 0.5, "D", "C")
    predicted = {name: np.asarray(model.predict(X)).astype(str) for name, model in models.items()}
    for name, model in (scene_models or {}).items():
        predicted[name] = np.asarray(model.predict(scene_matrix(frame))).astype(str)
    participants = frame["participant"].astype(str).to_numpy()

    def scores(mask: NDArray[np.bool_]) -> dict[str, Any]:
        return {
            "n": int(mask.sum()),
            "consistency": float(np.mean(replayed[mask] == y[mask])),
            "expected_consistency": float(np.mean(p[mask] ** 2 + (1 - p[mask]) ** 2)),
            "most_likely_move": float(np.mean(likely[mask] == y[mask])),
            "learners": {n: float(np.mean(m[mask] == y[mask])) for n, m in predicted.items()},
        }

    per = {str(q): scores(participants == q) for q in sorted(set(participants.tolist()))}
    return {
        "scenario": ",".join(sorted(set(frame["scenario"].astype(str)))),
        "replay_stream": REPLAY_STREAM,
        "pooled": scores(np.ones(len(y), dtype=bool)),
        "per_participant": per,
    }


def lopo_section(
    estimators: Mapping[str, Any],
    X: NDArray[np.float64],
    y: NDArray[np.str_],
    participants: NDArray[np.str_],
    *,
    n_jobs: int | None = None,
    done: Callable[[str], None] | None = None,
) -> dict[str, Any]:
    """Leave-one-participant-out accuracy of each estimator on the training decisions."""
    out: dict[str, Any] = {}
    for name, estimator in estimators.items():
        out[name] = leave_one_participant_out(estimator, X, y, participants, n_jobs=n_jobs)
        if done is not None:
            done(name)
    return out


def cue_proxies(frame: pd.DataFrame) -> list[dict[str, Any]]:
    """Per feature, the scene cue it follows most closely (|Spearman ρ|) in ``frame``."""
    cues = [c for c in SCENE_COLUMNS if c in frame.columns]
    if not cues:
        return []
    values = frame[cues].astype(float)
    rows = []
    for feature in FEATURE_NAMES:
        x = frame[feature].astype(float)
        best, best_rho = "", 0.0
        for cue in cues:
            if x.nunique() < 2 or values[cue].nunique() < 2:
                continue
            rho = float(x.corr(values[cue], method="spearman"))
            if np.isfinite(rho) and abs(rho) > abs(best_rho):
                best, best_rho = cue.removeprefix("scene_"), rho
        rows.append({"feature": feature, "cue": best or None, "spearman": best_rho})
    return rows


def pca_components(
    prep: Any, X: NDArray[np.float64], y: NDArray[np.str_], selected: Sequence[str], top: int = 3
) -> list[dict[str, Any]]:
    """The kept components: their largest loadings and how they split C from D."""
    scores = prep.transform(X)
    is_d = (np.asarray(y) == "D").astype(float)
    pca = prep["pca"]
    out = []
    for k, loading in enumerate(pca.components_):
        order = np.argsort(-np.abs(loading), kind="stable")[:top]
        column = scores[:, k]
        spread = float(np.std(column)) > 0 and float(np.std(is_d)) > 0
        out.append(
            {
                "component": k + 1,
                "explained_variance_ratio": float(pca.explained_variance_ratio_[k]),
                "loadings": [{"feature": selected[i], "weight": float(loading[i])} for i in order],
                "correlation_with_D": float(np.corrcoef(column, is_d)[0, 1]) if spread else 0.0,
            }
        )
    return out

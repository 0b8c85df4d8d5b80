"""``report.html`` of ``giveway reproduce``: one self-contained page drawn from report.json.

Figures are matplotlib SVGs embedded as data URIs (each an isolated document, so their
ids never clash).  Everything that comes from the paper is labelled "paper (human
operators)", everything measured here "this run (scripted operators)".
"""

from __future__ import annotations

import base64
import html
import io
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import matplotlib
import numpy as np
from matplotlib.figure import Figure

from learners.figures import (
    neat_complexity_figure,
    neat_fitness_figure,
    rf_oob_figure,
    svm_grid_figure,
)

__all__ = ["PAPER_LABEL", "RUN_LABEL", "render_html", "write_html"]

PAPER_LABEL = "paper (human operators)"
RUN_LABEL = "this run (scripted operators)"
_STABLE: Any = {"svg.hashsalt": "giveway", "svg.fonttype": "none"}
_MODEL_NAMES = {"svm": "SVM", "rf": "Random forest", "neat": "NEAT"}
_RUN_COLOUR, _PAPER_COLOUR = "tab:blue", "tab:orange"
_CSS = """
body { font-family: system-ui, sans-serif; margin: 2em auto; max-width: 1100px; color: #222;
       padding: 0 1em; line-height: 1.4; }
h1 { margin-bottom: 0.2em; } h2 { margin-top: 2em; border-bottom: 1px solid #ccc; }
.note { background: #fff6dd; border-left: 4px solid #e0a800; padding: 0.6em 1em; }
table { border-collapse: collapse; margin: 0.8em 0; }
th, td { border: 1px solid #ccc; padding: 0.25em 0.6em; text-align: right; }
th { background: #f2f2f2; } td.l, th.l { text-align: left; }
.run { color: #1f5fa0; } .paper { color: #b35900; }
.pair { display: flex; gap: 2em; flex-wrap: wrap; align-items: flex-start; }
img.fig { max-width: 100%; display: block; margin: 0.5em 0; }
.caption { font-size: 0.9em; color: #555; max-width: 900px; }
"""


def _svg_uri(figure: Figure) -> str:
    buffer = io.StringIO()
    with matplotlib.rc_context(_STABLE):
        figure.savefig(buffer, format="svg", metadata={"Date": None})
    encoded = base64.b64encode(buffer.getvalue().encode()).decode()
    return f"data:image/svg+xml;base64,{encoded}"


def _img(figure: Figure, alt: str) -> str:
    return f'<img class="fig" alt="{html.escape(alt)}" src="{_svg_uri(figure)}">'


def _pct(value: float | None, digits: int = 1) -> str:
    return "—" if value is None else f"{100 * value:.{digits}f} %"


def _num(value: float | None, digits: int = 3) -> str:
    return "—" if value is None or not math.isfinite(value) else f"{value:.{digits}f}"


def _table(header: Sequence[str], rows: Sequence[Sequence[str]], left: int = 1) -> str:
    """An HTML table; the first ``left`` columns are left-aligned.  Cells are escaped."""

    def cell(tag: str, i: int, text: str) -> str:
        cls = ' class="l"' if i < left else ""
        return f"<{tag}{cls}>{html.escape(text)}</{tag}>"

    head = "".join(cell("th", i, h) for i, h in enumerate(header))
    body = "".join(
        "<tr>" + "".join(cell("td", i, c) for i, c in enumerate(row)) + "</tr>" for row in rows
    )
    return f"<table><tr>{head}</tr>{body}</table>"


def _figure(width: float = 6.4, height: float = 4.0) -> Figure:
    return Figure(figsize=(width, height), layout="constrained")


# --- figures -------------------------------------------------------------------------


def info_gain_comparison_figure(section: Mapping[str, Any]) -> Figure:
    """Information gain per feature: this run's bars beside the paper's."""
    rows = list(reversed(section["features"]))
    names = [r["feature"] for r in rows]
    y = np.arange(len(rows))
    figure = _figure(7.0, 0.38 * len(rows) + 1.4)
    ax = figure.add_subplot()
    ax.barh(y + 0.2, [r["info_gain"] for r in rows], 0.4, color=_RUN_COLOUR, label=RUN_LABEL)
    ax.barh(y - 0.2, [r["paper"] for r in rows], 0.4, color=_PAPER_COLOUR, label=PAPER_LABEL)
    labels = [
        f"{n} *" if r["role"] == "informative" else n for n, r in zip(names, rows, strict=True)
    ]
    ax.set_yticks(y, labels)
    ax.set_xlabel("information gain (bits, MDL-discretised)")
    ax.set_title("Information gain of each feature (* the operators' inputs)")
    ax.legend(loc="lower right")
    return figure


def _label_markers(ax: Any, labels: Mapping[str, str]) -> None:
    """Name the lines the learners' figure drew, by their marker, for the legend."""
    for line in ax.lines:
        marker = str(line.get_marker())
        if marker in labels:
            line.set_label(labels[marker])


def rf_oob_comparison_figure(section: Mapping[str, Any]) -> Figure:
    """This run's OOB error by forest size, with the paper's 35-tree forest marked."""
    figure = rf_oob_figure(section)
    ax = figure.axes[0]
    _label_markers(ax, {"o": RUN_LABEL, "*": f"chosen here: {section['best_n_estimators']} trees"})
    paper = section["paper"]
    ax.plot(
        [paper["best_n_estimators"]],
        [paper["best_oob_error"]],
        marker="D",
        linestyle="none",
        color=_PAPER_COLOUR,
        markersize=9,
        label=f"{PAPER_LABEL}: {paper['best_oob_error']} at {paper['best_n_estimators']} trees",
    )
    ax.set_title("Random forest: out-of-bag error by size")
    ax.legend(loc="best", fontsize="small")
    return figure


def svm_grid_comparison_figure(section: Mapping[str, Any]) -> Figure:
    """This run's CV accuracy over the (C, γ) grid; this run's and the paper's choices marked."""
    figure = svm_grid_figure(section)
    ax = figure.axes[0]
    log_c = np.log2(np.asarray(section["C"], dtype=float))
    log_g = np.log2(np.asarray(section["gamma"], dtype=float))
    best = section["best"]
    chosen = f"chosen here: C=2^{best['log2_C']:g}, γ=2^{best['log2_gamma']:g}"
    _label_markers(ax, {"*": chosen, "x": "× libsvm stopped at its iteration limit"})
    paper = section["paper"]
    i = int(np.argmin(np.abs(log_c - paper["log2_C"])))
    j = int(np.argmin(np.abs(log_g - paper["log2_gamma"])))
    ax.plot(
        [j],
        [i],
        marker="s",
        markersize=13,
        markerfacecolor="none",
        markeredgewidth=2.5,
        color=_PAPER_COLOUR,
        linestyle="none",
        label=f"{PAPER_LABEL}: C=2^{paper['log2_C']}, γ=2^{paper['log2_gamma']}",
    )
    ax.set_title(f"SVM (RBF) {section['n_splits']}-fold CV accuracy, {RUN_LABEL}")
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.13), ncol=1, fontsize="small")
    return figure


def _neat_figure(figure: Figure, title: str) -> Figure:
    ax = figure.axes[0]
    ax.set_title(f"{title}, {RUN_LABEL}")
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.15), ncol=3)  # clear of the curves
    return figure


def table4_figure(table: Mapping[str, Any]) -> Figure:
    """Grouped bars: each model's accuracy per scenario, this run beside the paper."""
    scenarios = [s for s in "abcd" if s in table["scenarios"]]
    figure = _figure(9.0, 3.4)
    axes = figure.subplots(1, 3, sharey=True)
    x = np.arange(len(scenarios))
    for ax, model in zip(axes, ("svm", "rf", "neat"), strict=True):
        run = [table["accuracy"][model][s] or 0.0 for s in scenarios]
        paper = [table["paper"][model][s] for s in scenarios]
        ax.bar(x - 0.2, run, 0.4, color=_RUN_COLOUR, label=RUN_LABEL)
        ax.bar(x + 0.2, paper, 0.4, color=_PAPER_COLOUR, label=PAPER_LABEL)
        names = [f"{s}\n(unseen)" if s in table["unseen"] else s for s in scenarios]
        ax.set_xticks(x, names)
        ax.set_ylim(0, 1)
        ax.set_title(_MODEL_NAMES[model])
    axes[0].set_ylabel("accuracy on the test decisions")
    handles, labels = axes[0].get_legend_handles_labels()
    figure.legend(handles, labels, loc="outside lower center", ncol=2)
    return figure


# --- sections ------------------------------------------------------------------------


def _summary(report: Mapping[str, Any], timings: Mapping[str, Any] | None) -> str:
    config = report["config"]
    train, test = report["dataset"]["train"], report["dataset"]["test"]
    paper = report["paper"]["decisions"]
    rows = [
        ["participants", str(config["participants"]), str(report["paper"]["participants"])],
        ["training decisions", str(train["n"]), str(paper["total"])],
        [
            "C / D",
            f"{train['labels']['C']} / {train['labels']['D']}",
            f"{paper['C']} / {paper['D']}",
        ],
        [
            "training scenarios a / b / c / d",
            " / ".join(str(train["scenarios"].get(s, {}).get("n", 0)) for s in "abcd"),
            "90 % a and b, 10 % d, none c",
        ],
        [
            "test decisions a / b / c / d",
            " / ".join(str(test["scenarios"].get(s, {}).get("n", 0)) for s in "abcd"),
            "not given",
        ],
        [
            "crossings with a kept decision (train + test)",
            f"{train['crossings']} + {test['crossings']}",
            "—",
        ],
        [
            "NEAT population × generations",
            f"{config['population']} × {config['generations']}",
            "500 × 150",
        ],
    ]
    wall = ""
    if timings:
        wall = f" Wall time {timings['wall_s'] / 60:.1f} min with {timings['jobs']} job(s)."
    mode = "quick look (--quick)" if config["quick"] else "paper settings"
    return f"<p>Seed {config['seed']}, {mode}.{html.escape(wall)}</p>" + _table(
        ["", RUN_LABEL, PAPER_LABEL], rows
    )


def _operators(report: Mapping[str, Any]) -> str:
    ops = report["operators"]
    oracle = ops["oracle_accuracy"]
    ceiling = (
        f"Its own most likely move matches its actual move in {_pct(oracle['train'])} of the "
        f"training and {_pct(oracle['test'])} of the test decisions, about the best a learner "
        "could do.</p>"
    )
    if ops.get("family") == "perceptual":
        traits = [k for k in ops["participants"][0] if k != "participant"]
        rows = [[p["participant"], *(_num(p[t], 2) for t in traits)] for p in ops["participants"]]
        rt = ops["reaction_time_ms"]
        return (
            "<p>Each scripted participant decides only from what its page shows at the prompt: "
            "the opponent's gap and closing speed, whether the opponent's movement cone covers "
            "the robot's path, how many people are near, the mission clock, the urgent banner "
            "and the delay. It never reads a payoff or any of the 13 features "
            "(sim/perceptual_operators.py, docs/reproduce.md). Reaction times: median "
            f"{rt['median']:.0f} ms, 90th percentile {rt['p90']:.0f} ms. "
            + ceiling
            + _table(["participant", *traits], rows)
        )
    names = ops["informative"]
    rows = [
        [
            p["participant"],
            *(_num(p["weights"][n], 2) for n in names),
            _num(p["bias"], 2),
            _num(p["lapse"], 3),
        ]
        for p in ops["participants"]
    ]
    return (
        "<p>Each scripted participant plays D with probability lapse/2 + (1 − lapse)·σ(bias + "
        "Σ w·log(1 + x/scale)) over the five features below and nothing else "
        "(docs/reproduce.md). "
        + ceiling
        + _table(["participant", *(f"w {n}" for n in names), "bias", "lapse"], rows)
    )


def _info_gain(report: Mapping[str, Any]) -> str:
    section = report["info_gain"]
    rows = [
        [
            r["feature"],
            r["role"],
            _num(r["info_gain"]),
            f"{r['paper']:g}" if r["paper"] else "≈ 0",
            "kept" if r["selected"] else "dropped",
        ]
        for r in section["features"]
    ]
    rank = section["ranking"]
    text = (
        f"<p>The paper's five most informative features have a mean gain of "
        f"{_num(rank['paper_top5_mean'])} bits here against {_num(rank['paper_dropped_mean'])} "
        f"for the five it dropped; {rank['paper_top5_in_top5']} of the paper's top five are in "
        "this run's top five.</p>"
    )
    if "pairs_ordered" in rank:
        text += (
            f"<p>{_pct(rank['pairs_ordered'], 0)} of (input, dropped) pairs are ranked input "
            "first. Several dropped features are proxies of inputs in this simulation (RCD of "
            "RCC, delta_smax of td, Nd of delta_social), so their gain is not zero here.</p>"
        )
    table = _table(
        ["feature", "operators", f"IG, {RUN_LABEL}", f"IG, {PAPER_LABEL}", "selection (this run)"],
        rows,
        left=2,
    )
    figure = _img(info_gain_comparison_figure(section), "information gain")
    proxies = ""
    if section.get("cue_proxies"):
        rows = [
            [r["feature"], r["cue"] or "—", _num(r["spearman"], 2)] for r in section["cue_proxies"]
        ]
        proxies = (
            "<p>What each feature stands in for: the scene cue it follows most closely on the "
            f"training decisions ({RUN_LABEL}).</p>"
            + _table(["feature", "closest cue", "Spearman ρ"], rows, left=2)
        )
    return text + f'<div class="pair">{table}{figure}</div>' + proxies


def _pca(report: Mapping[str, Any]) -> str:
    pca = report["pca"]
    rows = [
        [
            f"PC{c['component']}",
            _pct(c["explained_variance_ratio"]),
            ", ".join(f"{w['feature']} {w['weight']:+.2f}" for w in c["loadings"]),
            _num(c["correlation_with_D"], 2),
        ]
        for c in pca.get("components", [])
    ]
    return (
        f"<p>Correlation PCA on the {len(pca.get('input_features', []))} features the IG kept "
        f"({', '.join(pca.get('input_features', []))}) keeps {pca['n_components']} components "
        f"for 95 % of the variance ({RUN_LABEL}).</p>"
        + _table(["component", "variance", "largest loadings", "correlation with D"], rows)
    )


def _lopo(report: Mapping[str, Any]) -> str:
    lopo = report["lopo"]
    models = lopo["models"]
    budget = lopo["neat_budget"]
    paper_cv, run_cv = lopo["paper_cv"], lopo["this_run_cv"]
    rows = [
        [
            _MODEL_NAMES[m],
            _pct(models[m]["accuracy"]),
            _pct(run_cv.get(m)),
            _pct(paper_cv.get(m)),
        ]
        for m in ("rf", "svm", "neat")
    ]
    people = sorted(models["rf"]["per_participant"])
    per = [
        [q, str(models["rf"]["per_participant"][q]["n"])]
        + [_pct(models[m]["per_participant"][q]["accuracy"]) for m in ("rf", "svm", "neat")]
        for q in people
    ]
    return (
        "<p>Each model is trained on the training decisions of all participants but one and "
        "scored on that one's. RF and SVM keep the size and (C, γ) chosen on all the data; "
        f"NEAT runs {budget['regime']} with {budget['population']} genomes × "
        f"{budget['generations']} generations per fold. The paper reports no "
        "leave-one-participant-out figures; its 10-fold CV accuracy is the nearest.</p>"
        + _table(
            [
                "model",
                f"leave one out, {RUN_LABEL}",
                f"10-fold CV, {RUN_LABEL}",
                f"10-fold CV, {PAPER_LABEL}",
            ],
            rows,
        )
        + _table(["left out", "decisions", "RF", "SVM", "NEAT"], per)
    )


def _ceiling(report: Mapping[str, Any]) -> str:
    ceiling = report["ceiling"]

    scene = "rf_scene" in ceiling["pooled"]["learners"]
    columns = ("rf", "svm", "neat", *(("rf_scene",) if scene else ()))

    def row(name: str, entry: Mapping[str, Any]) -> list[str]:
        learners = entry["learners"]
        return [
            name,
            str(entry["n"]),
            _pct(entry["consistency"]),
            _pct(entry["most_likely_move"]),
            *(_pct(learners[m]) for m in columns),
        ]

    rows = [row(q, e) for q, e in ceiling["per_participant"].items()]
    rows.append(row("all", ceiling["pooled"]))
    paper = ceiling["paper_table4"]
    rows.append(
        [PAPER_LABEL, "", "", "", *(_pct(paper.get(m)) if m in paper else "" for m in columns)]
    )
    note = (
        " <b>RF on the scene</b>: the same forest trained on the operators' scene cues "
        "instead of the 13 features, what a learner that sees the picture reaches."
        if scene
        else ""
    )
    return (
        f"<p>Every decision played in the unseen scenario {ceiling['scenario']} during the "
        "test phase. <b>Consistency</b>: how often the same operator, replayed on the same "
        "situation with a different noise draw, makes the same move. <b>Most likely "
        "move</b>: how often the move the operator's own rule favours is the move it made, "
        "the accuracy of a learner that knew the rule. A learner can beat consistency (it "
        "predicts the likelier move every time) but not, on average, the most likely move."
        + note
        + "</p>"
        + _table(
            [
                "operator",
                "decisions",
                "consistency",
                "most likely move",
                "RF",
                "SVM",
                "NEAT",
                *(("RF on the scene",) if scene else ()),
            ],
            rows,
        )
    )


def _confusion_block(name: str, section: Mapping[str, Any], cv: Mapping[str, Any]) -> str:
    def matrix(entry: Mapping[str, Any], label: str, accuracy: float) -> str:
        m = entry["matrix"]
        rows = [
            ["C original", str(m[0][0]), str(m[0][1])],
            ["D original", str(m[1][0]), str(m[1][1])],
        ]
        return (
            f"<div><b>{html.escape(label)}</b> (accuracy {_pct(accuracy)})"
            + _table(["", "C classified", "D classified"], rows)
            + "</div>"
        )

    return (
        f'<h3>{_MODEL_NAMES[name]}</h3><div class="pair">'
        + matrix(section["this_run"], RUN_LABEL, cv["accuracy"])
        + matrix(section["paper"], PAPER_LABEL, cv["paper"])
        + "</div>"
    )


def _table4(report: Mapping[str, Any]) -> str:
    table = report["table4"]
    scenarios = [s for s in "abcd" if s in table["scenarios"]]
    header = [
        "model",
        "source",
        *(f"scene {s}" + (" (unseen)" if s in table["unseen"] else "") for s in scenarios),
    ]
    rows = []
    for model in ("svm", "rf", "neat"):
        rows.append(
            [
                _MODEL_NAMES[model],
                RUN_LABEL,
                *(_pct(table["accuracy"][model][s], 2) for s in scenarios),
            ]
        )
        rows.append(["", PAPER_LABEL, *(_pct(table["paper"][model][s], 2) for s in scenarios)])
    rows.append(["test decisions", RUN_LABEL, *(str(table["n"][s]) for s in scenarios)])
    regimes = report["neat"]["table4_by_regime"]
    regime_rows = [[r, *(_pct(acc[s], 2) for s in scenarios)] for r, acc in regimes.items()]
    return (
        _table(header, rows, left=2)
        + _img(table4_figure(table), "Table 4")
        + f"<p>NEAT per regime, {RUN_LABEL} (the simplification champion is NEAT above, "
        "as in §5):</p>" + _table(["regime", *(f"scene {s}" for s in scenarios)], regime_rows)
    )


def render_html(report: Mapping[str, Any], *, timings: Mapping[str, Any] | None = None) -> str:
    """The whole page as a string."""
    rf, svm, neat = report["rf"], report["svm"], report["neat"]
    paper_svm = svm["paper"]
    best = svm["best"]
    family = html.escape(str(report["operators"].get("family", "paper-like")))
    parts = [
        '<!DOCTYPE html><html lang="en"><head><meta charset="utf-8">',
        "<title>giveway reproduce</title>",
        f"<style>{_CSS}</style></head><body>",
        "<h1>Reproducing the paper with scripted operators</h1>",
        f'<p class="note">The decisions here were made by <b>scripted {family} operators</b>, '
        "a stand-in for the paper's 12 human participants, not a claim about people. "
        f'Numbers and figures marked <span class="paper">{PAPER_LABEL}</span> are the paper\'s; '
        f'those marked <span class="run">{RUN_LABEL}</span> were measured in this run.</p>',
        "<h2>Protocol</h2>",
        _summary(report, timings),
        "<h2>The scripted operators</h2>",
        _operators(report),
        "<h2>Information gain (§4.1.2)</h2>",
        _info_gain(report),
        "<h2>Principal components (§4.1.3)</h2>",
        _pca(report),
        "<h2>Random forest: OOB error by size (§4.2.3)</h2>",
        f"<p>{RUN_LABEL}: best {rf['best_n_estimators']} trees, OOB error "
        f"{_num(rf['best_oob_error'], 4)}. {PAPER_LABEL}: "
        f"{rf['paper']['best_n_estimators']} trees, {rf['paper']['best_oob_error']}.</p>",
        _img(rf_oob_comparison_figure(rf), "random forest OOB error"),
        "<h2>Confusion matrices, 10-fold cross-validation on the training decisions</h2>",
        _confusion_block("rf", report["confusion"]["rf"], report["cv"]["rf"]),
        _confusion_block("svm", report["confusion"]["svm"], report["cv"]["svm"]),
        "<h2>SVM grid (§4.2.3)</h2>",
        f"<p>{RUN_LABEL}: C = 2^{best['log2_C']:g}, γ = 2^{best['log2_gamma']:g} "
        f"(CV accuracy {_pct(best['cv_accuracy'])}). {PAPER_LABEL}: C = 2^{paper_svm['log2_C']}, "
        f"γ = 2^{paper_svm['log2_gamma']} (about 75 %).</p>",
        _img(svm_grid_comparison_figure(svm), "SVM grid"),
        "<h2>NEAT (§5): Figures 3 and 4</h2>",
        f'<p class="caption">{PAPER_LABEL}: simplification kept the smallest networks over '
        "the run (Figure 3) and its champion was chosen (Figure 4); the paper's curves are "
        f"printed as images only, so the figures below show {RUN_LABEL} alone. "
        "Size = enabled connections + hidden nodes, averaged over the population.</p>",
        _img(
            _neat_figure(neat_complexity_figure(neat), "Figure 3: mean genome size"),
            "Figure 3",
        ),
        _img(_neat_figure(neat_fitness_figure(neat), "Figure 4: champion fitness"), "Figure 4"),
        "<h2>Table 4: accuracy per scenario on the test decisions (§6)</h2>",
        _table4(report),
        "<h2>Leave one participant out</h2>",
        _lopo(report),
        "<h2>The unseen scenario against each operator's own consistency</h2>",
        _ceiling(report),
        "</body></html>",
    ]
    return "\n".join(parts) + "\n"


def write_html(
    report: Mapping[str, Any], path: str | Path, *, timings: Mapping[str, Any] | None = None
) -> Path:
    """Write :func:`render_html` to ``path``; returns it."""
    out = Path(path)
    out.write_text(render_html(report, timings=timings), encoding="utf-8")
    return out

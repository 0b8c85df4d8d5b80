// Admins' workbench: start train/score/simulate/agreement jobs, watch their progress
// (polled), cancel them, and read a job's results with the learners' figures.
import { errorText, get, h, meter, num, pill, post, table } from "./api.js";

const POLL_MS = 1000;
const DONE = new Set(["done", "failed", "cancelled"]);
// A running job's message ends with the worker's estimate of the time left (study/job_tasks.py).
const TIME_LEFT = / · (about .+ left)$/;

export function duration(seconds) {
  const s = Math.max(0, Math.round(seconds));
  if (s < 60) return `${s} s`;
  const minutes = Math.floor(s / 60);
  if (minutes < 10) return `${minutes} min ${String(s % 60).padStart(2, "0")} s`;
  if (minutes < 60) return `${minutes} min`;
  return `${Math.floor(minutes / 60)} h ${String(minutes % 60).padStart(2, "0")} min`;
}

// What a job's row says about time: how long it has run (or ran), and the estimate left.
export function jobTiming(job, now = Date.now()) {
  const match = DONE.has(job.status) ? null : TIME_LEFT.exec(job.message || "");
  const message = match ? job.message.slice(0, match.index) : job.message || "";
  let elapsed = "";
  if (job.started_at) {
    const end = job.finished_at ? Date.parse(job.finished_at) : now;
    const took = duration((end - Date.parse(job.started_at)) / 1000);
    elapsed = job.finished_at ? `took ${took}` : `running ${took}`;
  }
  return { message, elapsed, left: match ? match[1] : "" };
}

function field(label, input) {
  return h("label", {}, label, input);
}

function jobForm(models, studies, onStarted) {
  const kind = h("select", { id: "job-kind" }, ["train", "score", "simulate", "agreement"].map((k) => h("option", { value: k }, k)));
  const study = h("select", { id: "job-study" }, h("option", { value: "" }, "all stored decisions"),
    studies.map((s) => h("option", { value: String(s.id) }, `${s.id}: ${s.name}`)));
  const decided = h("select", { id: "job-decided-by" }, h("option", { value: "" }, "anyone"), ["human", "bot", "model"].map((d) => h("option", { value: d }, d)));
  const learner = h("select", { id: "job-learner" }, ["rf", "svm", "neat", "all"].map((l) => h("option", { value: l }, l)));
  const regime = h("select", { id: "job-regime" }, ["simplification", "complexification", "blended", "all"].map((r) => h("option", { value: r }, r)));
  const population = h("input", { id: "job-population", type: "number", value: "500", min: "2" });
  const generations = h("input", { id: "job-generations", type: "number", value: "150", min: "1" });
  const folds = h("input", { id: "job-cv-folds", type: "number", value: "10", min: "2" });
  const trainScenarios = h("input", { id: "job-train-scenarios", value: "a,b,d" });
  const seed = h("input", { id: "job-seed", type: "number", value: "0" });
  const name = h("input", { id: "job-name", placeholder: "label of the models" });
  const model = h("select", { id: "job-model" }, models.map((m) => h("option", { value: String(m.id) }, `${m.id}: ${m.name}`)));
  const runs = h("input", { id: "job-runs", type: "number", value: "10", min: "1" });
  const extra = h("textarea", { id: "job-extra", placeholder: '{"figures": true}' });
  const error = h("p", { class: "error", id: "job-error" });
  const groups = {
    train: h("div", { class: "grid" }, field("Learner", learner), field("NEAT regime", regime), field("Population", population),
      field("Generations", generations), field("CV folds", folds), field("Train scenarios", trainScenarios), field("Name", name)),
    model: h("div", { class: "grid" }, field("Model", model)),
    simulate: h("div", { class: "grid" }, field("Runs per scenario", runs)),
  };
  const show = () => {
    groups.train.hidden = kind.value !== "train";
    groups.model.hidden = kind.value === "train";
    groups.simulate.hidden = kind.value !== "simulate";
  };
  kind.addEventListener("change", show);
  show();
  const start = async (event) => {
    event.preventDefault();
    error.textContent = "";
    let params;
    try {
      params = JSON.parse(extra.value || "{}");
    } catch {
      error.textContent = "The extra parameters are not valid JSON.";
      return;
    }
    const dataset = {};
    if (study.value) dataset.study_id = Number(study.value);
    if (decided.value) dataset.decided_by = decided.value;
    if (kind.value === "train") {
      Object.assign(params, {
        learner: learner.value, regime: regime.value, population: Number(population.value), generations: Number(generations.value),
        cv_folds: Number(folds.value), seed: Number(seed.value), train_scenarios: trainScenarios.value.split(",").map((s) => s.trim()).filter(Boolean),
        ...(name.value ? { name: name.value } : {}), dataset: { ...dataset, ...(params.dataset || {}) },
      }, params);
    } else if (kind.value === "simulate") {
      Object.assign(params, { model_id: Number(model.value), runs_per_scenario: Number(runs.value),
        seed: Number(seed.value),
        ...(study.value ? { study_id: Number(study.value) } : {}) }, params);
    } else {
      Object.assign(params, { model_id: Number(model.value), dataset: { ...dataset, ...(params.dataset || {}) } }, params);
    }
    try {
      const job = await post("/api/jobs", { kind: kind.value, params });
      onStarted(job);
    } catch (caught) {
      error.textContent = errorText(caught);
    }
  };
  return h("form", { class: "card stack", id: "job-form", onsubmit: start },
    h("h3", {}, "Start a job"),
    h("div", { class: "grid" }, field("Kind", kind), field("Dataset: study", study), field("Dataset: decided by", decided), field("Seed", seed)),
    groups.train, groups.model, groups.simulate,
    field("Extra parameters (JSON, win over the fields; see docs/jobs.md)", extra),
    h("div", { class: "row" }, h("button", { class: "primary", type: "submit", id: "job-start" }, "Start")), error);
}

function jobRow(job, reload) {
  const cancel = DONE.has(job.status) ? "" : h("button", { class: "small danger", onclick: async () => { await post(`/api/jobs/${job.id}/cancel`); reload(); } }, "cancel");
  const timing = jobTiming(job);
  return h("tr", { "data-job": String(job.id), "data-status": job.status },
    h("td", {}, h("a", { href: `#/jobs/${job.id}` }, String(job.id))), h("td", {}, job.kind), h("td", {}, pill(job.status)),
    h("td", {}, meter(job.progress), " ", h("span", { class: "progress-value" }, `${Math.round(100 * job.progress)} %`)),
    h("td", { class: "job-time" }, timing.elapsed, timing.left ? h("div", { class: "job-left muted" }, timing.left) : null),
    h("td", { class: "job-message" }, job.error || timing.message), h("td", {}, new Date(job.created_at).toLocaleString()), h("td", {}, cancel));
}

export async function jobsView(view) {
  const [{ models }, { studies }] = await Promise.all([get("/api/models"), get("/api/studies")]);
  const body = h("tbody", { id: "job-rows" });
  let stopped = false;
  let timer = null;
  const refresh = async () => {
    clearTimeout(timer);
    const { jobs } = await get("/api/jobs?limit=50");
    body.replaceChildren(...jobs.map((j) => jobRow(j, refresh)));
    if (!stopped) timer = setTimeout(refresh, POLL_MS);
  };
  view.replaceChildren(h("h2", {}, "Jobs"),
    jobForm(models, studies, () => refresh()),
    h("table", {}, h("thead", {}, h("tr", {}, ["id", "kind", "status", "progress", "time", "message", "created", ""].map((t) => h("th", {}, t)))), body));
  await refresh();
  return () => {
    stopped = true;
    clearTimeout(timer);
  };
}

function accuracyTable(section, id) {
  const models = Object.keys(section.accuracy || {});
  const rows = models.map((m) => [m, ...section.scenarios.map((s) => num(section.accuracy[m][s])), num(section.overall[m])]);
  const header = ["model", ...section.scenarios.map((s) => `${s}${(section.trained_on || []).includes(s) ? "" : " (unseen)"} n=${section.n[s]}`), "overall"];
  const t = table(header, rows);
  t.id = id;
  return t;
}

function confusionTables(confusion) {
  return Object.entries(confusion || {}).map(([name, c]) =>
    h("div", {}, h("h4", {}, name), table(["", ...c.labels.map((l) => `${l} ${c.columns || "predicted"}`)], c.matrix.map((row, i) => [`${c.labels[i]} ${c.rows || "true"}`, ...row.map(String)]))));
}

async function trainResults(job, result) {
  const { figures } = await get(`/api/jobs/${job.id}/figures`);
  const report = result.report || {};
  const { models } = await get("/api/models");
  const mine = models.filter((m) => m.job_id === job.id);
  const spread = (xs) => (xs && xs.length > 1 ? Math.sqrt(xs.reduce((a, x) => a + (x - xs.reduce((b, y) => b + y, 0) / xs.length) ** 2, 0) / (xs.length - 1)) : null);
  const cv = Object.entries(report.cv || {}).map(([name, r]) => [name, num(r.accuracy), num(spread(r.fold_accuracies)), String(r.n_splits ?? "")]);
  return [
    h("section", { class: "card" }, h("h3", {}, "Models"),
      table(["id", "name", "learner", "", ""], mine.map((m) => [String(m.id), m.name, m.learner, m.active ? pill("active") : "",
        m.active ? "" : h("button", { class: "small activate", "data-model": String(m.id), onclick: async (e) => { await post(`/api/models/${m.id}/activate`); e.target.replaceWith(pill("active")); } }, "activate")]))),
    report.scenario_table ? h("section", { class: "card" }, h("h3", {}, "Table 4: accuracy per scenario (held-out rows)"), accuracyTable(report.scenario_table, "table4")) : null,
    cv.length ? h("section", { class: "card" }, h("h3", {}, "Cross-validation"), table(["model", "accuracy", "sd", "folds"], cv)) : null,
    h("section", { class: "card" }, h("h3", {}, "Figures"),
      figures.length ? h("div", { class: "figures", id: "figures" }, figures.filter((f) => f.endsWith(".svg")).map((f) =>
        h("figure", {}, h("img", { src: `/api/jobs/${job.id}/figures/${f}`, alt: f, loading: "lazy" }),
          h("figcaption", {}, f.replace(".svg", "").replace(/_/g, " "), " · ", h("a", { href: `/api/jobs/${job.id}/figures/${f.replace(".svg", ".png")}` }, "PNG")))))
        : h("p", { class: "muted" }, "This job wrote no figures (figures: false).")),
    h("section", { class: "card" }, h("h3", {}, "Confusion matrices"), h("div", { class: "grid" }, confusionTables((report.confusion || {}).held_out))),
  ];
}

export function simulateTable(result) {
  const figures = ["mission_time_s", "time_delay_s", "social_cost", "contacts"];
  return table(["source", "scenario", "runs", "goal", ...figures, "games / conflict", "C share"],
    (result.table || []).map((r) => [r.source, r.scenario, String(r.n_runs), num(r.goal_rate, 2),
      ...figures.map((f) => (r[f] && r[f].mean !== null ? `${num(r[f].mean, 1)} ± ${num(r[f].sd, 1)}` : "–")),
      r.games_per_conflict ? num(r.games_per_conflict.mean, 2) : "–", num(r.cooperation_rate, 2)]));
}

export function agreementTable(result) {
  const rows = [["overall", result.overall]];
  for (const key of ["by_scenario", "by_decided_by", "by_participant"]) {
    for (const [name, t] of Object.entries(result[key] || {})) rows.push([`${key.slice(3)} ${name}`, t]);
  }
  return table(["group", "decisions", "agree", "agreement"], rows.map(([n, t]) => [n, String(t.n), String(t.agree), num(t.agreement)]));
}

export async function jobView(view, jobId) {
  let stopped = false;
  let timer = null;
  const render = async () => {
    const job = await get(`/api/jobs/${jobId}`);
    const result = job.result || {};
    const timing = jobTiming(job);
    const parts = [
      h("div", { class: "row" }, h("h2", {}, `Job ${job.id} · ${job.kind}`), pill(job.status), meter(job.progress),
        h("span", { id: "job-progress" }, `${Math.round(100 * job.progress)} %`),
        h("span", { id: "job-elapsed", class: "muted" }, timing.elapsed),
        timing.left ? h("span", { id: "job-left" }, timing.left) : null,
        DONE.has(job.status) ? null : h("button", { class: "small danger", id: "job-cancel", onclick: async () => { await post(`/api/jobs/${job.id}/cancel`); } }, "cancel")),
      h("p", { id: "job-message" }, job.error || timing.message),
      h("details", {}, h("summary", {}, "parameters"), h("pre", {}, JSON.stringify(job.params, null, 1))),
    ];
    if (job.status === "done") {
      if (job.kind === "train") parts.push(...(await trainResults(job, result)));
      if (job.kind === "score") parts.push(h("section", { class: "card" }, h("h3", {}, "Accuracy per scenario"), accuracyTable(result.table, "score-table"), ...confusionTables(result.table.confusion)));
      if (job.kind === "simulate") parts.push(h("section", { class: "card" }, h("h3", {}, "The model driving beside the stored runs"), simulateTable(result)));
      if (job.kind === "agreement") parts.push(h("section", { class: "card" }, h("h3", {}, "Agreement with the stored decisions"), agreementTable(result),
        h("p", { class: "muted" }, `replay: ${result.replay.runs} runs, ${result.replay.decisions} decisions, max feature difference ${result.replay.max_feature_diff}`)));
    }
    if (job.status === "failed" && result.traceback) parts.push(h("pre", { class: "card" }, result.traceback));
    view.replaceChildren(...parts.filter(Boolean));
    if (!stopped && !DONE.has(job.status)) timer = setTimeout(() => render().catch((e) => { view.append(h("p", { class: "error" }, errorText(e))); }), POLL_MS);
  };
  await render();
  return () => {
    stopped = true;
    clearTimeout(timer);
  };
}

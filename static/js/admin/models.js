import { get, h, num, pill, post, table } from "./api.js";
import { agreementTable, simulateTable } from "./jobs.js";

export async function modelsView(view) {
  const { models } = await get("/api/models");
  const rows = models.map((m) => {
    const cv = m.metrics && m.metrics.cv ? num(m.metrics.cv.mean_accuracy ?? m.metrics.cv.accuracy) : "–";
    return [String(m.id), m.name, m.learner, num(m.metrics ? m.metrics.training_accuracy : null), cv,
      m.job_id ? h("a", { href: `#/jobs/${m.job_id}` }, `job ${m.job_id}`) : "", m.active ? pill("active") : "",
      m.active ? "" : h("button", { class: "small", onclick: async () => { await post(`/api/models/${m.id}/activate`); modelsView(view); } }, "activate")];
  });
  view.replaceChildren(h("h2", {}, "Models"),
    h("p", { class: "muted" }, "The active model drives the robot in studies whose condition is \"a model decides\" (unless the study names its own)."),
    models.length ? table(["id", "name", "learner", "train acc.", "CV acc.", "trained by", "", ""], rows) : h("p", { class: "muted" }, "No model yet: start a train job."));
}

/** Models beside the humans: every finished simulate and agreement job, side by side. */
export async function compareView(view) {
  const [sims, agreements] = await Promise.all([get("/api/jobs?kind=simulate&status=done&limit=20"), get("/api/jobs?kind=agreement&status=done&limit=20")]);
  const full = async (list) => Promise.all(list.jobs.map((j) => get(`/api/jobs/${j.id}`)));
  const [simJobs, agreeJobs] = await Promise.all([full(sims), full(agreements)]);
  view.replaceChildren(h("h2", {}, "Models and humans"),
    h("h3", {}, "Driving: the model's crossings beside the stored runs (simulate jobs)"),
    simJobs.length ? simJobs.map((j) => h("section", { class: "card" }, h("h4", {}, `${j.result.model.name} · job ${j.id}`), simulateTable(j.result)))
      : h("p", { class: "muted" }, "No finished simulate job."),
    h("h3", {}, "Choosing: the model on the situations people saw (agreement jobs)"),
    agreeJobs.length ? h("div", { class: "grid" }, agreeJobs.map((j) => h("section", { class: "card" }, h("h4", {}, `${j.result.model.name} · job ${j.id}`), agreementTable(j.result))))
      : h("p", { class: "muted" }, "No finished agreement job."));
}

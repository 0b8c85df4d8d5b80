// The experimenters' single page: hash routes to views; each view renders into #view and
// may return a stop() function (polling views stop when the route changes).
import { errorText, get, h, post } from "./api.js";
import { studiesView, studyView, newStudyView } from "./studies.js";
import { monitorView } from "./monitor.js";
import { datasetView } from "./dataset.js";
import { replayView } from "./replay.js";
import { usersView, tokensView } from "./accounts.js";
import { jobsView, jobView } from "./jobs.js";
import { modelsView, compareView } from "./models.js";

const ROUTES = [
  [/^#\/studies\/?$/, studiesView],
  [/^#\/studies\/new$/, newStudyView],
  [/^#\/studies\/(\d+)$/, studyView],
  [/^#\/studies\/(\d+)\/monitor$/, monitorView],
  [/^#\/studies\/(\d+)\/data$/, datasetView],
  [/^#\/runs\/(\d+)\/replay$/, replayView],
  [/^#\/users$/, usersView],
  [/^#\/tokens$/, tokensView],
  [/^#\/jobs$/, jobsView],
  [/^#\/jobs\/(\d+)$/, jobView],
  [/^#\/models$/, modelsView],
  [/^#\/compare$/, compareView],
];

export const session = { user: null };
let stopCurrent = null;

async function route() {
  if (stopCurrent) stopCurrent();
  stopCurrent = null;
  const hash = window.location.hash || "#/studies";
  const view = document.getElementById("view");
  for (const link of document.querySelectorAll("#nav a")) {
    link.classList.toggle("active", hash.startsWith(link.getAttribute("href")));
  }
  for (const [pattern, render] of ROUTES) {
    const match = hash.match(pattern);
    if (!match) continue;
    view.replaceChildren(h("p", {}, "Loading…"));
    try {
      const stop = await render(view, ...match.slice(1).map(Number));
      if (typeof stop === "function") stopCurrent = stop;
    } catch (error) {
      view.replaceChildren(h("p", { class: "error" }, errorText(error)));
    }
    return;
  }
  window.location.hash = "#/studies";
}

async function start() {
  const me = await get("/api/auth/me");
  session.user = me.user;
  document.getElementById("whoami").textContent = `${me.user.email} (${me.user.role})`;
  document.body.classList.toggle("is-admin", me.user.role === "admin");
  document.getElementById("logout").addEventListener("click", async () => {
    await post("/api/auth/logout");
    window.location.href = "/login";
  });
  window.addEventListener("hashchange", route);
  await route();
}

start();

import { errorText, get, h, pill, post, table } from "./api.js";

const POLL_MS = 2000;

function when(iso) {
  if (!iso) return "–";
  const seconds = Math.round((Date.now() - Date.parse(iso)) / 1000);
  return seconds < 90 ? `${seconds} s ago` : seconds < 5400 ? `${Math.round(seconds / 60)} min ago` : new Date(iso).toLocaleString();
}

// A participant who lost their browser: the next open-link visit with their ID takes over.
function releaseButton(studyId, p) {
  if (!p.label) return null;
  const release = async (event) => {
    if (!window.confirm(`Release ${p.label}? The next visit of the open link with this ID continues as this participant.`)) return;
    await post(`/api/studies/${studyId}/participants/${p.id}/release`);
    event.target.replaceWith("released");
  };
  return h("button", { class: "small release", onclick: release }, "release ID");
}

function row(studyId, p) {
  const current = p.current_run;
  const run = current ? `${current.position}: ${current.scenario}${current.practice ? " (practice)" : ""} · ${current.status}` : "–";
  const game = p.current_game !== null ? `game ${p.current_game} waiting${p.waiting_s ? ` ${Math.round(p.waiting_s)} s` : ""}`
    : current ? `${current.decisions} decided` : "–";
  const replays = p.runs.filter((r) => r.decisions > 0 || r.status === "finished")
    .map((r) => h("a", { href: `#/runs/${r.id}/replay`, class: "replay-link" }, `▶${r.position}`));
  return h("tr", { "data-participant": String(p.id), "data-state": p.state },
    h("td", {}, String(p.id)), h("td", {}, p.label || ""), h("td", {}, pill(p.state)),
    h("td", {}, `${p.runs_done} / ${p.runs_total}`), h("td", {}, run), h("td", {}, game),
    h("td", { class: "num decisions" }, String(p.decisions)), h("td", {}, when(p.last_seen_at)),
    h("td", {}, p.completion_code || ""), h("td", {}, h("span", { class: "row" }, replays)),
    h("td", {}, releaseButton(studyId, p)));
}

export async function monitorView(view, studyId) {
  const study = await get(`/api/studies/${studyId}`);
  const body = h("tbody", { id: "monitor-rows" });
  const status = h("p", { class: "muted", id: "monitor-status" });
  const summary = h("p", { id: "monitor-summary" });
  view.replaceChildren(
    h("div", { class: "row" }, h("h2", {}, `Monitor · ${study.name}`),
      h("a", { class: "button", href: `#/studies/${studyId}` }, "Study"), h("a", { class: "button", href: `#/studies/${studyId}/data` }, "Dataset")),
    summary,
    h("table", {}, h("thead", {}, h("tr", {}, ["id", "label", "state", "runs", "current run", "game", "decisions", "seen", "code", "replay", ""].map((t) => h("th", {}, t)))), body),
    status);
  let timer = null;
  let stopped = false;
  const refresh = async () => {
    try {
      const data = await get(`/api/studies/${studyId}/monitor`);
      body.replaceChildren(...data.participants.map((p) => row(studyId, p)));
      const counts = {};
      for (const p of data.participants) counts[p.state] = (counts[p.state] || 0) + 1;
      summary.textContent = `${data.participants.length} participants · ` +
        Object.entries(counts).map(([k, v]) => `${v} ${k}`).join(" · ");
      status.textContent = `updated ${new Date().toLocaleTimeString()} (every ${POLL_MS / 1000} s)`;
    } catch (error) {
      status.textContent = errorText(error);
    }
    if (!stopped) timer = setTimeout(refresh, POLL_MS);
  };
  await refresh();
  return () => {
    stopped = true;
    clearTimeout(timer);
  };
}

export { table };

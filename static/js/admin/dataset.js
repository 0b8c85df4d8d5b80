import { get, h, num, table } from "./api.js";

const FORMATS = [["csv", "CSV"], ["jsonl", "JSON Lines"], ["parquet", "Parquet"], ["arff", "Weka ARFF"]];
const SVG = "http://www.w3.org/2000/svg";

function svg(tag, attrs, text) {
  const node = document.createElementNS(SVG, tag);
  for (const [k, v] of Object.entries(attrs)) node.setAttribute(k, String(v));
  if (text !== undefined) node.textContent = text;
  return node;
}

/** Reaction-time histogram as an SVG bar chart (bins from the server). */
export function histogram(rt, width = 640, height = 220) {
  const root = svg("svg", { viewBox: `0 0 ${width} ${height}`, width, height, id: "rt-histogram", role: "img" });
  if (!rt.n) {
    root.append(svg("text", { x: 10, y: 20 }, "no reaction times (no human decisions match)"));
    return root;
  }
  const left = 40, bottom = 30, top = 10;
  const plotW = width - left - 10, plotH = height - top - bottom;
  const max = Math.max(...rt.counts, 1);
  const barW = plotW / rt.counts.length;
  rt.counts.forEach((count, i) => {
    const barH = (count / max) * plotH;
    const bar = svg("rect", { x: left + i * barW + 1, y: top + plotH - barH, width: Math.max(1, barW - 2), height: barH, fill: "#2b8a3e", class: "bar" });
    bar.append(svg("title", {}, `${rt.edges[i]}–${rt.edges[i + 1]} ms: ${count}`));
    root.append(bar);
  });
  root.append(svg("line", { x1: left, y1: top + plotH, x2: left + plotW, y2: top + plotH, stroke: "#868e96" }));
  for (const i of [0, Math.floor(rt.counts.length / 2), rt.counts.length]) {
    root.append(svg("text", { x: left + i * barW, y: height - 12, "text-anchor": "middle" }, `${Math.round(rt.edges[i])}`));
  }
  root.append(svg("text", { x: left + plotW, y: height - 1, "text-anchor": "end" }, "reaction time (ms)"));
  root.append(svg("text", { x: 4, y: top + 10 }, String(max)));
  return root;
}

function balanceRows(groups, label) {
  return Object.entries(groups).map(([key, g]) => [label(key), String(g.rows), String(g.C), String(g.D), num(g.rows ? g.C / g.rows : null)]);
}

export async function datasetView(view, studyId) {
  const study = await get(`/api/studies/${studyId}`);
  const scenario = h("select", { id: "filter-scenario" }, h("option", { value: "" }, "all scenarios"),
    study.scenario_order.filter((s, i, a) => a.indexOf(s) === i).map((s) => h("option", { value: s }, s)));
  const participant = h("input", { id: "filter-participant", type: "number", min: "1", placeholder: "participant id" });
  const decided = h("select", { id: "filter-decided-by" }, h("option", { value: "" }, "anyone"),
    ["human", "bot", "model"].map((d) => h("option", { value: d }, d)));
  const practice = h("input", { type: "checkbox", id: "filter-practice" });
  const content = h("div", {});
  const exports = h("div", { class: "row", id: "export-links" });
  const query = () => {
    const params = new URLSearchParams();
    if (scenario.value) params.set("scenario", scenario.value);
    if (participant.value) params.set("participant", participant.value);
    if (decided.value) params.set("decided_by", decided.value);
    if (practice.checked) params.set("include_practice", "true");
    return params;
  };
  const refresh = async () => {
    const params = query();
    const stats = await get(`/api/studies/${studyId}/stats?${params}`);
    exports.replaceChildren(h("strong", {}, "Export:"), ...FORMATS.map(([fmt, name]) => {
      const p = new URLSearchParams(params);
      p.set("format", fmt);
      return h("a", { class: "button", id: `export-${fmt}`, href: `/api/studies/${studyId}/export?${p}`, download: "" }, name);
    }));
    const rt = stats.reaction_time;
    content.replaceChildren(
      h("p", { id: "dataset-summary" }, `${stats.rows} decisions in ${stats.runs} runs · C ${stats.balance.C} / D ${stats.balance.D}`),
      h("div", { class: "grid" },
        h("section", { class: "card" }, h("h3", {}, "Per scenario"),
          table(["scenario", "rows", "C", "D", "C share"], balanceRows(stats.by_scenario, (k) => k))),
        h("section", { class: "card" }, h("h3", {}, "Who decided"),
          table(["decided by", "rows", "C", "D", "C share"], balanceRows(stats.by_decided_by, (k) => k)))),
      h("section", { class: "card" }, h("h3", {}, "Reaction times (humans)"),
        h("p", { class: "muted" }, rt.n ? `n = ${rt.n}, median ${num(rt.median_ms, 0)} ms, mean ${num(rt.mean_ms, 0)} ms, ${rt.slower} slower than the last bar` : ""),
        histogram(rt)),
      h("section", { class: "card" }, h("h3", {}, "Per participant"),
        table(["participant", "rows", "C", "D", "C share"], balanceRows(stats.by_participant, (k) => k))));
  };
  for (const input of [scenario, participant, decided, practice]) input.addEventListener("change", refresh);
  const dictionary = await get("/api/dictionary");
  view.replaceChildren(
    h("div", { class: "row" }, h("h2", {}, `Dataset · ${study.name}`), h("a", { class: "button", href: `#/studies/${studyId}/monitor` }, "Monitor")),
    h("div", { class: "row card" }, scenario, participant, decided, h("label", { class: "inline" }, practice, "include practice runs")),
    exports, content,
    h("section", { class: "card", id: "dictionary" }, h("h3", {}, "Data dictionary"), h("p", { class: "muted" }, dictionary.cost_units),
      table(["column", "kind", "type", "unit", "meaning"], dictionary.columns.map((c) => [h("code", {}, c.name), c.kind, c.type, c.unit || "", c.meaning]))));
  await refresh();
}

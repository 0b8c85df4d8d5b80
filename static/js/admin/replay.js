// Replay of a stored run on the participants' canvas: frames from the server's replay
// (sim rebuilt from seed and moves), game to game, with each move and the hidden payoffs.
import { MarketRenderer } from "../canvas.js";
import { get, h, num, table } from "./api.js";

const FRAME_MS = 100; // playback speed between games: one stored frame per tick

function payoffTable(game) {
  const p = game.payoffs;
  const cell = (r, o) => `${num(p["R" + r + o], 2)} / ${num(p["O" + r + o], 2)}`;
  return h("div", {},
    h("p", { class: "muted" }, "costs robot / principal opponent (lower is better), by (robot move, opponent move)"),
    h("table", { class: "payoffs", id: "payoffs" },
      h("thead", {}, h("tr", {}, h("th", {}, "robot \\ opponent"), h("th", {}, "C"), h("th", {}, "D"))),
      h("tbody", {},
        h("tr", {}, h("th", {}, "C (give way)"), h("td", {}, cell("C", "C")), h("td", {}, cell("C", "D"))),
        h("tr", {}, h("th", {}, "D (keep going)"), h("td", {}, cell("D", "C")), h("td", {}, cell("D", "D"))))),
    table(["feature", "value"], ["Nd", "delta_mission", "delta_social", "delta_smax", "td"].map((k) => [k, num(p[k], 3)])));
}

export async function replayView(view, runId) {
  const data = await get(`/api/runs/${runId}/replay`);
  const canvas = h("canvas", { id: "replay-canvas", width: "1000", height: "750" });
  const renderer = new MarketRenderer(canvas);
  renderer.setMap(data.map);
  const slider = h("input", { type: "range", min: "0", max: String(data.frames.length - 1), value: "0", id: "replay-slider", style: "flex: 1" });
  const info = h("div", { class: "card", id: "replay-game" });
  const label = h("span", { id: "replay-position", class: "muted" });
  const gameAt = (frame) => {
    let found = null;
    for (const g of data.games) if (g.frame <= frame) found = g;
    return found;
  };
  let frame = 0;
  let timer = null;
  const show = (index) => {
    frame = Math.max(0, Math.min(data.frames.length - 1, index));
    slider.value = String(frame);
    renderer.draw(data.frames[frame]);
    const game = gameAt(frame);
    const exact = game && game.frame === frame;
    label.textContent = `frame ${frame + 1}/${data.frames.length} · t = ${num(data.frames[frame].t, 1)} s`;
    if (!game) {
      info.replaceChildren(h("h3", {}, "Before the first game"), h("p", { class: "muted" }, `${data.games.length} games in this run`));
      return;
    }
    const d = game.decision;
    info.replaceChildren(
      h("h3", {}, `Game ${game.decision_index + 1} of ${data.games.length}`, exact ? "" : " (after)"),
      h("p", {}, `conflict ${game.conflict_index}, game ${game.game_index} · ${game.opponents.length} opponent(s)${game.urgent ? " · urgent" : ""}`),
      d ? h("p", {}, "Move: ", h("span", { class: "move", id: "replay-move" }, d.label === "C" ? "C — gave way" : "D — kept going"),
        h("br"), `decided by ${d.decided_by}${d.operator ? ` (${d.operator})` : ""}${d.reaction_time_ms !== null ? ` in ${Math.round(d.reaction_time_ms)} ms` : ""}`)
        : h("p", { class: "muted" }, "Not answered (the run stopped here)."),
      payoffTable(game));
  };
  const stepGame = (direction) => {
    stop();
    const frames = data.games.map((g) => g.frame);
    const target = direction > 0 ? frames.find((f) => f > frame) : [...frames].reverse().find((f) => f < frame);
    show(target !== undefined ? target : direction > 0 ? data.frames.length - 1 : 0);
  };
  const stop = () => {
    clearInterval(timer);
    timer = null;
    play.textContent = "Play";
  };
  const play = h("button", { class: "small", id: "replay-play", onclick: () => {
    if (timer) return stop();
    play.textContent = "Pause";
    timer = setInterval(() => {
      if (frame >= data.frames.length - 1) return stop();
      show(frame + 1);
      const game = gameAt(frame);
      if (game && game.frame === frame) stop(); // pause at every game, as the participant did
    }, FRAME_MS);
  } }, "Play");
  slider.addEventListener("input", () => {
    stop();
    show(Number(slider.value));
  });
  const run = data.run;
  view.replaceChildren(
    h("div", { class: "row" }, h("h2", {}, `Replay · run ${run.id}`),
      h("span", { class: "muted" }, `participant ${run.participant_id} · scenario ${run.scenario}${run.practice ? " (practice)" : ""} · seed ${run.seed} · ${run.status}${run.outcome ? ` (${run.outcome})` : ""}`),
      h("a", { class: "button", href: `#/studies/${run.study_id}/monitor` }, "Monitor")),
    h("p", { class: "muted", id: "replay-check" },
      `${data.replayed_decisions} of ${data.stored_decisions} stored decisions replayed; largest feature difference ${data.max_feature_diff}`),
    h("div", { class: "replay" },
      h("div", {}, h("div", { class: "stage" }, canvas),
        h("div", { class: "row" },
          h("button", { class: "small", id: "replay-prev", onclick: () => stepGame(-1) }, "◀ previous game"),
          play,
          h("button", { class: "small", id: "replay-next", onclick: () => stepGame(1) }, "next game ▶"),
          slider, label)),
      info));
  show(0);
  window.giveway = { replay: data, show, renderer, get frame() { return frame; } };
  return stop;
}

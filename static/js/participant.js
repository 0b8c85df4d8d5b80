// The participant's page: consent -> instructions -> runs (practice first) -> completion
// code. A run streams over the WebSocket described in docs/protocol.md.

import { FrameDecoder, MarketRenderer, interpolate } from "./canvas.js";
import { fitStage, measureWithShown } from "./layout.js";

const token = decodeURIComponent(location.pathname.split("/").filter(Boolean).pop() || "");
const apiUrl = `/api/participant/${encodeURIComponent(token)}`;
const FATAL_CLOSE = new Set([4400, 4401, 4403, 4404, 4409, 4413]);
const MAX_RECONNECTS = 20;

const $ = (id) => document.getElementById(id);
const screens = ["loading", "error", "consent", "instructions", "run", "between", "complete", "left"];
const MOVE_TEXT = { C: "give way (C)", D: "keep going (D)" };
const BANNER_MS = 2500; // how long "The robot decided: …" stays on screen
const QUESTION = $("prompt-question").textContent; // the human condition's prompt
const REDIRECT_S = 5; // the completion page sends the participant to the panel after this
const DEFAULT_ASPECT = 4 / 3; // until the map arrives
let bannerTimer = null;
let countdownTimer = null;
let reminderTimer = null;
let redirectTimer = null;

// Exposed for tests and for curious experimenters in the console.
const page = {
  state: null,
  renderer: new MarketRenderer($("market")),
  frames: [], // the last two {snapshot, at} received
  pending: null, // {decision_index, shownAt, sent, modelMove, deadline}
  decisions: [], // {run_index, decision_index, move, reaction_time_ms} acknowledged
  modelDecisions: [], // {run_index, decision_index, move}: games the robot decided itself
  socket: null,
  runEnded: false,
  layout: null, // {layout: "beside" | "below", width, height} of the canvas, CSS pixels
  /** Where the robot and the opponents were last drawn, as viewport boxes (for tests). */
  drawnBoxes: () => page.renderer.drawnBoxes(),
};
window.giveway = page;

function show(name) {
  for (const s of screens) $(`screen-${s}`).hidden = s !== name;
  document.body.classList.toggle("running", name === "run");
  window.scrollTo(0, 0); // a new screen starts at its top (a long consent text scrolled)
  if (name === "run") layout();
  // Keyboard and screen-reader users start at the new screen's heading.
  const heading = $(`screen-${name}`).querySelector("h2[tabindex]");
  if (heading) heading.focus({ preventScroll: false });
}

/** Fits the canvas and the dock to the viewport (static/js/layout.js). */
function layout() {
  if ($("screen-run").hidden) return;
  const map = page.renderer.map;
  const aspect = map ? map.width / map.height : DEFAULT_ASPECT;
  const extras = [$("reminder")];
  if (page.state && page.state.study.condition === "model-override") extras.push($("override"));
  page.layout = fitStage($("stage"), $("market"), $("dock"), aspect,
    () => measureWithShown($("dock"), $("prompt"), extras));
  page.renderer.pixelRatio = page.layout.pixelRatio;
  page.renderer.fit();
}
window.addEventListener("resize", layout);

function fail(message) {
  $("error-text").textContent = message;
  show("error");
}

async function fetchState(url = apiUrl, options = {}) {
  const response = await fetch(url, { headers: { Accept: "application/json" }, ...options });
  const body = await response.json().catch(() => ({}));
  if (!response.ok) {
    const detail = body.detail || {};
    throw new Error(detail.message || `The server answered ${response.status}.`);
  }
  page.state = body;
  updateProgress(body);
  return body;
}

function updateProgress(state) {
  const { done, total } = state.progress;
  $("progress").hidden = total === 0;
  $("progress-fill").style.width = `${total ? (100 * done) / total : 0}%`;
  $("progress-fill").parentElement.setAttribute("aria-valuenow", String(total ? done / total : 0));
  $("progress-label").textContent = `${done} of ${total} runs done`;
}

function runTitle(run, state) {
  if (run.practice) return "Practice run (not counted)";
  const studyRuns = state.runs.filter((r) => !r.practice);
  const position = studyRuns.findIndex((r) => r.index === run.index) + 1;
  return `Run ${position} of ${studyRuns.length}`;
}

/** Picks the screen for the participant's state; `afterRun` after a run_end. */
function route(state, afterRun = false) {
  if (state.completed) {
    $("completion-code").textContent = state.completion_code || "";
    show("complete");
    sendToPanel(state.study.completion_url);
    return;
  }
  if (!state.consent_given) {
    $("consent-text").textContent = state.study.consent_text || "";
    show("consent");
    return;
  }
  const run = state.current_run;
  if (!afterRun) {
    $("study-instructions").textContent = state.study.instructions || "";
    const condition = state.study.condition || "human";
    $("model-instructions").hidden = condition === "human";
    $("override-instructions").hidden = condition !== "model-override";
    $("human-instructions").hidden = condition === "model";
    const resume = run.status === "running";
    $("start-button").textContent = `${resume ? "Resume" : "Start"}: ${runTitle(run, state)}`;
    show("instructions");
    return;
  }
  $("next-button").textContent = `Start: ${runTitle(run, state)}`;
  show("between");
}

function startRun() {
  const run = page.state.current_run;
  $("run-title").textContent = runTitle(run, page.state);
  $("run-status").textContent = "Connecting…";
  page.frames = [];
  page.runEnded = false;
  hidePrompt();
  hideBanner();
  show("run");
  connect(run, 0);
}

function connect(run, attempt) {
  const scheme = location.protocol === "https:" ? "wss:" : "ws:";
  const socket = new WebSocket(`${scheme}//${location.host}/ws/run/${encodeURIComponent(token)}`);
  page.socket = socket;
  socket.onopen = () => {
    attempt = 0;
    $("run-status").textContent = "";
  };
  socket.onmessage = (event) => onMessage(run, JSON.parse(event.data));
  socket.onclose = (event) => {
    if (page.socket !== socket || page.runEnded) return;
    if (FATAL_CLOSE.has(event.code)) {
      $("run-status").textContent = event.reason || `The connection was closed (${event.code}).`;
      return;
    }
    if (attempt >= MAX_RECONNECTS) {
      $("run-status").textContent = "The connection is lost. Reload the page to continue.";
      return;
    }
    $("run-status").textContent = "Connection lost, reconnecting…";
    setTimeout(() => connect(run, attempt + 1), Math.min(5000, 500 * (attempt + 1)));
  };
}

function onMessage(run, message) {
  switch (message.type) {
    case "map":
      page.renderer.setMap(message);
      layout();
      page.decoder = new FrameDecoder(message.draw); // lean frames: one decoder per connection
      break;
    case "frame":
      page.frames = [page.frames[page.frames.length - 1], { snapshot: page.decoder.decode(message), at: performance.now() }]
        .filter(Boolean);
      break;
    case "decision_request":
      showPrompt(message);
      break;
    case "model_decision":
      // The model condition without overrides: the robot decided by itself, no prompt.
      hidePrompt();
      page.modelDecisions.push({
        run_index: run.index, decision_index: message.decision_index, move: message.move,
      });
      showBanner(message.move);
      break;
    case "ack":
      onAck(run, message);
      break;
    case "error": {
      $("run-status").textContent = message.message;
      const pending = page.pending;
      if (!pending) break;
      const open = pending.deadline === null || performance.now() < pending.deadline;
      if (open) setChoicesEnabled(true);
      if (open && message.code !== "invalid_move") pending.sent = false;
      break;
    }
    case "run_end":
      page.runEnded = true;
      hidePrompt();
      hideBanner();
      finishRun(message);
      break;
    default:
      break;
  }
}

async function finishRun(message) {
  const metrics = message.metrics || {};
  const state = await fetchState();
  $("between-title").textContent = "Run complete";
  const conflicts = metrics.conflicts ?? 0;
  const seconds = metrics.mission_time_s !== undefined ? metrics.mission_time_s.toFixed(0) : "?";
  $("between-text").textContent =
    `The robot's crossing took ${seconds} s with ${conflicts} encounters.`;
  route(state, true);
}

function onAck(run, message) {
  const pending = page.pending;
  if (!pending || pending.decision_index !== message.decision_index) return;
  if (message.decided_by === "model") {
    // Nobody overrode within the window: the model's move stands.
    const move = pending.modelMove;
    page.modelDecisions.push({ run_index: run.index, decision_index: message.decision_index, move });
    hidePrompt();
    showBanner(move);
    return;
  }
  if (!pending.record) return; // not our decision (cannot happen, but never record undefined)
  page.decisions.push({ run_index: run.index, ...pending.record });
  hidePrompt();
}

function showBanner(move) {
  const banner = $("model-banner");
  $("model-banner-move").textContent = MOVE_TEXT[move] || String(move);
  banner.dataset.move = String(move);
  banner.hidden = false;
  clearTimeout(bannerTimer);
  bannerTimer = setTimeout(hideBanner, BANNER_MS);
}

/** The completion page: a button to the panel, and the panel after REDIRECT_S seconds. */
function sendToPanel(url) {
  $("completion-go").hidden = !url;
  if (!url) return;
  $("completion-link").href = url;
  let left = REDIRECT_S;
  $("redirect-seconds").textContent = String(left);
  clearInterval(redirectTimer);
  redirectTimer = setInterval(() => {
    left -= 1;
    $("redirect-seconds").textContent = String(Math.max(0, left));
    if (left <= 0) {
      clearInterval(redirectTimer);
      location.assign(url);
    }
  }, 1000);
}

/** Declining consent or quitting: back to the panel's return URL, if the study has one. */
function leave() {
  const url = page.state && page.state.study.return_url;
  if (url) {
    location.assign(url);
    return;
  }
  show("left");
}

function hideBanner() {
  clearTimeout(bannerTimer);
  $("model-banner").hidden = true;
}

function showPrompt(request) {
  const prompt = $("prompt");
  const override = request.model_move === "C" || request.model_move === "D";
  hideBanner();
  stopCountdown();
  hideReminder();
  prompt.hidden = false;
  prompt.classList.toggle("override", override);
  $("prompt-question").textContent = QUESTION;
  $("override").hidden = !override;
  setChoicesEnabled(true);
  page.pending = {
    decision_index: request.decision_index,
    shownAt: null,
    sent: false,
    modelMove: override ? request.model_move : null,
    deadline: null,
  };
  const pending = page.pending;
  if (override) {
    $("prompt-question").textContent = "The robot will decide by itself unless you do.";
    $("override-move").textContent = MOVE_TEXT[request.model_move];
    for (const id of ["choice-c", "choice-d"]) {
      $(id).classList.toggle("suggested", $(id).dataset.move === request.model_move);
    }
  }
  $("announce").textContent = override
    ? `The robot suggests: ${MOVE_TEXT[request.model_move]}. Press C or D to decide yourself.`
    : "Decision: give way (C) or keep going (D)?";
  prompt.focus({ preventScroll: true }); // Tab then reaches the two buttons
  // The reaction time starts when the prompt is on screen: the frame after it was laid out.
  requestAnimationFrame(() => {
    pending.shownAt = performance.now();
    if (override) startCountdown(pending, Number(request.override_window_s) || 3);
    else startReminder(pending);
  });
}

/** A gentle reminder when a prompt waits longer than the study's idle_reminder_s. */
function startReminder(pending) {
  const seconds = Number(page.state && page.state.study.idle_reminder_s) || 0;
  if (seconds <= 0) return;
  reminderTimer = setTimeout(() => {
    if (page.pending === pending && !pending.sent) $("reminder").hidden = false;
  }, 1000 * seconds);
}

function hideReminder() {
  clearTimeout(reminderTimer);
  reminderTimer = null;
  $("reminder").hidden = true;
}

function startCountdown(pending, seconds) {
  pending.deadline = pending.shownAt + 1000 * seconds;
  const tick = () => {
    if (page.pending !== pending) return stopCountdown();
    const left = Math.max(0, pending.deadline - performance.now());
    $("countdown").textContent = (left / 1000).toFixed(1);
    $("countdown-fill").style.width = `${(100 * left) / (1000 * seconds)}%`;
    if (left <= 0) {
      stopCountdown();
      if (!pending.sent) {
        setChoicesEnabled(false);
        $("prompt-question").textContent = "Time is up: the robot's move stands.";
      }
    }
    return undefined;
  };
  tick();
  countdownTimer = setInterval(tick, 100);
}

function stopCountdown() {
  clearInterval(countdownTimer);
  countdownTimer = null;
}

function hidePrompt() {
  stopCountdown();
  hideReminder();
  $("prompt").hidden = true;
  $("override").hidden = true;
  $("prompt").classList.remove("override");
  for (const id of ["choice-c", "choice-d"]) $(id).classList.remove("suggested");
  page.pending = null;
}

function setChoicesEnabled(enabled) {
  $("choice-c").disabled = !enabled;
  $("choice-d").disabled = !enabled;
}

function decide(move) {
  const pending = page.pending;
  if (!pending || pending.sent || pending.shownAt === null) return;
  if (pending.deadline !== null && performance.now() >= pending.deadline) return; // too late
  const reaction = Math.round(performance.now() - pending.shownAt);
  pending.sent = true;
  hideReminder();
  pending.record = { decision_index: pending.decision_index, move, reaction_time_ms: reaction };
  setChoicesEnabled(false);
  page.socket.send(JSON.stringify({ type: "decision", ...pending.record }));
}

function render() {
  const [a, b] = page.frames;
  if (b) {
    const span = Math.max(1, b.at - a.at);
    const alpha = page.pending ? 1 : (performance.now() - b.at) / span;
    page.renderer.draw(interpolate(a.snapshot, b.snapshot, alpha));
  } else if (a) {
    page.renderer.draw(a.snapshot);
  }
  requestAnimationFrame(render);
}

document.addEventListener("keydown", (event) => {
  if (event.repeat || event.ctrlKey || event.metaKey || event.altKey) return;
  const key = event.key.toLowerCase();
  if ((key === "c" || key === "d") && page.pending) {
    event.preventDefault();
    decide(key.toUpperCase());
  }
});
for (const id of ["choice-c", "choice-d"]) {
  $(id).addEventListener("click", (event) => decide(event.currentTarget.dataset.move));
}
$("consent-check").addEventListener("change", (event) => {
  $("consent-button").disabled = !event.target.checked;
});
$("consent-button").addEventListener("click", async () => {
  try {
    route(await fetchState(`${apiUrl}/consent`, { method: "POST" }));
  } catch (error) {
    fail(error.message);
  }
});
$("start-button").addEventListener("click", startRun);
$("next-button").addEventListener("click", startRun);
$("decline-button").addEventListener("click", leave);
for (const button of document.querySelectorAll(".quit-button")) button.addEventListener("click", leave);

async function main() {
  try {
    route(await fetchState());
  } catch (error) {
    fail(error.message);
  }
  requestAnimationFrame(render);
}

main();

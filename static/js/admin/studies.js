import { del, errorText, get, h, pill, post, put, table } from "./api.js";
import { session } from "./app.js";
import { sharingCard } from "./sharing.js";

const SCENARIOS = ["a", "b", "c", "d"];

export async function studiesView(view) {
  const { studies } = await get("/api/studies");
  const rows = studies.map((s) => [
    h("a", { href: `#/studies/${s.id}` }, s.name),
    pill(s.status),
    s.scenario_order.join(" → "),
    String(s.runs_per_scenario),
    s.decider === "model" ? "model decides" : "participant decides",
    String(s.participants),
    h("span", { class: "row" },
      h("a", { class: "button", href: `#/studies/${s.id}/monitor` }, "Monitor"),
      h("a", { class: "button", href: `#/studies/${s.id}/data` }, "Dataset")),
  ]);
  view.replaceChildren(
    h("div", { class: "row" }, h("h2", {}, "Studies"), h("a", { class: "button", id: "new-study", href: "#/studies/new" }, "New study")),
    studies.length ? table(["name", "status", "scenarios", "runs each", "condition", "participants", ""], rows)
      : h("p", { class: "muted" }, "No study yet."));
}

function studyForm(study, onSave) {
  const field = (label, input) => h("label", {}, label, input);
  const name = h("input", { id: "study-name", value: study.name || "", required: true });
  const order = h("input", { id: "study-scenarios", value: (study.scenario_order || ["a"]).join(","),
    title: `comma-separated, from ${SCENARIOS.join(", ")}` });
  const runs = h("input", { id: "study-runs", type: "number", min: "1", max: "100", value: String(study.runs_per_scenario || 1) });
  const practice = h("input", { id: "study-practice", type: "checkbox", checked: study.practice !== false });
  const practiceScenario = h("input", { id: "study-practice-scenario", value: study.practice_scenario || "", placeholder: "first scenario" });
  const consent = h("textarea", { id: "study-consent" }, study.consent_text || "");
  const instructions = h("textarea", { id: "study-instructions" }, study.instructions || "");
  const overrides = h("textarea", { id: "study-overrides", placeholder: '{"*": {"crowd_size": 30}, "b": {"crowd_size": 60}}' },
    JSON.stringify(study.crowd_overrides || {}, null, 1));
  const panelParam = h("input", { id: "study-panel-param", value: study.panel_param || "label",
    title: "the open link's URL parameter carrying the panel's participant id" });
  const completionUrl = h("input", { id: "study-completion-url", value: study.completion_url || "",
    placeholder: "https://app.prolific.com/submissions/complete?cc={code}" });
  const returnUrl = h("input", { id: "study-return-url", value: study.return_url || "",
    placeholder: "optional: where those who decline or quit go" });
  const idle = h("input", { id: "study-idle-reminder", type: "number", min: "0", max: "3600",
    value: String(study.idle_reminder_s ?? 30) });
  const message = h("p", { class: "error", id: "study-error" });
  const form = h("form", { class: "card stack", id: "study-form" },
    h("div", { class: "grid" },
      field("Name", name), field("Scenario order", order), field("Runs per scenario", runs),
      field("Practice scenario", practiceScenario), h("label", { class: "inline" }, practice, "Practice run first")),
    field("Consent text", consent), field("Instructions", instructions),
    field("Crowd size overrides (JSON: \"*\", a scenario, or \"practice\" → scenario_config keywords)", overrides),
    h("fieldset", { class: "grid", id: "panel-settings" }, h("legend", {}, "Online panel (docs/experimenters.md)"),
      field("Panel id parameter", panelParam), field("Completion URL (with {code})", completionUrl),
      field("Return URL", returnUrl), field("Idle reminder after (s, 0: never)", idle)),
    h("div", { class: "row" }, h("button", { class: "primary", type: "submit", id: "study-save" }, "Save")), message);
  form.addEventListener("submit", async (event) => {
    event.preventDefault();
    message.textContent = "";
    let crowd;
    try {
      crowd = JSON.parse(overrides.value || "{}");
    } catch {
      message.textContent = "The overrides are not valid JSON.";
      return;
    }
    const body = {
      name: name.value, scenarios: order.value.split(",").map((s) => s.trim()).filter(Boolean),
      runs_per_scenario: Number(runs.value), practice: practice.checked,
      practice_scenario: practiceScenario.value.trim(), consent_text: consent.value,
      instructions: instructions.value, crowd_overrides: crowd,
      panel_param: panelParam.value.trim(), completion_url: completionUrl.value.trim(),
      return_url: returnUrl.value.trim(), idle_reminder_s: Number(idle.value),
    };
    try {
      await onSave(body);
    } catch (error) {
      message.textContent = errorText(error);
    }
  });
  return form;
}

export async function newStudyView(view) {
  view.replaceChildren(h("h2", {}, "New study"), studyForm({}, async (body) => {
    const made = await post("/api/studies", body);
    window.location.hash = `#/studies/${made.id}`;
  }));
}

export async function studyView(view, studyId) {
  const study = await get(`/api/studies/${studyId}`);
  const links = h("div", { class: "links", id: "links-output" });
  const n = h("input", { id: "links-n", type: "number", min: "1", max: "1000", value: "5" });
  const labels = h("input", { id: "links-labels", placeholder: "optional labels, comma-separated" });
  const linkError = h("p", { class: "error" });
  const makeLinks = async () => {
    linkError.textContent = "";
    const given = labels.value.split(",").map((s) => s.trim()).filter(Boolean);
    const body = given.length ? { n: given.length, labels: given } : { n: Number(n.value) };
    try {
      const made = await post(`/api/studies/${studyId}/links`, body);
      links.textContent = made.links.map((l) => (l.label ? `${l.label}\t${l.url}` : l.url)).join("\n");
    } catch (error) {
      linkError.textContent = errorText(error);
    }
  };
  const openLink = h("div", { class: "links", id: "open-link-output" },
    study.has_open_link ? "An open link exists (make a new one to see it again; the old one then stops working)." : "No open link.");
  const makeOpen = async () => {
    const made = await post(`/api/studies/${studyId}/open-link`);
    openLink.textContent = `${made.url}\n${made.url}?${study.panel_param}=PANEL-ID`;
  };
  const toggle = async () => {
    await post(`/api/studies/${studyId}/${study.status === "open" ? "close" : "reopen"}`);
    studyView(view, studyId);
  };
  view.replaceChildren(
    h("div", { class: "row" }, h("h2", {}, study.name), pill(study.status),
      h("a", { class: "button", href: `#/studies/${studyId}/monitor`, id: "to-monitor" }, "Monitor"),
      h("a", { class: "button", href: `#/studies/${studyId}/data`, id: "to-data" }, "Dataset"),
      h("button", { class: `small ${study.status === "open" ? "danger" : ""}`, id: "toggle-status", onclick: toggle },
        study.status === "open" ? "Close the study" : "Reopen")),
    h("section", { class: "card" }, h("h3", {}, "Participant links"),
      h("div", { class: "row" }, n, labels, h("button", { class: "small", id: "make-links", onclick: makeLinks }, "Make single-use links")),
      linkError, links,
      h("div", { class: "row" }, h("button", { class: "small", id: "make-open-link", onclick: makeOpen }, "Make an open link"),
        study.has_open_link ? h("button", { class: "small danger", onclick: async () => { await del(`/api/studies/${studyId}/open-link`); studyView(view, studyId); } }, "Remove the open link") : null,
        h("span", { class: "muted" }, `One URL for a panel: each visit makes a participant; ?${study.panel_param}=ID stays with the browser that first used it (release an ID in the monitor).`)),
      openLink),
    await conditionCard(study, () => studyView(view, studyId)),
    await sharingCard(study, () => studyView(view, studyId)),
    h("h3", {}, "Settings"),
    studyForm(study, async (body) => {
      await put(`/api/studies/${studyId}`, body);
      studyView(view, studyId);
    }));
}

async function conditionCard(study, reload) {
  const text = study.decider === "model"
    ? `The robot decides by itself with ${study.decider_model_id ? `model ${study.decider_model_id}` : "the active model"}; participants watch${study.allow_override ? " and may override" : ""}.`
    : "Participants decide at every game.";
  const card = h("section", { class: "card", id: "condition" }, h("h3", {}, "Condition"), h("p", { id: "condition-text" }, text));
  if (!session.user || session.user.role !== "admin") return card;
  const { models } = await get("/api/models");
  const decider = h("select", { id: "condition-decider" },
    h("option", { value: "human", selected: study.decider === "human" }, "participant decides"),
    h("option", { value: "model", selected: study.decider === "model" }, "a model decides"));
  const model = h("select", { id: "condition-model" }, h("option", { value: "" }, "the active model"),
    models.map((m) => h("option", { value: String(m.id), selected: m.id === study.decider_model_id }, `${m.id}: ${m.name}${m.active ? " (active)" : ""}`)));
  const override = h("input", { type: "checkbox", id: "condition-override", checked: study.allow_override });
  const error = h("p", { class: "error" });
  const save = async () => {
    try {
      await put(`/api/studies/${study.id}/condition`, {
        decider: decider.value, model_id: model.value ? Number(model.value) : null, allow_override: override.checked,
      });
      reload();
    } catch (caught) {
      error.textContent = errorText(caught);
    }
  };
  card.append(h("div", { class: "row" }, decider, model, h("label", { class: "inline" }, override, "participant may override"),
    h("button", { class: "small", id: "condition-save", onclick: save }, "Set condition")), error);
  return card;
}

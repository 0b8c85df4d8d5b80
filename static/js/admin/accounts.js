import { errorText, get, h, patch, pill, post, table } from "./api.js";

export async function usersView(view) {
  const { users } = await get("/api/users");
  const email = h("input", { id: "user-email", type: "email", placeholder: "email" });
  const password = h("input", { id: "user-password", type: "password", placeholder: "initial password (≥ 10 characters)", autocomplete: "new-password" });
  const role = h("select", { id: "user-role" }, h("option", { value: "experimenter" }, "experimenter"), h("option", { value: "admin" }, "admin"));
  const error = h("p", { class: "error" });
  const act = async (promise) => {
    try {
      await promise;
      usersView(view);
    } catch (caught) {
      error.textContent = errorText(caught);
    }
  };
  const rows = users.map((u) => [String(u.id), u.email, u.role, pill(u.is_active ? "active" : "disabled"), u.last_login_at ? new Date(u.last_login_at).toLocaleString() : "never",
    h("span", { class: "row" },
      h("button", { class: "small", onclick: () => act(patch(`/api/users/${u.id}`, { role: u.role === "admin" ? "experimenter" : "admin" })) },
        u.role === "admin" ? "make experimenter" : "make admin"),
      h("button", { class: `small ${u.is_active ? "danger" : ""}`, onclick: () => act(patch(`/api/users/${u.id}`, { is_active: !u.is_active })) },
        u.is_active ? "disable" : "enable"))]);
  view.replaceChildren(h("h2", {}, "Users"), table(["id", "email", "role", "", "last login", ""], rows),
    h("section", { class: "card" }, h("h3", {}, "New user"),
      h("div", { class: "row" }, email, password, role,
        h("button", { class: "small", id: "user-create", onclick: () => act(post("/api/users", { email: email.value, password: password.value, role: role.value })) }, "Create")),
      error));
}

export async function tokensView(view) {
  const { tokens } = await get("/api/tokens");
  const name = h("input", { id: "token-name", placeholder: "what it is for, e.g. nightly export" });
  const shown = h("div", { class: "links", id: "token-output" }, "A new token is shown here once; only its hash is kept.");
  const error = h("p", { class: "error" });
  const create = async () => {
    try {
      const made = await post("/api/tokens", { name: name.value });
      await tokensView(view);
      document.getElementById("token-output").textContent =
        `${made.token}\n\ncurl -H "Authorization: Bearer ${made.token}" ${window.location.origin}/api/studies`;
    } catch (caught) {
      error.textContent = errorText(caught);
    }
  };
  const rows = tokens.map((t) => [String(t.id), t.name, new Date(t.created_at).toLocaleString(), t.revoked_at ? pill("revoked") : pill("active"),
    t.revoked_at ? "" : h("button", { class: "small danger", onclick: async () => { await post(`/api/tokens/${t.id}/revoke`); tokensView(view); } }, "revoke")]);
  view.replaceChildren(h("h2", {}, "Your API tokens"),
    h("p", { class: "muted" }, "For scripts: send Authorization: Bearer <token>; a token has your role's rights."),
    tokens.length ? table(["id", "name", "created", "", ""], rows) : h("p", { class: "muted" }, "No token yet."),
    h("section", { class: "card" }, h("div", { class: "row" }, name, h("button", { class: "small", id: "token-create", onclick: create }, "Create a token")), error, shown));
}

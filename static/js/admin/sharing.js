// The study page's "Sharing" card: the owner and the collaborators (who see and change the
// study as the owner does); the owner and admins add and remove them by email.
import { del, errorText, get, h, post } from "./api.js";
import { session } from "./app.js";

export async function sharingCard(study, reload) {
  const { owner, collaborators } = await get(`/api/studies/${study.id}/collaborators`);
  const me = session.user;
  const mayShare = me && (me.role === "admin" || (owner && owner.id === me.id));
  const error = h("p", { class: "error" });
  const remove = async (user) => {
    try {
      await del(`/api/studies/${study.id}/collaborators/${user.id}`);
      reload();
    } catch (caught) {
      error.textContent = errorText(caught);
    }
  };
  const list = h("ul", { id: "collaborators" }, collaborators.map((user) => h("li", { "data-user": String(user.id) }, user.email,
    mayShare ? h("button", { class: "small danger", onclick: () => remove(user) }, "remove") : null)));
  const card = h("section", { class: "card", id: "sharing" }, h("h3", {}, "Sharing"),
    h("p", { id: "study-owner" }, owner ? `Owner: ${owner.email}` : "No owner: only admins see this study."),
    collaborators.length ? list : h("p", { class: "muted" }, "Not shared with anyone."));
  if (!mayShare) return card;
  const email = h("input", { id: "collaborator-email", type: "email", placeholder: "colleague@example.org" });
  const add = async () => {
    try {
      await post(`/api/studies/${study.id}/collaborators`, { email: email.value.trim() });
      reload();
    } catch (caught) {
      error.textContent = errorText(caught);
    }
  };
  card.append(h("div", { class: "row" }, email, h("button", { class: "small", id: "add-collaborator", onclick: add }, "Share")), error);
  return card;
}

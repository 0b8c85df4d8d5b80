// The start page: a pasted link or code opens that participant's page.
document.getElementById("token-form").addEventListener("submit", (event) => {
  event.preventDefault();
  const raw = document.getElementById("token-input").value.trim();
  const token = raw.split("/").filter(Boolean).pop() || "";
  if (token) window.location.href = "/p/" + encodeURIComponent(token);
});

import { ApiError, post } from "./api.js";

const form = document.getElementById("login-form");
form.addEventListener("submit", async (event) => {
  event.preventDefault();
  const error = document.getElementById("login-error");
  error.textContent = "";
  try {
    await post("/api/auth/login", {
      email: document.getElementById("email").value,
      password: document.getElementById("password").value,
    });
    const next = new URLSearchParams(window.location.search).get("next") || "#/studies";
    window.location.href = "/admin" + (next.startsWith("#") ? next : "#/studies");
  } catch (caught) {
    if (caught instanceof ApiError && caught.status === 429) error.textContent = caught.message;
    else if (caught instanceof ApiError && caught.status === 401) error.textContent = "Wrong email or password.";
    else error.textContent = String(caught.message || caught);
  }
});

// The REST API, with the sign-in cookie (same origin). Errors carry the status and detail.

export class ApiError extends Error {
  constructor(status, detail) {
    super(ApiError.describe(detail) || `HTTP ${status}`);
    this.status = status;
    this.detail = detail;
  }

  static describe(detail) {
    if (typeof detail === "string") return detail;
    if (Array.isArray(detail)) return detail.map((d) => d.msg).join("; ");
    return "";
  }
}

export async function api(path, { method = "GET", body } = {}) {
  const init = { method, credentials: "same-origin", headers: {} };
  if (body !== undefined) {
    init.headers["Content-Type"] = "application/json";
    init.body = JSON.stringify(body);
  }
  const response = await fetch(path, init);
  if (response.status === 401) {
    window.location.assign("/"); // the cookie is gone or revoked: back to the sign-in form
  }
  const data = response.headers.get("content-type")?.includes("json")
    ? await response.json()
    : null;
  if (!response.ok) throw new ApiError(response.status, data?.detail);
  return data;
}

export const me = () => api("/api/me");
export const runs = () => api("/api/runs");
export const runAction = (id, action) => api(`/api/runs/${id}/${action}`, { method: "POST" });
export const episodes = (runId) => api(`/api/runs/${runId}/episodes`);
export const episode = (id) => api(`/api/episodes/${id}`);
export const candidates = (episodeId) => api(`/api/episodes/${episodeId}/candidates`);
export const steps = (candidateId) => api(`/api/candidates/${candidateId}/steps`);
export const history = (candidateId) => api(`/api/candidates/${candidateId}/verdicts`);
export const replay = (ids) => api(`/api/replay?candidates=${ids.join(",")}`);
export const closeEpisode = (id) => api(`/api/episodes/${id}/close`, { method: "POST" });
export const tasks = () => api("/api/tasks");
export const createRun = (body) => api("/api/runs", { method: "POST", body });
export const runStats = (runId) => api(`/api/runs/${runId}/stats`);
export const labelers = () => api("/api/labelers");
export const createLabeler = (body) => api("/api/labelers", { method: "POST", body });
export const newToken = (labelerId) => api(`/api/labelers/${labelerId}/token`, { method: "POST" });
export const grantRun = (labelerId, runId) =>
  api(`/api/labelers/${labelerId}/runs/${runId}`, { method: "PUT" });

// A network failure (not an HTTP answer) is retried with the same idempotency key, so the
// server stores the verdict once however many tries it takes.
export async function giveVerdict(verdict, { tries = 5 } = {}) {
  for (let attempt = 1; ; attempt++) {
    try {
      return await api("/api/verdicts", { method: "POST", body: verdict });
    } catch (error) {
      if (error instanceof ApiError || attempt >= tries) throw error;
      await new Promise((resolve) => setTimeout(resolve, 250 * 2 ** attempt));
    }
  }
}

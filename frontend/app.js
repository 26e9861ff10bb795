// The page: who is signed in, the runs, the open episode's labeling view, the curves, and
// for admins the run and labeler forms. Everything comes from the REST API, polled every 2 s
// (every 0.5 s while the next batch is awaited); nothing is kept only in the tab.

import { AdminPanel } from "./admin.js";
import * as api from "./api.js";
import { renderDashboard } from "./dashboard.js";
import { LabelingView } from "./labeling.js";
import { Preloader } from "./preload.js";

const POLL_MS = 2000;
const SOON_POLL_MS = 500; // a batch is about to appear: pick it up as soon as it exists
// `/?preload=off` shows a new batch at once and lets each clip stream (for comparisons).
const PRELOAD = new URLSearchParams(window.location.search).get("preload") !== "off";
const PRELOAD_WAIT_MS = 8000; // a stalled fetch must not hold the batch back: show it anyway
// The states each admin action may start from (server/routes/runs.py TRANSITIONS).
const ACTIONS = {
  pause: ["created", "running"],
  resume: ["paused", "failed"],
  stop: ["created", "running", "paused", "failed"],
};
const $ = (id) => document.getElementById(id);

const page = {
  me: null,
  runs: [],
  runId: null,
  progress: new Map(),
  view: null,
  admin: null,
  preloader: new Preloader(),
};

function progressText(episode) {
  if (!episode || episode.index === 0) return "";
  const l = episode.labeling;
  return `${l.judged}/${l.candidates} judged, ${l.rejected}/${l.max_rejections} rejected`;
}

function runRow(run) {
  const tr = document.createElement("tr");
  tr.classList.toggle("selected", run.id === page.runId);
  const ep = run.current_episode;
  const cells = [
    `#${run.id}`,
    run.task,
    run.state,
    ep ? `${ep.index} (${ep.state.replace("_", " ")})` : "none",
    progressText(page.progress.get(run.id)),
  ];
  for (const text of cells) tr.append(Object.assign(document.createElement("td"), { textContent: text }));
  const actions = Object.assign(document.createElement("td"), { className: "actions" });
  const open = Object.assign(document.createElement("button"), {
    type: "button",
    textContent: run.id === page.runId ? "Labeling" : "Label",
    disabled: run.id === page.runId,
  });
  open.setAttribute("aria-label", `Label run ${run.id}`);
  open.addEventListener("click", () => {
    page.runId = run.id;
    refresh();
  });
  actions.append(open);
  if (page.me.role === "admin") {
    for (const [action, from] of Object.entries(ACTIONS)) {
      const button = Object.assign(document.createElement("button"), {
        type: "button",
        textContent: action[0].toUpperCase() + action.slice(1),
        disabled: !from.includes(run.state),
      });
      button.setAttribute("aria-label", `${button.textContent} run ${run.id}`);
      button.addEventListener("click", () => act(run, action));
      actions.append(button);
    }
  }
  tr.append(actions);
  return tr;
}

async function act(run, action) {
  if (action === "stop" && !window.confirm(`Stop run ${run.id} for good?`)) return;
  try {
    await api.runAction(run.id, action);
  } catch (error) {
    page.view.message(`Could not ${action} run ${run.id}: ${error.message}`);
  }
  await refresh();
}

let shownRuns = "";

function renderRuns() {
  // Redraw only on a change, so that keyboard focus in the table survives the polls.
  const signature = JSON.stringify([page.runId, page.runs, [...page.progress]]);
  if (signature === shownRuns) return;
  shownRuns = signature;
  const body = $("runs").querySelector("tbody");
  body.replaceChildren(...page.runs.map(runRow));
  $("runs-empty").hidden = page.runs.length > 0;
}

// The run to show: the chosen one while it exists, else one that awaits verdicts, else the first.
function chooseRun() {
  if (page.runs.some((r) => r.id === page.runId)) return page.runId;
  const waiting = page.runs.find((r) => r.current_episode?.state === "awaiting_verdicts");
  return (waiting ?? page.runs[0])?.id ?? null;
}

async function refresh() {
  page.runs = await api.runs();
  page.runId = chooseRun();
  const run = page.runs.find((r) => r.id === page.runId);
  const asOf = page.view.saves; // a verdict stored while the listing travels makes it stale
  const episodes = run ? await api.episodes(run.id) : [];
  if (run) page.progress.set(run.id, episodes.at(-1));
  renderRuns();
  page.admin?.update(page.runs, page.runId);
  const stats = run && page.me.role === "admin" ? await api.runStats(run.id) : null;
  renderDashboard($("charts"), episodes, page.me, stats);
  const open = episodes.at(-1);
  const awaiting = open?.state === "awaiting_verdicts" && !open.labeling.closed;
  // Rendering is the short last step before a batch; a batch done here is selected soon.
  const rendering = open?.state === "rendering";
  if (awaiting) await showBatch(run, open, asOf);
  else page.view.showState(run, open, { pollS: (rendering ? SOON_POLL_MS : POLL_MS) / 1000 });
  page.soon = rendering || (awaiting && page.view.waiting);
}

// A new batch is shown once its clips are in memory (or failed to come), with the progress
// on screen meanwhile; the batch on screen is only updated.
async function showBatch(run, open, asOf) {
  if (open.id === page.view.episodeId) return page.view.show(open, [], asOf);
  const candidates = (await api.candidates(open.id)).filter((c) => c.source === "generated");
  if (PRELOAD) {
    const warm = page.preloader.warm(open.id, candidates, (done, total) =>
      page.view.showState(run, open, {
        detail: `Fetching the new batch: ${done} of ${total} clips.`,
        pollS: null,
      }),
    );
    await Promise.race([warm, new Promise((resolve) => setTimeout(resolve, PRELOAD_WAIT_MS))]);
  }
  if (page.runId !== run.id) return; // another run was chosen meanwhile
  page.preloader.keepOnly(open.id);
  await page.view.show(open, candidates);
}

async function poll() {
  try {
    await refresh();
  } catch (error) {
    page.view?.message(`Could not reach the server: ${error.message}`);
  }
  setTimeout(poll, page.soon ? SOON_POLL_MS : POLL_MS);
}

async function main() {
  page.me = await api.me();
  $("who").textContent = `Signed in as ${page.me.name} (${page.me.role})`;
  page.view = new LabelingView(
    { grid: $("grid"), counter: $("counter"), state: $("episode-state"), message: $("message") },
    page.me,
    (episodeId, candidateId) => page.preloader.urls(episodeId, candidateId),
  );
  if (page.me.role === "admin") {
    $("admin").hidden = false;
    page.admin = new AdminPanel($("admin"), { onChange: () => refresh().catch(() => {}) });
    page.admin.start();
  }
  poll();
}

main();

// Admins only: create a run from the task list, create labelers with a run granted, and
// hand out their sign-in links (shown once, with a copy button), grant runs, issue new links.

import * as api from "./api.js";

const $ = (root, selector) => root.querySelector(selector);

function el(tag, props = {}, ...children) {
  const node = Object.assign(document.createElement(tag), props);
  node.append(...children);
  return node;
}

export class AdminPanel {
  // onChange(): something the rest of the page shows has changed (a run was created).
  constructor(root, { onChange }) {
    this.root = root;
    this.onChange = onChange;
    this.runs = [];
    this.runId = null;
    this.labelers = [];
    this.runForm = $(root, "#new-run");
    this.labelerForm = $(root, "#new-labeler");
    this.runForm.addEventListener("submit", (e) => this.createRun(e));
    this.labelerForm.addEventListener("submit", (e) => this.createLabeler(e));
    $(root, "#link-copy").addEventListener("click", () => this.copyLink());
    $(root, "#run-task").addEventListener("change", () => this.describeTask());
  }

  async start() {
    await Promise.all([this.loadTasks(), this.loadLabelers()]).catch((error) =>
      this.say("#run-result", `Could not load the task list: ${error.message}`, true),
    );
  }

  async loadTasks() {
    this.tasks = await api.tasks();
    const select = $(this.root, "#run-task");
    select.replaceChildren(
      ...this.tasks.map((t) =>
        el("option", {
          value: t.name,
          textContent: t.demos ? t.name : `${t.name} (no demonstrations)`,
          disabled: !t.demos,
        }),
      ),
    );
    const usable = this.tasks.find((t) => t.demos);
    if (usable) select.value = usable.name;
    this.describeTask();
  }

  describeTask() {
    const task = this.tasks?.find((t) => t.name === $(this.root, "#run-task").value);
    const refs = task?.references;
    const extra = refs
      ? ` Target cost: basic expert ${refs.basic_expert.toFixed(2)}, ` +
        `oracle ${refs.oracle.toFixed(2)}.`
      : "";
    $(this.root, "#run-task-about").textContent = task ? task.description + extra : "";
  }

  async loadLabelers() {
    this.labelers = await api.labelers();
    this.renderLabelers();
  }

  // The runs the page lists and the one chosen: the grant selector follows them.
  update(runs, runId) {
    const ids = runs.map((r) => r.id).join(",");
    if (ids === this.runIds && runId === this.runId) return;
    const select = $(this.root, "#lab-run");
    const keep = this.runIds === ids ? select.value : String(runId ?? "");
    this.runIds = ids;
    this.runs = runs;
    this.runId = runId;
    select.replaceChildren(
      el("option", { value: "", textContent: "none yet" }),
      ...runs.map((r) => el("option", { value: String(r.id), textContent: `#${r.id} ${r.task}` })),
    );
    select.value = keep;
    this.renderLabelers();
  }

  say(selector, text, error = false) {
    const line = $(this.root, selector);
    line.textContent = text;
    line.classList.toggle("error", error);
  }

  async createRun(event) {
    event.preventDefault();
    const form = this.runForm;
    const body = {
      task: form.elements.task.value,
      budget: form.elements.budget.value,
      seed: Number(form.elements.seed.value),
      labelers_per_candidate: Number(form.elements.labelers_per_candidate.value),
      render: form.elements.render.checked,
    };
    try {
      const run = await api.createRun(body);
      this.say(
        "#run-result",
        `Run #${run.id} of ${run.task} created (${run.budget}); the worker starts it once ` +
          "no earlier run is active.",
      );
      await this.onChange();
    } catch (error) {
      this.say("#run-result", `Could not create the run: ${error.message}`, true);
    }
  }

  async createLabeler(event) {
    event.preventDefault();
    const form = this.labelerForm;
    const runId = form.elements.run.value;
    const body = {
      name: form.elements.name.value.trim(),
      role: form.elements.role.value,
      run_ids: runId ? [Number(runId)] : [],
    };
    try {
      const made = await api.createLabeler(body);
      form.elements.name.value = "";
      this.showLink(made);
      await this.loadLabelers();
    } catch (error) {
      this.say("#labeler-result", `Could not create the labeler: ${error.message}`, true);
    }
  }

  showLink(labeler) {
    const runs = labeler.run_ids.length ? `runs ${labeler.run_ids.join(", ")}` : "no runs yet";
    $(this.root, "#link-label").textContent =
      `Sign-in link of ${labeler.name} (${labeler.role}, ${runs}): shown this once`;
    $(this.root, "#link-url").value = labeler.login_url;
    $(this.root, "#link-out").hidden = false;
    this.say("#labeler-result", `Made a link for ${labeler.name}: copy it and hand it over.`);
    $(this.root, "#link-copy").focus();
  }

  async copyLink() {
    const input = $(this.root, "#link-url");
    try {
      await navigator.clipboard.writeText(input.value);
      this.say("#link-result", "Copied to the clipboard.");
    } catch {
      input.select(); // no clipboard access (e.g. plain http off loopback): select it instead
      this.say("#link-result", "Selected: press Ctrl+C (⌘C) to copy.");
    }
  }

  renderLabelers() {
    const body = $(this.root, "#labelers tbody");
    body.replaceChildren(...this.labelers.map((lab) => this.labelerRow(lab)));
  }

  labelerRow(lab) {
    const runs = lab.role === "admin" ? "all" : lab.run_ids.map((id) => `#${id}`).join(", ");
    const actions = el("td", { className: "actions" });
    if (lab.revoked_at === null) {
      if (lab.role !== "admin" && this.runId !== null) {
        const grant = el("button", {
          type: "button",
          textContent: `Grant run #${this.runId}`,
          disabled: lab.run_ids.includes(this.runId),
        });
        grant.setAttribute("aria-label", `Grant run ${this.runId} to ${lab.name}`);
        grant.addEventListener("click", () => this.grant(lab, this.runId));
        actions.append(grant);
      }
      const link = el("button", { type: "button", textContent: "New link" });
      link.setAttribute("aria-label", `New sign-in link for ${lab.name}`);
      link.addEventListener("click", () => this.rotate(lab));
      actions.append(link);
    }
    return el(
      "tr",
      {},
      el("td", { textContent: lab.name }),
      el("td", { textContent: lab.revoked_at === null ? lab.role : `${lab.role} (revoked)` }),
      el("td", { textContent: runs || "none" }),
      actions,
    );
  }

  async grant(lab, runId) {
    try {
      await api.grantRun(lab.id, runId);
      this.say("#labeler-result", `${lab.name} may now judge run #${runId}.`);
      await this.loadLabelers();
    } catch (error) {
      this.say("#labeler-result", `Could not grant run #${runId}: ${error.message}`, true);
    }
  }

  async rotate(lab) {
    if (!window.confirm(`A new link for ${lab.name}: the old one stops working. Go on?`)) return;
    try {
      this.showLink(await api.newToken(lab.id));
    } catch (error) {
      this.say("#labeler-result", `Could not make a new link: ${error.message}`, true);
    }
  }
}

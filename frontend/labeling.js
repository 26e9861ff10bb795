// The labeling view: a grid of clips, keyboard first, each verdict POSTed as it is given.

import * as api from "./api.js";
import { sparkline } from "./sparkline.js";

const BUSY = {
  training: "The worker is training the policy on the selected set",
  rendering: "The worker is rendering the next batch of clips",
  selected: "This batch is judged and selected; the next episode starts soon",
};
const LABEL = { accept: "✓ Accepted", reject: "✗ Rejected" };

function el(tag, props = {}, ...children) {
  const node = Object.assign(document.createElement(tag), props);
  node.append(...children);
  return node;
}

export class LabelingView {
  // preloaded(episodeId, candidateId) -> {clip, poster}: in-memory URLs of the batch, if any.
  constructor({ grid, counter, state, message }, me, preloaded = () => ({})) {
    Object.assign(this, { grid, counter, stateLine: state, messageLine: message, me, preloaded });
    this.episodeId = null;
    this.items = [];
    this.current = 0;
    this.focusedAt = performance.now();
    this.undoStack = [];
    this.labeling = null;
    this.inFlight = 0; // change of my rejections not yet answered by the server
    // Verdicts stored so far: a count the server sent from before the latest of them is stale.
    this.saves = 0;
    this.submitted = false; // Enter pressed with every candidate judged by me
    this.closeArmed = false; // an admin's first Enter on a batch others still judge
    document.addEventListener("keydown", (event) => this.onKey(event));
  }

  // While no batch awaits verdicts: say what the worker is doing, instead of a blank page.
  // pollS: how often the page looks again (null: it is busy fetching, say nothing).
  showState(run, episode, { detail = "", pollS = 2 } = {}) {
    this.episodeId = null;
    this.items = [];
    this.undoStack = [];
    this.grid.replaceChildren();
    this.counter.textContent = "";
    let text;
    if (!run) text = "No run selected.";
    else if (!episode) text = `Run ${run.id} is ${run.state}: no episode yet.`;
    else if (episode.state === "awaiting_verdicts" && episode.labeling.closed)
      text = `Episode ${episode.index}: labeling closed, the worker is selecting.`;
    else if (episode.state === "awaiting_verdicts")
      text = `Episode ${episode.index}: a new batch of ${episode.labeling.candidates} is here.`;
    else {
      const why = BUSY[episode.state] ?? episode.state;
      text = `Episode ${episode.index}: ${why}. Run ${run.id} is ${run.state}.`;
    }
    const active = run && ["created", "running"].includes(run.state);
    this.stateLine.classList.toggle("busy", Boolean(active));
    const wait = active && pollS ? ` This page checks again every ${pollS} s.` : "";
    this.stateLine.textContent = text + (detail ? ` ${detail}` : "") + wait;
  }

  // The batch of an episode that awaits verdicts (``candidates``: its listing, generated ones;
  // ``asOf``: ``this.saves`` when ``episode`` was asked for).
  async show(episode, candidates, asOf = this.saves) {
    if (episode.id === this.episodeId) {
      this.updateCounter(episode.labeling, asOf);
      return;
    }
    this.episodeId = episode.id;
    this.labeling = episode.labeling;
    this.undoStack = [];
    this.submitted = false;
    this.closeArmed = false;
    this.stateLine.classList.remove("busy");
    this.stateLine.textContent = `Episode ${episode.index} awaits your verdicts.`;
    this.message("");
    this.total = candidates.length;
    this.items = candidates.map((c, i) => this.card(c, i));
    this.grid.replaceChildren(...this.items.map((item) => item.card));
    await this.loadAttempts();
    const first = this.items.findIndex((item) => item.verdict === null);
    this.focus(first === -1 ? 0 : first);
    this.updateCounter(episode.labeling);
    for (const item of this.items) this.loadSparkline(item);
  }

  card(c, index) {
    const n = index + 1;
    const warm = this.preloaded(this.episodeId, c.id);
    const media = c.clip_url
      ? el("video", {
          src: warm.clip ?? c.clip_url,
          poster: warm.clip ? "" : (warm.poster ?? c.poster_url ?? ""),
          muted: true,
          loop: true,
          playsInline: true,
          preload: "auto",
          tabIndex: -1,
        })
      : el("div", { className: "noclip" }, "no clip (rendering is off): use 3D");
    const badge = el("span", { className: "badge" });
    const accept = el("button", { type: "button", className: "accept" }, "✓ Accept (a)");
    const reject = el("button", { type: "button", className: "reject" }, "✗ Reject (r)");
    const replay = el("button", { type: "button", className: "replay" }, "3D");
    accept.setAttribute("aria-label", `Accept candidate ${n}`);
    reject.setAttribute("aria-label", `Reject candidate ${n}`);
    replay.setAttribute("aria-label", `Open the 3D replay of candidate ${n} in a new tab`);
    const sparkSlot = el("div", { className: "spark-slot" });
    const card = el(
      "article",
      { className: "card", tabIndex: -1 },
      el("div", { className: "card-head" }, el("strong", {}, `#${n}`), badge, replay),
      media,
      sparkSlot,
      el("div", { className: "buttons" }, accept, reject),
    );
    card.setAttribute("role", "listitem");
    card.setAttribute("aria-label", `Candidate ${n} of ${this.total}`);
    media.setAttribute("aria-label", `Clip of candidate ${n}`);
    const item = { c, card, media, badge, accept, reject, sparkSlot, verdict: c.my_verdict };
    item.attempt = 0;
    accept.addEventListener("click", () => this.judge(index, "accept"));
    reject.addEventListener("click", () => this.judge(index, "reject"));
    replay.addEventListener("click", () => this.openReplay(item));
    card.addEventListener("focusin", () => this.current !== index && this.focus(index, false));
    card.addEventListener("click", (e) => e.target.tagName !== "BUTTON" && this.focus(index));
    this.paint(item);
    return item;
  }

  // Attempts so far per candidate, so that each new judgement gets a fresh idempotency key
  // even after a reload (a key sent again returns the stored verdict instead of a new one).
  async loadAttempts() {
    const judged = this.items.filter((item) => item.verdict !== null);
    await Promise.all(
      judged.map(async (item) => {
        const rows = await api.history(item.c.id);
        item.attempt = rows.filter((v) => v.labeler_id === this.me.id).length;
      }),
    );
  }

  async loadSparkline(item) {
    try {
      const data = await api.steps(item.c.id);
      if (!data.learned_costs?.length) {
        item.sparkSlot.append(el("span", { className: "spark-label" }, "no learned cost"));
        return;
      }
      const svg = sparkline(data.learned_costs, { label: "Learned cost per step" });
      item.sparkSlot.append(svg, el("span", { className: "spark-label" }, "learned cost"));
      if (item.media.tagName === "VIDEO") {
        item.media.addEventListener("timeupdate", () => {
          const { currentTime, duration } = item.media;
          if (duration) svg.moveCursor(currentTime / duration);
        });
      }
    } catch (error) {
      item.sparkSlot.append(el("span", { className: "spark-label" }, "no per-step data"));
    }
  }

  paint(item) {
    const v = item.verdict;
    item.card.classList.toggle("accepted", v === "accept");
    item.card.classList.toggle("rejected", v === "reject");
    item.badge.className = `badge ${v ?? ""}`;
    item.badge.textContent = v ? LABEL[v] : "not judged";
    item.accept.setAttribute("aria-pressed", String(v === "accept"));
    item.reject.setAttribute("aria-pressed", String(v === "reject"));
  }

  focus(index, moveFocus = true) {
    if (!this.items.length) return;
    index = Math.min(Math.max(index, 0), this.items.length - 1);
    const previous = this.items[this.current];
    if (previous && previous.media.tagName === "VIDEO" && this.current !== index) {
      previous.media.pause();
    }
    this.current = index;
    this.focusedAt = performance.now(); // response_ms counts from here
    this.items.forEach((item, i) => {
      item.card.classList.toggle("current", i === index);
      item.card.tabIndex = i === index ? 0 : -1;
    });
    const item = this.items[index];
    if (moveFocus) item.card.focus({ preventScroll: true });
    item.card.scrollIntoView({ block: "nearest", inline: "nearest" });
    if (item.media.tagName === "VIDEO") item.media.play().catch(() => {});
  }

  columns() {
    const style = getComputedStyle(this.grid).gridTemplateColumns;
    return Math.max(1, style.split(" ").filter(Boolean).length);
  }

  onKey(event) {
    if (!this.items.length || event.ctrlKey || event.metaKey || event.altKey) return;
    const target = event.target;
    if (event.key === "Escape" && !target.closest?.("select")) {
      // From anywhere on the page (a form, the runs table): back to the candidates.
      this.focus(this.current);
      return;
    }
    if (target.closest?.("input, textarea, select, table, nav, form, .admin")) return;
    const onControl = ["BUTTON", "A"].includes(target.tagName);
    const actions = {
      ArrowLeft: () => this.focus(this.current - 1),
      h: () => this.focus(this.current - 1),
      ArrowRight: () => this.focus(this.current + 1),
      l: () => this.focus(this.current + 1),
      ArrowUp: () => this.focus(this.current - this.columns()),
      ArrowDown: () => this.focus(this.current + this.columns()),
      a: () => this.judge(this.current, "accept"),
      r: () => this.judge(this.current, "reject"),
      u: () => this.undo(),
      o: () => this.openReplay(this.items[this.current]),
      c: () => this.compare(this.current),
      " ": () => this.togglePlay(),
      Enter: () => this.submit(),
    };
    const action = actions[event.key];
    // Space and Enter on a button click it.
    if (!action || ([" ", "Enter"].includes(event.key) && onControl)) return;
    event.preventDefault();
    action();
  }

  togglePlay() {
    const media = this.items[this.current]?.media;
    if (media?.tagName !== "VIDEO") return;
    if (media.paused) media.play().catch(() => {});
    else media.pause();
  }

  remaining() {
    if (!this.labeling) return 0;
    return this.labeling.max_rejections - this.labeling.rejected - this.inFlight;
  }

  // ``labeling``: the server's count, asked for when ``asOf`` verdicts had been stored; one
  // that a later stored verdict overtook is dropped (the count asked for after it follows).
  updateCounter(labeling, asOf = this.saves) {
    if (labeling && asOf === this.saves) this.labeling = labeling;
    const l = this.labeling;
    if (!l) return;
    const left = Math.max(this.remaining(), 0);
    this.counter.textContent =
      `${l.judged} of ${l.candidates} judged · ${left} more may be rejected ` +
      `(at most ${l.max_rejections}, half the batch)`;
    if (l.complete) {
      this.stateLine.textContent = "This batch is complete: the worker takes it from here.";
    }
  }

  // Enter: hand the batch in. Verdicts are stored as they are given, so with every candidate
  // judged this only says so; an admin may close a batch that others are still judging.
  async submit() {
    const missing = this.items.findIndex((item) => item.verdict === null);
    if (missing !== -1) {
      const left = this.items.filter((item) => item.verdict === null).length;
      this.message(`${left} candidate(s) still need your verdict: #${missing + 1} is next.`);
      this.focus(missing);
      return;
    }
    const l = this.labeling;
    const others = l ? l.candidates - l.judged : 0;
    if (l?.complete || others === 0) {
      this.submitted = true;
      this.message("Submitted: the next batch is fetched as soon as the worker has it.", {
        info: true,
      });
      return;
    }
    if (this.me.role !== "admin") {
      this.submitted = true;
      this.message(
        `Submitted: ${others} candidate(s) still wait for other labelers' verdicts.`,
        { info: true },
      );
      return;
    }
    if (!this.closeArmed) {
      this.closeArmed = true;
      this.message(
        `${others} candidate(s) still wait for other labelers. Press Enter again to close ` +
          "the episode with the verdicts so far (unjudged candidates are skipped).",
        { info: true },
      );
      return;
    }
    this.closeArmed = false;
    try {
      const episode = await api.closeEpisode(this.episodeId);
      this.submitted = true;
      this.updateCounter(episode.labeling);
      this.message(`Episode ${episode.index} closed: the worker selects with these verdicts.`, {
        info: true,
      });
    } catch (error) {
      this.message(`Could not close the episode: ${error.message}`);
    }
  }

  // True once this page has nothing left to do on the batch shown: the next one matters.
  get waiting() {
    return this.items.length > 0 && (this.submitted || Boolean(this.labeling?.complete));
  }

  message(text, { info = false } = {}) {
    this.messageLine.textContent = text;
    this.messageLine.classList.toggle("info", info);
  }

  // Give (or change) a verdict; the server stores it before the next key could be lost.
  async judge(index, verdict, { undoable = true } = {}) {
    const item = this.items[index];
    if (!item || item.verdict === verdict) {
      if (item && undoable) this.advance(index);
      return;
    }
    if (verdict === "reject" && item.verdict !== "reject" && this.remaining() <= 0) {
      this.message(
        "No rejection left: at most half of the batch may be rejected. " +
          "Accept this one, or change an earlier rejection.",
      );
      return;
    }
    this.closeArmed = false;
    const previous = item.verdict;
    const responseMs = index === this.current ? performance.now() - this.focusedAt : null;
    item.attempt += 1;
    const body = {
      candidate_id: item.c.id,
      verdict,
      response_ms: responseMs === null ? null : Math.round(responseMs),
      idempotency_key: `page-${item.c.id}-${this.me.id}-${item.attempt}`,
    };
    const delta = (verdict === "reject") - (previous === "reject");
    this.inFlight += delta;
    item.verdict = verdict;
    this.paint(item);
    this.message("");
    if (undoable) {
      this.undoStack.push({ index, previous });
      this.advance(index);
    }
    this.updateCounter();
    const episodeId = this.episodeId;
    try {
      await api.giveVerdict(body);
      // Count it as stored until the server's fresh count arrives, so that a key pressed in
      // between meets the same limit (not the count from before this verdict).
      if (episodeId === this.episodeId && this.labeling) {
        this.labeling = { ...this.labeling, rejected: this.labeling.rejected + delta };
        this.saves += 1;
      }
    } catch (error) {
      item.verdict = previous;
      this.paint(item);
      this.message(`Verdict on #${index + 1} not saved: ${error.message}`);
    } finally {
      this.inFlight -= delta;
    }
    if (episodeId === this.episodeId) {
      // The server's count (majorities, other labelers) corrects the page's own estimate.
      const asOf = this.saves;
      api.episode(episodeId).then(
        (fresh) => episodeId === this.episodeId && this.updateCounter(fresh.labeling, asOf),
        () => {}, // the next poll tries again
      );
    }
  }

  // Focus the next candidate without a verdict, after this one (wrapping round).
  advance(from) {
    const n = this.items.length;
    for (let step = 1; step <= n; step++) {
      const i = (from + step) % n;
      if (this.items[i].verdict === null) return this.focus(i);
    }
    this.focus(Math.min(from + 1, n - 1));
  }

  undo() {
    const last = this.undoStack.pop();
    if (!last) {
      this.message("Nothing to undo.", { info: true });
      return;
    }
    this.focus(last.index);
    if (last.previous !== null) {
      this.judge(last.index, last.previous, { undoable: false });
    } else {
      const item = this.items[last.index];
      this.message(
        `Back to #${last.index + 1}: its verdict (${item.verdict}) stays stored until you ` +
          "give another with a or r.",
        { info: true },
      );
    }
  }

  // c on one candidate, then c on another: both in one 3D replay, side by side.
  compare(index) {
    const item = this.items[index];
    if (!item) return;
    const marked = this.items.find((other) => other.compareMarked);
    if (!marked) {
      item.compareMarked = true;
      item.card.classList.add("compare-marked");
      this.message(`#${index + 1} marked: press c on another candidate to compare them in 3D.`, {
        info: true,
      });
      return;
    }
    marked.compareMarked = false;
    marked.card.classList.remove("compare-marked");
    if (marked === item) {
      this.message(`#${index + 1} unmarked.`, { info: true });
      return;
    }
    this.openReplay(marked, item);
  }

  openReplay(...items) {
    items = items.filter(Boolean);
    if (!items.length) return;
    // Open the tab now, inside the click, so that popup blockers let it through.
    const tab = window.open("about:blank", "_blank");
    api.replay(items.map((item) => item.c.id)).then(
      (link) => {
        if (tab) tab.location.href = link.url;
        else window.open(link.url, "_blank");
      },
      (error) => {
        tab?.close();
        this.message(`3D replay: ${error.message}`);
      },
    );
  }
}

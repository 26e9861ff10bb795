// Per-episode curves as inline SVG: the rejection rate and accepted set size (everyone); for
// admins the policy's true target return against the oracle and the basic expert, and the
// labelers' counts, response times and agreement (the API hides true costs from labelers).

const SVG = "http://www.w3.org/2000/svg";
const W = 360;
const H = 180;
const PAD = { left: 44, right: 10, top: 30, bottom: 26 };

function svgEl(tag, attrs = {}, text) {
  const node = document.createElementNS(SVG, tag);
  for (const [k, v] of Object.entries(attrs)) node.setAttribute(k, String(v));
  if (text !== undefined) node.textContent = text;
  return node;
}

function fmt(v) {
  return Math.abs(v) >= 100 ? v.toFixed(0) : v.toPrecision(3);
}

// points: [[episode index, value], ...]; references: horizontal lines [{value, label}, ...].
export function lineChart(title, points, { references = [], yMin = null, yMax = null } = {}) {
  const figure = document.createElement("figure");
  figure.className = "chart";
  const svg = svgEl("svg", { viewBox: `0 0 ${W} ${H}`, role: "img" });
  const summary = points.map(([x, y]) => `episode ${x}: ${fmt(y)}`).join(", ");
  const lines = references.map((r) => `${r.label} ${fmt(r.value)}`).join(", ");
  const described = `${title}. ${summary || "no data yet"}${lines ? `; ${lines}` : ""}`;
  svg.append(svgEl("title", {}, described));
  svg.append(svgEl("text", { x: PAD.left, y: 14 }, title));
  const ys = points.map((p) => p[1]).concat(references.map((r) => r.value));
  const xs = points.map((p) => p[0]);
  if (!points.length) {
    svg.append(svgEl("text", { x: W / 2 - 30, y: H / 2 }, "no data yet"));
    figure.append(svg);
    return figure;
  }
  const lo = yMin ?? Math.min(...ys);
  const hi = yMax ?? Math.max(...ys);
  const span = hi - lo || 1;
  const x0 = Math.min(...xs);
  const x1 = Math.max(...xs);
  const sx = (x) => PAD.left + ((x - x0) / (x1 - x0 || 1)) * (W - PAD.left - PAD.right);
  const sy = (y) => H - PAD.bottom - ((y - lo) / span) * (H - PAD.top - PAD.bottom);
  svg.append(
    svgEl("line", { class: "axis", x1: PAD.left, x2: PAD.left, y1: PAD.top, y2: H - PAD.bottom }),
    svgEl("line", {
      class: "axis",
      x1: PAD.left,
      x2: W - PAD.right,
      y1: H - PAD.bottom,
      y2: H - PAD.bottom,
    }),
    svgEl("text", { x: 2, y: sy(hi) + 4 }, fmt(hi)),
    svgEl("text", { x: 2, y: sy(lo) + 4 }, fmt(lo)),
    svgEl("text", { x: PAD.left, y: H - 8 }, `episode ${x0}`),
  );
  if (x1 !== x0) svg.append(svgEl("text", { x: W - PAD.right - 60, y: H - 8 }, `episode ${x1}`));
  let lastLabelY = -Infinity;
  references.forEach((reference, i) => {
    const y = sy(reference.value);
    // A label goes under its line near the title, or where it would overlap the last one.
    const under = y - 4 < PAD.top || Math.abs(y - 4 - lastLabelY) < 11;
    const labelY = under ? y + 11 : y - 4;
    lastLabelY = labelY;
    svg.append(
      svgEl("line", {
        class: `reference ref-${i}`,
        x1: PAD.left,
        x2: W - PAD.right,
        y1: y,
        y2: y,
        "stroke-dasharray": i === 0 ? "6 3" : "2 3",
      }),
      svgEl("text", { x: W - PAD.right - 120, y: labelY }, reference.label),
    );
  });
  const path = points.map(([x, y]) => `${sx(x)},${sy(y)}`).join(" ");
  svg.append(svgEl("polyline", { class: "series", points: path }));
  for (const [x, y] of points) svg.append(svgEl("circle", { class: "dot", cx: sx(x), cy: sy(y), r: 3 }));
  figure.append(svg);
  return figure;
}

// Target return -C_tar of the policy per episode, with the task's reference lines (from
// its shipped experts.json), or else the demonstrations' return.
function targetChart(episodes, references) {
  const target = episodes
    .filter((e) => e.stats?.evaluation?.target_cost !== undefined)
    .map((e) => [e.index, -e.stats.evaluation.target_cost]);
  const lines = [];
  if (references) {
    lines.push({ value: -references.oracle, label: "oracle (PPO on c_tar)" });
    lines.push({ value: -references.basic_expert, label: "basic expert" });
  } else {
    const demo = episodes.find((e) => e.index === 0)?.stats?.demo_target_cost;
    if (demo !== undefined) lines.push({ value: -demo, label: "basic demos" });
  }
  return lineChart("True target return of the policy (−C_tar, higher is better)", target, {
    references: lines,
  });
}

function seconds(ms) {
  return ms === null ? "–" : `${(ms / 1000).toFixed(1)} s`;
}

// Per-labeler counts and median response time, and how often each pair agrees.
function labelerTable(stats) {
  const figure = document.createElement("figure");
  figure.className = "chart labeler-stats";
  const table = document.createElement("table");
  table.id = "labeler-stats";
  const names = new Map(stats.labelers.map((l) => [l.labeler_id, l.name]));
  table.innerHTML =
    "<caption>Labelers of this run</caption><thead><tr><th scope=col>Labeler</th>" +
    "<th scope=col>Judged</th><th scope=col>✓ Accepted</th><th scope=col>✗ Rejected</th>" +
    "<th scope=col>Verdicts given</th><th scope=col>Median response</th></tr></thead>";
  const body = document.createElement("tbody");
  for (const l of stats.labelers) {
    const row = document.createElement("tr");
    const cells = [l.name, l.candidates, l.accepted, l.rejected, l.judgements];
    for (const v of [...cells, seconds(l.median_response_ms)]) {
      row.append(Object.assign(document.createElement("td"), { textContent: String(v) }));
    }
    body.append(row);
  }
  if (!stats.labelers.length) {
    const row = document.createElement("tr");
    const cell = { colSpan: 6, textContent: "No verdicts yet." };
    row.append(Object.assign(document.createElement("td"), cell));
    body.append(row);
  }
  table.append(body);
  const agreement = document.createElement("ul");
  agreement.className = "agreement";
  for (const p of stats.agreement) {
    const pct = p.fraction === null ? "nothing judged by both" : `${Math.round(100 * p.fraction)}%`;
    const pair = `${names.get(p.labeler_a)} and ${names.get(p.labeler_b)}`;
    const item = `${pair} agree on ${p.agreed} of ${p.joint} (${pct})`;
    agreement.append(Object.assign(document.createElement("li"), { textContent: item }));
  }
  const overall = document.createElement("p");
  overall.className = "hint";
  overall.textContent =
    stats.overall_agreement === null
      ? "Agreement: needs two labelers on the same candidates."
      : "Agreement over every candidate judged by two: " +
        `${Math.round(100 * stats.overall_agreement)}%.`;
  figure.append(table, agreement, overall);
  return figure;
}

export function renderDashboard(root, episodes, me, stats = null) {
  // Closed episodes count too: their verdicts so far are what the worker selected with.
  const given = (e) => e.labeling.accepted + e.labeling.rejected;
  const labeled = episodes.filter((e) => e.index > 0 && given(e) > 0);
  const rate = labeled.map((e) => [e.index, e.labeling.rejected / e.labeling.candidates]);
  const accepted = labeled.map((e) => [e.index, e.labeling.accepted]);
  const charts = [
    lineChart("Rejection rate", rate, { yMin: 0, yMax: 0.5 }),
    lineChart("Accepted candidates", accepted, { yMin: 0 }),
  ];
  if (me.role === "admin") {
    charts.push(targetChart(episodes, stats?.references ?? null));
    if (stats) charts.push(labelerTable(stats));
  }
  root.replaceChildren(...charts);
}

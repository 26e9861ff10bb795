// Per-episode curves as inline SVG: the rejection rate (everyone), the true target cost of
// the policy and of the demonstrations (admins only: the API hides true costs from labelers).

const SVG = "http://www.w3.org/2000/svg";
const W = 360;
const H = 180;
const PAD = { left: 44, right: 10, top: 22, bottom: 26 };

function svgEl(tag, attrs = {}, text) {
  const node = document.createElementNS(SVG, tag);
  for (const [k, v] of Object.entries(attrs)) node.setAttribute(k, String(v));
  if (text !== undefined) node.textContent = text;
  return node;
}

function fmt(v) {
  return Math.abs(v) >= 100 ? v.toFixed(0) : v.toPrecision(3);
}

// points: [[episode index, value], ...]; reference: a horizontal dashed line, or null.
export function lineChart(title, points, { reference = null, yMin = null, yMax = null } = {}) {
  const figure = document.createElement("figure");
  figure.className = "chart";
  const svg = svgEl("svg", { viewBox: `0 0 ${W} ${H}`, role: "img" });
  const summary = points.map(([x, y]) => `episode ${x}: ${fmt(y)}`).join(", ");
  svg.append(svgEl("title", {}, `${title}. ${summary || "no data yet"}`));
  svg.append(svgEl("text", { x: PAD.left, y: 14 }, title));
  const ys = points.map((p) => p[1]).concat(reference === null ? [] : [reference.value]);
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
  if (reference !== null) {
    const y = sy(reference.value);
    svg.append(
      svgEl("line", {
        x1: PAD.left,
        x2: W - PAD.right,
        y1: y,
        y2: y,
        stroke: "#888",
        "stroke-dasharray": "4 3",
      }),
      svgEl("text", { x: W - PAD.right - 110, y: y - 4 }, reference.label),
    );
  }
  const path = points.map(([x, y]) => `${sx(x)},${sy(y)}`).join(" ");
  svg.append(svgEl("polyline", { class: "series", points: path }));
  for (const [x, y] of points) svg.append(svgEl("circle", { class: "dot", cx: sx(x), cy: sy(y), r: 3 }));
  figure.append(svg);
  return figure;
}

export function renderDashboard(root, episodes, me) {
  const labeled = episodes.filter((e) => e.index > 0 && e.labeling.judged > 0);
  const rate = labeled.map((e) => [e.index, e.labeling.rejected / e.labeling.candidates]);
  const charts = [lineChart("Rejection rate", rate, { yMin: 0, yMax: 0.5 })];
  if (me.role === "admin") {
    const target = episodes
      .filter((e) => e.stats?.evaluation?.target_cost !== undefined)
      .map((e) => [e.index, e.stats.evaluation.target_cost]);
    const demo = episodes.find((e) => e.index === 0)?.stats?.demo_target_cost;
    const reference =
      demo === undefined ? null : { value: demo, label: "basic demos" };
    charts.push(lineChart("True target cost of the policy (lower is better)", target, { reference }));
  }
  root.replaceChildren(...charts);
}

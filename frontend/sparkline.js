// A small inline SVG of one series (the learned cost per step), with a playback cursor.

const SVG = "http://www.w3.org/2000/svg";

export function sparkline(values, { label = "" } = {}) {
  const svg = document.createElementNS(SVG, "svg");
  svg.setAttribute("class", "spark");
  svg.setAttribute("viewBox", "0 0 100 30");
  svg.setAttribute("preserveAspectRatio", "none");
  svg.setAttribute("role", "img");
  const lo = Math.min(...values);
  const hi = Math.max(...values);
  const title = document.createElementNS(SVG, "title");
  title.textContent = `${label}: ${values.length} steps, from ${lo.toFixed(3)} to ${hi.toFixed(3)}`;
  svg.append(title);
  const span = hi - lo || 1;
  const last = Math.max(values.length - 1, 1);
  const points = values.map((v, t) => `${(100 * t) / last},${28 - (26 * (v - lo)) / span}`);
  const line = document.createElementNS(SVG, "polyline");
  line.setAttribute("points", points.join(" "));
  const cursor = document.createElementNS(SVG, "line");
  cursor.setAttribute("class", "cursor");
  cursor.setAttribute("y1", "0");
  cursor.setAttribute("y2", "30");
  svg.append(line, cursor);
  // fraction in [0, 1]: where the clip is, drawn as a vertical line.
  svg.moveCursor = (fraction) => {
    const x = String(100 * Math.min(Math.max(fraction, 0), 1));
    cursor.setAttribute("x1", x);
    cursor.setAttribute("x2", x);
  };
  svg.moveCursor(0);
  return svg;
}

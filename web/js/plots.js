// Thin wrapper over uPlot: one titled chart that follows its container's width.

import uPlot from "../vendor/uplot/uPlot.esm.js";
import { emptyPlugin, NICE_STEPS, tickLabels, xRange, yRange } from "./axes.js";
import { fmt } from "./units.js";

export const BELLOW_COLORS = ["#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e"];
/**
 * Line widths of bellows 1 to 5, drawn in that order: where traces coincide (the five bellows
 * follow one reference) each shows as a stripe around the next, not hidden under bellow 5.
 */
export const BELLOW_WIDTHS = [3.8, 3, 2.3, 1.7, 1.1];

/**
 * A line chart in `parent`. series: [{label, color, dash?, width?, points?}]; xLabel/yLabel
 * name the axes with their units. Without data it draws its axes over emptyX and emptyY with
 * emptyText across them. Returns {setData(data), setNote(text), setEmptyText(text),
 * setMarks(list), destroy(), root}; data is uPlot's column form [x[], y1[], y2[], ...]. The
 * root carries data-points (x count) for tests.
 */
export function lineChart(parent, options) {
  const { title, xLabel, yLabel, series, height = 190, scatter = false, bands = null } = options;
  const { emptyText = "", emptyX = [0, 1], emptyY = [0, 1], xIncrs = NICE_STEPS, plugins = [] } = options;
  const root = document.createElement("figure");
  root.className = "plot";
  root.style.margin = "0";
  const caption = document.createElement("figcaption");
  caption.className = "plot-title";
  const note = document.createElement("span");
  note.className = "plot-note";
  caption.append(title, note);
  root.append(caption);
  parent.append(root);
  root.dataset.points = "0";
  if (emptyText) root.dataset.empty = emptyText;

  const marks = { list: [] };
  const blank = { text: emptyText };
  const axis = { incrs: NICE_STEPS, values: tickLabels, labelSize: 18 };
  const opts = {
    width: Math.max(200, parent.clientWidth || 600),
    height,
    plugins: [...plugins, marksPlugin(marks), emptyPlugin(blank)],
    scales: { x: { time: false, range: xRange(emptyX) }, y: { range: yRange(emptyY) } },
    cursor: { drag: { x: true, y: false } },
    legend: { live: false },
    axes: [
      { ...axis, incrs: xIncrs, label: xLabel, size: 38 },
      { ...axis, label: yLabel, size: 60 },
    ],
    series: [
      { label: xLabel },
      ...series.map(seriesOptions(scatter)),
    ],
  };
  if (bands) opts.bands = bands; // [{series: [upper, lower] (data indices), fill}]

  const empty = [[], ...series.map(() => [])];
  const chart = new uPlot(opts, empty, root);
  root.uplot = chart; // its scales and axes, for the browser tests

  const resize = new ResizeObserver(() => {
    const width = parent.clientWidth;
    if (width > 0 && Math.abs(width - chart.width) > 2) chart.setSize({ width, height });
  });
  resize.observe(parent);

  return {
    root,
    chart,
    setData(data) {
      chart.setData(data);
      root.dataset.points = String(data[0].length);
      root.plotData = data; // what is drawn, in display units (read by the browser tests)
    },
    /** A few words after the title (how far apart the five bellows are). */
    setNote(text) {
      note.textContent = text ? ` · ${text}` : "";
    },
    /** What the empty chart says across its axes. */
    setEmptyText(text) {
      if (blank.text === text) return;
      blank.text = text;
      root.dataset.empty = text;
      if (root.dataset.points === "0") chart.redraw(false, true);
    },
    /** Vertical marks at x values (run times): [{t_s, label, kind?}] (gain and mode changes
     * dashed, a protocol's steps solid); redrawn at once. */
    setMarks(list) {
      marks.list = list;
      root.dataset.marks = String(list.length);
      root.marks = list;
      if (root.dataset.points !== "0") chart.redraw(false, true); // before data: the first draw
    },
    destroy() {
      resize.disconnect();
      chart.destroy();
      root.remove();
    },
  };
}

/** uPlot options of one series; only keys that are set, since uPlot copies undefined too. */
function seriesOptions(scatter) {
  return (spec) => {
    const options = { label: spec.label, stroke: spec.color, width: spec.width ?? 1.5 };
    if (spec.dash) options.dash = spec.dash;
    if (scatter || spec.dotsOnly) {
      options.points = { show: true, size: 4, fill: spec.color };
    } else {
      options.points = { show: false };
    }
    if (spec.dotsOnly) options.paths = () => null;
    if (spec.spanGaps) options.spanGaps = true;
    return options;
  };
}

/** Series specs for five bellows of one quantity. */
export function bellowSeries(prefix = "bellow") {
  return BELLOW_COLORS.map((color, b) => ({ label: `${prefix} ${b + 1}`, color, width: BELLOW_WIDTHS[b] }));
}

/**
 * uPlot needs one shared x: merge curves [{x: [], y: []}, ...] onto the sorted union of their
 * x values, with null where a curve has no point (draw those series with spanGaps).
 */
export function mergeCurves(curves) {
  const xs = [...new Set(curves.flatMap((c) => c.x))].sort((p, q) => p - q);
  const index = new Map(xs.map((x, i) => [x, i]));
  const columns = curves.map((c) => {
    const column = new Array(xs.length).fill(null);
    c.x.forEach((x, i) => {
      column[index.get(x)] = c.y[i];
    });
    return column;
  });
  return [xs, ...columns];
}

/**
 * A view like signals.js's viewFromSamples over a GET /api/runs/{id}/samples body of either
 * kind: t and get(field, bellow, scale) of the samples; for min/max buckets t is each bucket's
 * first time, get() its max, and lower(field, bellow, scale) its min.
 */
export function windowView(body) {
  const t = body.t_s ?? [];
  const column = (rows, bellow, scale) =>
    t.map((_, i) => {
      const v = rows?.[i]?.[bellow];
      return v === undefined || v === null ? null : v * scale;
    });
  if (body.kind !== "envelope") {
    return { t, n: t.length, kind: "raw", get: (field, bellow, scale = 1) => column(body[field], bellow, scale) };
  }
  return {
    t,
    n: t.length,
    kind: "envelope",
    get: (field, bellow, scale = 1) => column(body.max[field], bellow, scale),
    lower: (field, bellow, scale = 1) => column(body.min[field], bellow, scale),
  };
}

/** A translucent fill of a series colour ("#rgb" or "#rrggbb"). */
export function fillOf(color, alpha = 0.25) {
  const hex = color.length === 4 ? color.replace(/^#(.)(.)(.)$/, "#$1$1$2$2$3$3") : color;
  const [r, g, b] = [1, 3, 5].map((i) => Number.parseInt(hex.slice(i, i + 2), 16));
  return `rgba(${r}, ${g}, ${b}, ${alpha})`;
}

/** Call handler(x0, x1) with the x range the user selects by dragging across a lineChart. */
export function onSelectX(chart, handler) {
  const u = chart.chart;
  u.hooks.setSelect = [
    ...(u.hooks.setSelect ?? []),
    (plot) => {
      if (plot.select.width < 2) return;
      handler(plot.posToVal(plot.select.left, "x"), plot.posToVal(plot.select.left + plot.select.width, "x"));
    },
  ];
}

/**
 * A uPlot plugin that draws each mark {t_s, label, kind} as a vertical line across the plot
 * (dashed; a protocol's step solid) with its label at the top, for the marks inside the x range
 * shown. A label goes on the first of two rows where it overlaps none; one that fits on neither
 * is left out (the table beside the plot names them all).
 */
function marksPlugin(marks) {
  const draw = (u) => {
    const { ctx } = u;
    const [lo, hi] = [u.scales.x.min, u.scales.x.max];
    const { left, top, width, height } = u.bbox;
    const px = devicePixelRatio;
    ctx.save();
    ctx.font = `${Math.round(11 * px)}px system-ui, sans-serif`;
    ctx.textBaseline = "top";
    ctx.textAlign = "left"; // uPlot leaves the context as its last axis drew (right-aligned)
    const rowEnds = [-Infinity, -Infinity];
    for (const mark of marks.list) {
      if (!(mark.t_s >= lo && mark.t_s <= hi)) continue;
      const x = Math.round(u.valToPos(mark.t_s, "x", true)) + 0.5;
      const step = mark.kind === "step";
      ctx.strokeStyle = step ? "rgba(18, 50, 74, 0.85)" : "rgba(60, 60, 60, 0.75)";
      ctx.lineWidth = (step ? 1.5 : 1) * px;
      ctx.setLineDash(step ? [] : [4 * px, 3 * px]);
      ctx.beginPath();
      ctx.moveTo(x, top);
      ctx.lineTo(x, top + height);
      ctx.stroke();
      const text = mark.label ?? "";
      const w = ctx.measureText(text).width;
      const tx = Math.min(x + 3 * px, left + width - w);
      const row = rowEnds.findIndex((end) => tx > end);
      if (row >= 0) {
        const ty = top + (2 + 14 * row) * px;
        ctx.fillStyle = "rgba(255, 255, 255, 0.8)"; // readable over a trace
        ctx.fillRect(tx - px, ty, w + 2 * px, 13 * px);
        ctx.fillStyle = "rgba(40, 40, 40, 0.95)";
        ctx.fillText(text, tx, ty);
        rowEnds[row] = tx + w + 6 * px;
      }
    }
    ctx.restore();
  };
  return { hooks: { draw: [draw] } };
}

/** The kinds of event a run's plots mark. */
export const MARKED_EVENTS = new Set(["gains", "mode", "step"]);

/** The marks of a run's events: its gain and mode changes and its protocol's steps, with
 * short labels. */
export function eventMarks(events) {
  return events
    .filter((e) => MARKED_EVENTS.has(e.kind) && typeof e.t_s === "number")
    .map((e) => ({ t_s: e.t_s, kind: e.kind, label: markLabel(e) }));
}

function markLabel(event) {
  const data = event.data ?? {};
  if (event.kind === "step") return `${(data.index ?? 0) + 1}. ${data.name ?? "step"}`;
  if (event.kind === "mode") return `${data.mode ?? "mode"}${data.admittance_enabled === false ? " (adm. off)" : ""}`;
  const k = typeof data.stiffness_n_per_m === "number" ? ` K ${fmt(data.stiffness_n_per_m)}` : "";
  return `gains${k}${data.enabled === false ? " (adm. off)" : ""}`;
}

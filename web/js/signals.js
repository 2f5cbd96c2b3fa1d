// The signal charts shared by the live view and the run page: displacement (mm), force (N) and
// pressure (kPa), either all five bellows overlaid or the references of one bellow.

import { bellowSeries, BELLOW_COLORS, lineChart } from "./plots.js";
import { fmt, KPA_PER_PA, MM_PER_M } from "./units.js";

/** Height of each signal chart (px): room for four or five ticks beside the plot. */
const SIGNAL_HEIGHT = 220;

/** Chart layouts: all five bellows overlaid, or the three references of one bellow. */
export function chartSpecs(bellow) {
  if (bellow === "all") {
    return [
      { title: "Displacement (measured)", yLabel: "mm", series: bellowSeries(), pick: [["disp_m", MM_PER_M]] },
      { title: "Contact force", yLabel: "N", series: bellowSeries(), pick: [["force_n", 1]] },
      { title: "Pressure (measured)", yLabel: "kPa", series: bellowSeries(), pick: [["pressure_pa", KPA_PER_PA]] },
    ];
  }
  const color = BELLOW_COLORS[Number(bellow)];
  return [
    {
      title: `Displacement, bellow ${Number(bellow) + 1}`,
      yLabel: "mm",
      series: [
        { label: "measured x", color },
        { label: "reference x_d", color: "#555", dash: [6, 4] },
        { label: "admittance ref. x_r", color: "#e377c2", width: 2 },
      ],
      pick: [["disp_m", MM_PER_M], ["ref_m", MM_PER_M], ["admit_ref_m", MM_PER_M]],
      single: true,
    },
    { title: `Contact force, bellow ${Number(bellow) + 1}`, yLabel: "N", series: [{ label: "force", color }], pick: [["force_n", 1]], single: true },
    {
      title: `Pressure, bellow ${Number(bellow) + 1}`,
      yLabel: "kPa",
      series: [
        { label: "measured", color },
        { label: "commanded", color: "#555", dash: [6, 4] },
      ],
      pick: [["pressure_pa", KPA_PER_PA], ["pressure_cmd_pa", KPA_PER_PA]],
      single: true,
    },
  ];
}

/**
 * The three signal charts (displacement, force, pressure) for `bellow` ("all" or "0".."4");
 * `empty` ({emptyText, emptyX}) is what they show before any sample.
 */
export function buildSignalCharts(parent, bellow, empty = {}) {
  return chartSpecs(bellow).map((spec) => {
    const chart = lineChart(parent, { ...empty, title: spec.title, xLabel: "t (s)", yLabel: spec.yLabel, series: spec.series, height: SIGNAL_HEIGHT });
    chart.spec = spec;
    chart.bellow = bellow;
    chart.root.dataset.chart = spec.pick[0][0];
    return chart;
  });
}

export function chartData(chart, view) {
  const columns = [view.t];
  const { spec, bellow } = chart;
  if (spec.single) {
    for (const [field, scale] of spec.pick) columns.push(view.get(field, Number(bellow), scale));
  } else {
    const [field, scale] = spec.pick[0];
    for (let b = 0; b < 5; b += 1) columns.push(view.get(field, b, scale));
  }
  return columns;
}

/**
 * How far apart the five bellows' traces are at most, for a chart of all five (the chart's data
 * columns): "the five at most 0.29 mm apart". Traces drawn on one another are then the data
 * (one reference for all five), not a plot that lost four of them.
 */
export function spreadNote(chart, columns) {
  if (chart.spec.single || columns[0].length === 0) return "";
  let spread = -Infinity;
  for (let i = 0; i < columns[0].length; i += 1) {
    let lo = Infinity;
    let hi = -Infinity;
    for (let b = 1; b < columns.length; b += 1) {
      const v = columns[b][i];
      if (v === null || v === undefined) continue;
      lo = Math.min(lo, v);
      hi = Math.max(hi, v);
    }
    if (hi >= lo) spread = Math.max(spread, hi - lo);
  }
  return Number.isFinite(spread) ? `the five at most ${fmt(spread, 2)} ${chart.spec.yLabel} apart` : "";
}

/** A view like SampleRing.window's over a samples JSON body: t_s [k], fields [k][5] (SI). */
export function viewFromSamples(samples) {
  const t = samples.t_s ?? [];
  const get = (field, bellow, scale = 1) => {
    const rows = samples[field] ?? [];
    return t.map((_, i) => {
      const v = rows[i]?.[bellow];
      return v === undefined || v === null ? null : v * scale;
    });
  };
  return { t, n: t.length, get };
}

// The axes of every chart: tick steps a reader counts in, labels by the page's number rule, and
// a frame of axes with a message while there is nothing to draw.

import uPlot from "../vendor/uplot/uPlot.esm.js";
import { fmt } from "./units.js";

/**
 * Tick steps of 1, 2 and 5 × 10^k. uPlot's own steps include 2.5 × 10^k, whose ticks its
 * three-decimal labels printed as 0, 0.003, 0.005, 0.008 (a force axis of 2.5 mN steps).
 */
export const NICE_STEPS = Array.from({ length: 31 }, (_, i) => i - 15).flatMap((e) =>
  [1, 2, 5].map((m) => Number(`${m}e${e}`)),
);

/** The decimals a tick step needs: 0.002 → 3, 0.5 → 1, 0.25 → 2, 20 → 0. */
export function stepDecimals(step) {
  let decimals = Math.max(0, -Math.floor(Math.log10(step) + 1e-9));
  const off = (d) => Math.abs(step * 10 ** d - Math.round(step * 10 ** d));
  while (decimals < 12 && off(decimals) > 1e-6) decimals += 1;
  return decimals;
}

/** uPlot `values`: every tick with the decimals of its step (0.000, 0.002, 0.004). */
export function tickLabels(u, splits, axisIdx, space, step) {
  const decimals = stepDecimals(step);
  return splits.map((v) => (v === null || v === undefined ? "" : fmt(v, { decimals })));
}

/**
 * uPlot `range` functions: the data's own range (x exact, y padded to nice bounds as uPlot
 * does), and `empty` ([min, max]) when there is no data, so the axes and units still show.
 */
export function xRange(empty) {
  return (u, min, max) => {
    if (min === null || max === null) return empty;
    return min === max ? [min - 0.5, max + 0.5] : [min, max];
  };
}

export function yRange(empty) {
  return (u, min, max) => {
    if (min === null || max === null || !Number.isFinite(min) || !Number.isFinite(max)) return empty;
    return uPlot.rangeNum(min, max, 0.1, true);
  };
}

/** A uPlot plugin that writes `state.text` across the plot area while it holds no data. */
export function emptyPlugin(state) {
  const draw = (u) => {
    if (!state.text || u.data[0].length > 0) return;
    const { ctx } = u;
    const { left, top, width, height } = u.bbox;
    ctx.save();
    ctx.font = `${Math.round(14 * devicePixelRatio)}px system-ui, sans-serif`;
    ctx.fillStyle = "rgba(60, 70, 80, 0.9)";
    ctx.textAlign = "center";
    ctx.textBaseline = "middle";
    ctx.fillText(state.text, left + width / 2, top + height / 2, width - 8 * devicePixelRatio);
    ctx.restore();
  };
  return { hooks: { draw: [draw] } };
}

/** Tick steps a reader counts in for a time axis in `unit` (units.js timeUnit): 15 and 30 min,
 * 3, 6 and 12 h, not 2.5 or 25. */
export function timeSteps(unit) {
  if (unit === "min") return [0.1, 0.2, 0.5, 1, 2, 5, 10, 15, 20, 30, 60, 120];
  if (unit === "h") return [0.05, 0.1, 0.25, 0.5, 1, 2, 3, 6, 12, 24, 48, 96, 168];
  return NICE_STEPS;
}

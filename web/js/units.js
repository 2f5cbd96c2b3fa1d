// Units at the edge: the API speaks SI (m, N, Pa, s); the page shows mm and kPa.

export const MM_PER_M = 1e3;
export const KPA_PER_PA = 1e-3;
export const mm = (m) => m * MM_PER_M;
export const toM = (mmValue) => mmValue / 1e3;
export const kPa = (pa) => pa * KPA_PER_PA;

/** A number with `digits` significant figures, or an en dash when missing. */
export function fmt(value, digits = 4) {
  if (value === null || value === undefined || Number.isNaN(value)) return "–";
  if (!Number.isFinite(value)) return String(value);
  if (value !== 0 && (Math.abs(value) >= 1e5 || Math.abs(value) < 1e-3)) {
    return value.toExponential(digits - 1);
  }
  return Number(value.toPrecision(digits)).toString();
}

/**
 * How a metric from the API (SI name with a unit suffix) is shown: label, unit and scale.
 * Metric names follow `antrum simulate --json` (controller.metrics.METRIC_NAMES).
 */
const METRIC_LABELS = {
  mean_force_n: ["Mean force", "N", 1],
  rms_force_n: ["RMS force", "N", 1],
  peak_force_n: ["Peak force", "N", 1],
  time_above_s: ["Time above threshold", "s", 1],
  cycle_freq_hz: ["Force cycle frequency (upward crossings)", "Hz", 1],
  tracking_rms_m: ["Tracking RMS error vs x_d", "mm", 1e3],
  tracking_max_m: ["Tracking max error vs x_d", "mm", 1e3],
  tracking_rms_xr_m: ["Tracking RMS error vs x_r", "mm", 1e3],
  tracking_max_xr_m: ["Tracking max error vs x_r", "mm", 1e3],
};

/** Metrics computed against the force threshold: their label says which threshold. */
export const THRESHOLD_METRICS = new Set(["time_above_s", "cycle_freq_hz"]);

/**
 * A metric's label with its unit, and for the threshold metrics which threshold it used:
 * `which` is e.g. "this run's own threshold, 0.1039 N" or "the shared threshold, 0.1039 N".
 */
export function metricLabel(name, which) {
  const { label, unit } = metricDisplay(name);
  const base = unit ? `${label} (${unit})` : label;
  return THRESHOLD_METRICS.has(name) && which ? `${base}, at ${which}` : base;
}

export function metricDisplay(name) {
  const known = METRIC_LABELS[name];
  if (known) return { label: known[0], unit: known[1], scale: known[2] };
  if (name.endsWith("_m")) return { label: name, unit: "mm", scale: 1e3 };
  if (name.endsWith("_pa")) return { label: name, unit: "kPa", scale: 1e-3 };
  return { label: name, unit: "", scale: 1 };
}

export const METRIC_ORDER = Object.keys(METRIC_LABELS);

// Units at the edge: the API speaks SI (m, N, Pa, s); the page shows mm and kPa.

export const MM_PER_M = 1e3;
export const KPA_PER_PA = 1e-3;
export const mm = (m) => m * MM_PER_M;
export const toM = (mmValue) => mmValue / 1e3;
export const kPa = (pa) => pa * KPA_PER_PA;

const MINUS = "\u2212";
/** Beyond these magnitudes a number takes an exponent: far from any lab figure. */
const FIXED_MIN = 1e-6;
const FIXED_MAX = 1e15;

/**
 * How every number on the page reads: one rule, so a column or a sentence never mixes styles.
 * `how` is the count of significant figures (4 unless said) or {digits, decimals, sign}:
 * - `digits` significant figures in fixed notation, trailing zeros kept (0.3000 beside 0.4101,
 *   not 0.3: the same precision prints the same length; 0.0007964, not 7.964e-4);
 * - an exact integer as itself (a setting or a count: K 600, 60 s, 540 steps), and a magnitude
 *   of 10^digits or more to the unit (12346, not 1.235e+4);
 * - `decimals` instead of digits: that many decimals (a run-clock reading, a change in %);
 * - `sign`: a "+" before a positive number (a change);
 * - negatives with a true minus (−), a rounded −0 as 0, "–" when there is no number;
 * - an exponent only below 1e-6 or from 1e15 on, which no lab quantity here reaches.
 * Values a person edits (input fields) are fieldValue's instead: plain ASCII for the parser.
 */
export function fmt(value, how = 4) {
  const { digits = 4, decimals = null, sign = false } = typeof how === "number" ? { digits: how } : how;
  if (value === null || value === undefined || value === "") return "–";
  const v = Number(value);
  if (Number.isNaN(v)) return "–";
  if (!Number.isFinite(v)) return v > 0 ? "∞" : `${MINUS}∞`;
  const text = decimals === null ? significant(Math.abs(v), digits) : Math.abs(v).toFixed(decimals);
  if (!/[1-9]/.test(text)) return text; // zero after rounding: no sign
  if (v < 0) return `${MINUS}${text}`;
  return sign ? `+${text}` : text;
}

/** A magnitude (>= 0) to `digits` significant figures, by fmt's rule. */
function significant(magnitude, digits) {
  if (magnitude === 0) return "0";
  if (Number.isInteger(magnitude) && magnitude < FIXED_MAX) return String(magnitude);
  if (magnitude < FIXED_MIN || magnitude >= FIXED_MAX) return magnitude.toExponential(digits - 1).replace("e+", "e");
  const rounded = Number(magnitude.toPrecision(digits)); // 9.9996 -> 10.00: count from the result
  if (rounded >= 10 ** digits) return String(Math.round(magnitude));
  const places = Math.max(0, digits - 1 - Math.floor(Math.log10(rounded)));
  return rounded.toFixed(places);
}

/** How a change in % reads wherever one is shown (a comparison, a study): "−24.0", "+3.1". */
export const CHANGE_PCT = { decimals: 1, sign: true };

/** A number for an input field: at most `digits` significant figures, plain ASCII (the field
 * parses it back), no trailing zeros: what a person would type. */
export function fieldValue(value, digits = 4) {
  return String(Number(Number(value).toPrecision(digits)));
}

/**
 * How a metric from the API (SI name with a unit suffix) is shown: label, unit and scale.
 * Metric names follow `antrum simulate --json` (controller.evaluation.metrics.METRIC_NAMES).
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

/** The unit a time of `totalS` seconds reads in: s up to 2 min, min up to 2 h, then h, with
 * its factor from seconds. */
export function timeUnit(totalS) {
  if (totalS <= 120) return { unit: "s", perS: 1 };
  if (totalS <= 2 * 3600) return { unit: "min", perS: 1 / 60 };
  return { unit: "h", perS: 1 / 3600 };
}

/** A length in seconds as a person reads it: "45 s", "20 min", "2.35 h". */
export function durationText(seconds) {
  if (seconds === null || seconds === undefined || !Number.isFinite(Number(seconds))) return "–";
  const { unit, perS } = timeUnit(Number(seconds));
  return `${fmt(Number(seconds) * perS, 3)} ${unit}`;
}

/** Seconds as a clock: "4:12", "1:04:12" (whole seconds, rounded up: never "0:00 left" early). */
export function clockText(seconds) {
  const total = Math.max(0, Math.ceil(seconds));
  const h = Math.floor(total / 3600);
  const m = Math.floor((total % 3600) / 60);
  const s = String(total % 60).padStart(2, "0");
  return h ? `${h}:${String(m).padStart(2, "0")}:${s}` : `${m}:${s}`;
}

// Fixed-capacity ring buffers for the live stream: append is O(1) and allocation-free, so a
// burst of samples never makes the page stutter; the plots copy out once per animation frame.

export const N_BELLOWS = 5;

export class SampleRing {
  /** capacity: samples kept per channel; fields: per-bellow field names (SI, e.g. "disp_m"). */
  constructor(capacity, fields) {
    this.capacity = capacity;
    this.fields = fields;
    this.t = new Float64Array(capacity);
    this.data = {};
    for (const field of fields) {
      this.data[field] = Array.from({ length: N_BELLOWS }, () => new Float64Array(capacity));
    }
    this.clear();
  }

  clear() {
    this.start = 0;
    this.length = 0;
    this.total = 0;
  }

  /** Append one step: t_s (s) and, per field, an array of five values (missing fields -> NaN). */
  push(tS, values) {
    const index = (this.start + this.length) % this.capacity;
    this.t[index] = tS;
    for (const field of this.fields) {
      const row = values[field];
      const columns = this.data[field];
      for (let b = 0; b < N_BELLOWS; b += 1) {
        columns[b][index] = row ? Number(row[b]) : Number.NaN;
      }
    }
    if (this.length < this.capacity) this.length += 1;
    else this.start = (this.start + 1) % this.capacity;
    this.total += 1;
  }

  /**
   * Put samples older than the oldest one held before it (a page that opens during or after a
   * run fills in the run's stored tail): `times` ascending (s), `values(i)` the i-th sample's
   * {field: five values}. Samples at or after the oldest held are left out; when the two do not
   * fit, the oldest go. Copies what is held once: for a page's first read, not per sample.
   */
  prepend(times, values) {
    const oldest = this.length ? this.t[this.start] : Infinity;
    let count = 0;
    while (count < times.length && times[count] < oldest) count += 1;
    const held = Array.from({ length: this.length }, (_, i) => (this.start + i) % this.capacity);
    const heldT = held.map((index) => this.t[index]);
    const heldRows = held.map((index) =>
      Object.fromEntries(this.fields.map((f) => [f, this.data[f].map((column) => column[index])])),
    );
    this.clear();
    for (let i = 0; i < count; i += 1) this.push(times[i], values(i));
    heldT.forEach((t, k) => this.push(t, heldRows[k]));
  }

  /** Time of the newest sample (NaN when empty). */
  lastT() {
    if (this.length === 0) return Number.NaN;
    return this.t[(this.start + this.length - 1) % this.capacity];
  }

  /** Index (0 = oldest) of the first sample with t >= tMin, by bisection (times are ordered). */
  firstIndexAtOrAfter(tMin) {
    let lo = 0;
    let hi = this.length;
    while (lo < hi) {
      const mid = (lo + hi) >> 1;
      if (this.t[(this.start + mid) % this.capacity] < tMin) lo = mid + 1;
      else hi = mid;
    }
    return lo;
  }

  /**
   * Oldest-first copies of the samples with t >= tMin: {t, get(field, bellow, scale)}.
   * `get` returns a plain array scaled for display (mm, kPa) so units stay at the edge.
   */
  window(tMin) {
    const from = this.firstIndexAtOrAfter(tMin);
    const n = this.length - from;
    const t = new Array(n);
    for (let i = 0; i < n; i += 1) t[i] = this.t[(this.start + from + i) % this.capacity];
    const get = (field, bellow, scale = 1) => {
      const source = this.data[field][bellow];
      const out = new Array(n);
      for (let i = 0; i < n; i += 1) {
        const v = source[(this.start + from + i) % this.capacity];
        out[i] = Number.isNaN(v) ? null : v * scale;
      }
      return out;
    };
    return { t, n, get };
  }
}

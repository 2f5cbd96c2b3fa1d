#include "uart_bits.h"

namespace hil {

namespace {

int parity_bit(uint16_t v, int bits, int parity) {
  int ones = 0;
  for (int i = 0; i < bits; ++i) ones += (v >> i) & 1;
  return parity == 1 ? (ones & 1) : !(ones & 1);
}

// Line level at time u, in transmitter bit times from the start edge.
int level(uint16_t sent, const UartFormat& f, double u) {
  if (u < 0.0) return 1;
  const int bit = static_cast<int>(u);
  const int frame = f.frame_bits();
  if (bit == 0 || bit == frame) return 0;  // this start bit, and the next one
  if (bit > frame) return 1;
  if (bit <= f.data_bits) return (sent >> (bit - 1)) & 1;
  if (f.parity != 0 && bit == f.data_bits + 1) return parity_bit(sent, f.data_bits, f.parity);
  return 1;  // stop bit(s)
}

}  // namespace

Received receive(uint16_t sent, const UartFormat& f, double tx_baud, double rx_baud,
                 int samples_per_bit, double phase) {
  const int s = samples_per_bit;
  const double sample_s = 1.0 / (rx_baud * s);
  const double t_edge = phase * sample_s;  // first sample that sees the start bit low
  auto vote = [&](int bit_index) {
    int ones = 0;
    for (int k = 0; k < 3; ++k) {
      const int sample = bit_index * s + s / 2 + k - 1;  // samples S/2..S/2+2, counted from 1
      ones += level(sent, f, (t_edge + sample * sample_s) * tx_baud);
    }
    return ones >= 2 ? 1 : 0;
  };
  Received r{0, false, false};
  for (int i = 0; i < f.data_bits; ++i) r.value |= static_cast<uint16_t>(vote(1 + i) << i);
  int next = 1 + f.data_bits;
  if (f.parity != 0) {
    r.parity_error = vote(next) != parity_bit(r.value, f.data_bits, f.parity);
    ++next;
  }
  r.framing_error = vote(0) != 0 || vote(next) != 1;  // start bit must still read low
  return r;
}

void tolerance(const UartFormat& f, int samples_per_bit, double* ratio_lo, double* ratio_hi) {
  const double step = 0.0005;
  const double phases[] = {0.0, 0.25, 0.5, 0.75, 0.999};
  const int values = 1 << f.data_bits;
  auto all_intact = [&](double ratio) {
    for (int v = 0; v < values; ++v) {
      for (double ph : phases) {
        if (!receive(static_cast<uint16_t>(v), f, ratio, 1.0, samples_per_bit, ph).intact(v)) {
          return false;
        }
      }
    }
    return true;
  };
  double lo = 1.0, hi = 1.0;
  while (lo > 0.8 && all_intact(lo - step)) lo -= step;
  while (hi < 1.2 && all_intact(hi + step)) hi += step;
  *ratio_lo = lo;
  *ratio_hi = hi;
}

}  // namespace hil

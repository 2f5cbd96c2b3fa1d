// One asynchronous character as a receiver samples it, bit by bit: whether a byte survives a
// baud-rate mismatch between the two ends. The receiver (the AVR USART's scheme, datasheet
// "Asynchronous Data Reception", which most UARTs share) detects the start edge on its sample
// clock (S samples a bit: 16, or 8 with U2X), then takes the majority of samples S/2, S/2+1,
// S/2+2 of each bit; a low stop bit is a framing error. The transmitter's next start bit
// follows the stop bit at once (a busy line, the worst case for a slow receiver).
#pragma once
#include <stdint.h>

namespace hil {

struct UartFormat {
  int data_bits = 8;
  int parity = 0;  // 0 none, 1 even, 2 odd
  int stop_bits = 1;
  int frame_bits() const { return 1 + data_bits + (parity != 0 ? 1 : 0) + stop_bits; }
};

struct Received {
  uint16_t value;
  bool framing_error;
  bool parity_error;
  bool intact(uint16_t sent) const { return value == sent && !framing_error && !parity_error; }
};

// phase in [0, 1): where within one receiver sample period the transmitter's start edge falls.
Received receive(uint16_t sent, const UartFormat& f, double tx_baud, double rx_baud,
                 int samples_per_bit, double phase);

// The range of tx/rx baud ratios around 1 for which every character at every phase arrives
// intact (searched in steps of 0.05 %).
void tolerance(const UartFormat& f, int samples_per_bit, double* ratio_lo, double* ratio_hi);

}  // namespace hil

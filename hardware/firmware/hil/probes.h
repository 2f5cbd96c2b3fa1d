// The board's budget in CPU cycles, from the marks the sketch's debug build writes to GPIOR0
// (antrum/hil_probes.h): each write is stamped with simavr's cycle counter, and intervals
// between marks are collected. The production .elf never writes GPIOR0: then only the stack
// figure (SRAM painted at load, mcu.h) is reported.
#pragma once
#include <stdint.h>

#include <sim_avr.h>

#include "events.h"

namespace hil {

struct CycleStats {
  long count = 0;
  uint64_t min = 0, max = 0;
  double sum = 0.0;
  void add(uint64_t cycles);
};

class Probes {
 public:
  // Intervals are counted from `after_s` past the first HELLO (a negative after_s: from boot).
  Probes(avr_t* avr, const Events& events, const double* first_hello_s, double after_s);
  void report() const;  // one "budget" event per interval kind that was seen
  long marks() const { return marks_; }

 private:
  static void on_mark(avr_t* avr, avr_io_addr_t addr, uint8_t v, void* param);
  void mark(uint8_t id, uint64_t now);

  bool counting() const;

  const Events& events_;
  const double* first_hello_s_;
  double after_s_;
  long marks_ = 0;
  uint8_t last_id_ = 0;
  uint64_t last_at_ = 0;
  uint64_t loop_at_ = 0, sweep_at_ = 0, frame_at_ = 0, write_at_ = 0;
  CycleStats loop_, sweep_, decode_, encode_, write_;
};

}  // namespace hil

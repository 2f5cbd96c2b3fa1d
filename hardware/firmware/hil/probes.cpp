#include "probes.h"

#include <sim_io.h>

#include "hil_probes.h"
#include "m2560.h"

namespace hil {

void CycleStats::add(uint64_t cycles) {
  if (count == 0 || cycles < min) min = cycles;
  if (count == 0 || cycles > max) max = cycles;
  sum += static_cast<double>(cycles);
  ++count;
}

Probes::Probes(avr_t* avr, const Events& events, const double* first_hello_s, double after_s)
    : events_(events), first_hello_s_(first_hello_s), after_s_(after_s) {
  avr_register_io_write(avr, GPIOR0, on_mark, this);
}

bool Probes::counting() const {
  if (after_s_ < 0.0) return true;
  return *first_hello_s_ >= 0.0 && events_.clock().t_s() >= *first_hello_s_ + after_s_;
}

void Probes::on_mark(avr_t* avr, avr_io_addr_t addr, uint8_t v, void* param) {
  avr_core_watch_write(avr, addr, v);
  static_cast<Probes*>(param)->mark(v, avr->cycle);
}

// Intervals: loop pass = loop mark to the next; sweep = its begin to its end; COMMAND = the
// delimiter going into the core to the core's "command" event; SENSORS encoding = the sweep's
// end to the write that follows it directly (force check, payload, CRC, COBS); serial write =
// copying the frame into Serial's transmit buffer (it waits only when the buffer is full).
void Probes::mark(uint8_t id, uint64_t now) {
  ++marks_;
  if (!counting()) {  // follow the marks, collect nothing yet
    last_id_ = id;
    last_at_ = now;
    loop_at_ = sweep_at_ = frame_at_ = write_at_ = 0;
    return;
  }
  switch (id) {
    case kProbeLoop:
      if (loop_at_ != 0) loop_.add(now - loop_at_);
      loop_at_ = now;
      break;
    case kProbeSweepBegin:
      sweep_at_ = now;
      break;
    case kProbeSweepEnd:
      if (sweep_at_ != 0) sweep_.add(now - sweep_at_);
      break;
    case kProbeFrameEnd:
      frame_at_ = now;
      break;
    case kProbeCommandDone:
      if (frame_at_ != 0) decode_.add(now - frame_at_);
      frame_at_ = 0;
      break;
    case kProbeWriteBegin:
      if (last_id_ == kProbeSweepEnd) encode_.add(now - last_at_);
      write_at_ = now;
      break;
    case kProbeWriteEnd:
      if (write_at_ != 0) write_.add(now - write_at_);
      break;
    default:
      break;
  }
  last_id_ = id;
  last_at_ = now;
}

void Probes::report() const {
  const struct {
    const char* name;
    const CycleStats& s;
  } rows[] = {{"loop_pass", loop_},
              {"sensor_sweep", sweep_},
              {"decode_command", decode_},
              {"encode_sensors", encode_},
              {"serial_write", write_}};
  const double us_per_cycle = 1e6 / events_.clock().f_hz;
  for (const auto& r : rows) {
    if (r.s.count == 0) continue;
    const double mean = r.s.sum / static_cast<double>(r.s.count);
    events_.emitf("budget", kNoBellow, static_cast<long>(r.s.max),
                  "name=%s count=%ld min_cycles=%llu mean_cycles=%.1f max_cycles=%llu "
                  "max_us=%.1f mean_us=%.1f",
                  r.name, r.s.count, static_cast<unsigned long long>(r.s.min), mean,
                  static_cast<unsigned long long>(r.s.max), r.s.max * us_per_cycle,
                  mean * us_per_cycle);
  }
}

}  // namespace hil

// Simulated time, and the harness's log: one line per event on stderr, in the emulator's format
//   event NAME bellow=B value=V t_s=T [key=value ...]
// t_s is simulated time (the AVR's cycle counter over its clock), which the pacer keeps in step
// with wall time. hardware/firmware/host/hil.py reads these lines.
#pragma once
#include <stdint.h>

namespace hil {

constexpr int kNoBellow = 255;

// The AVR's clock: simavr's cycle counter at f_hz.
struct SimClock {
  const uint64_t* cycle;
  double f_hz;

  double t_s() const { return static_cast<double>(*cycle) / f_hz; }
  uint64_t now() const { return *cycle; }
  uint64_t cycles(double seconds) const {
    return seconds <= 0.0 ? 0 : static_cast<uint64_t>(seconds * f_hz + 0.5);
  }
};

class Events {
 public:
  explicit Events(const SimClock& clock, bool quiet = false) : clock_(clock), quiet_(quiet) {}

  const SimClock& clock() const { return clock_; }
  // extra: "key=value ..." appended as is (may be nullptr).
  void emit(const char* name, int bellow, long value, const char* extra = nullptr) const;
  // The same with printf-style extra fields.
  void emitf(const char* name, int bellow, long value, const char* fmt, ...) const
      __attribute__((format(printf, 5, 6)));

 private:
  SimClock clock_;
  bool quiet_;
};

}  // namespace hil

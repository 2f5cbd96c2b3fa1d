// Keeps simulated time in step with wall time: simavr runs as fast as the host allows (about
// 3x real time for this firmware on a quiet machine), so the pacer sleeps whenever the AVR is
// ahead. When the process is not scheduled for a while (a loaded machine) simulated time falls
// behind. A lag of up to 50 ms is caught up by running flat out; a longer one is dropped (the
// reference moves, the AVR simply did not see that time pass), because racing through it
// would stretch the host's gaps as the firmware sees them: a 100 ms pause of the harness,
// caught up at 3x, turns a 55 ms gap between two COMMANDs into 255 ms of simulated time, and
// the firmware's 250 ms watchdog vents. The time dropped is the AVR's only: pace() returns it,
// and the bench runs the plant through it on the valves' last outputs (Bench::coast), as a
// real bellow keeps moving and as the emulator's plant does after a late wake-up. The ratio of
// simulated to wall time, the longest lag, and the time dropped are reported.
#pragma once

#include <time.h>

#include "events.h"

namespace hil {

class Pacer {
 public:
  explicit Pacer(const Events& events);

  // Call every step: sleeps while the simulation is ahead. Returns the wall time dropped by
  // this call (s; 0 unless the lag was over the limit).
  double pace(double sim_s);
  void report() const;       // a "pace" event with the figures so far
  double ratio() const;      // simulated over wall seconds since the start
  double max_lag_s() const { return max_lag_s_; }

 private:
  double wall_s() const;

  const Events& events_;
  timespec start_;
  double offset_s_ = 0.0;     // wall time dropped by re-anchoring
  double sim_start_s_ = -1.0;
  double last_sim_s_ = 0.0;
  double max_lag_s_ = 0.0;
  double next_report_s_ = 0.0;
  double next_behind_s_ = 0.0;
  long reanchors_ = 0;
};

}  // namespace hil

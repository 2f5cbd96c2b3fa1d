// Keeps simulated time in step with wall time: simavr runs as fast as the host allows (about
// 3x real time for this firmware on a quiet machine), so the pacer sleeps whenever the AVR is
// ahead. When the host cannot keep up (a loaded machine) simulated time falls behind; the lag
// and the ratio of simulated to wall time are reported, and after a lag of a second (the
// process was stopped) the reference is moved rather than the lost time raced through.
#pragma once

#include <time.h>

#include "events.h"

namespace hil {

class Pacer {
 public:
  explicit Pacer(const Events& events);

  void pace(double sim_s);   // call every step: sleeps while the simulation is ahead
  void report() const;       // a "pace" event with the figures so far
  double ratio() const;      // simulated over wall seconds since the start
  double max_lag_s() const { return max_lag_s_; }

 private:
  double wall_s() const;

  const Events& events_;
  timespec start_;
  double offset_s_ = 0.0;     // wall time skipped by re-anchoring
  double sim_start_s_ = -1.0;
  double last_sim_s_ = 0.0;
  double max_lag_s_ = 0.0;
  double next_report_s_ = 0.0;
  double next_behind_s_ = 0.0;
  long reanchors_ = 0;
};

}  // namespace hil

#include "pacer.h"

#include <math.h>

namespace hil {

namespace {

constexpr double kAheadS = 0.5e-3;   // sleep once the AVR is this far ahead of the wall clock
constexpr double kReanchorS = 0.050;  // a longer lag is dropped, not raced through
constexpr double kReportEveryS = 5.0;

}  // namespace

Pacer::Pacer(const Events& events) : events_(events) { clock_gettime(CLOCK_MONOTONIC, &start_); }

double Pacer::wall_s() const {
  timespec now;
  clock_gettime(CLOCK_MONOTONIC, &now);
  return static_cast<double>(now.tv_sec - start_.tv_sec) +
         1e-9 * static_cast<double>(now.tv_nsec - start_.tv_nsec) - offset_s_;
}

double Pacer::pace(double sim_s) {
  if (sim_start_s_ < 0.0) sim_start_s_ = sim_s;
  last_sim_s_ = sim_s;
  const double ahead_s = (sim_s - sim_start_s_) - wall_s();
  double dropped_s = 0.0;
  if (ahead_s > kAheadS) {
    const timespec nap = {0, static_cast<long>(ahead_s * 1e9)};
    nanosleep(&nap, nullptr);
  } else if (-ahead_s > kReanchorS) {
    dropped_s = -ahead_s;
    offset_s_ += dropped_s;
    ++reanchors_;
    if (sim_s >= next_behind_s_) {  // at most once a second; the totals go in "pace"
      events_.emitf("pace_dropped", kNoBellow, lround(-ahead_s * 1e3),
                    "lag_ms=%.1f dropped_ms=%.1f", -ahead_s * 1e3, offset_s_ * 1e3);
      next_behind_s_ = sim_s + 1.0;
    }
  }
  if (-ahead_s > max_lag_s_) max_lag_s_ = -ahead_s;
  if (sim_s >= next_report_s_) {
    if (next_report_s_ > 0.0) report();
    next_report_s_ = sim_s + kReportEveryS;
  }
  return dropped_s;
}

double Pacer::ratio() const {
  const double wall = wall_s() + offset_s_;  // the dropped time counts against the ratio
  return wall > 0.0 ? (last_sim_s_ - sim_start_s_) / wall : 1.0;
}

void Pacer::report() const {
  events_.emitf("pace", kNoBellow, lround(1000.0 * ratio()),
                "ratio=%.4f max_lag_ms=%.2f dropped_ms=%.1f reanchors=%ld", ratio(),
                max_lag_s_ * 1e3, offset_s_ * 1e3, reanchors_);
}

}  // namespace hil

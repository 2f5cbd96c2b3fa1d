#include "board.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

#include "valve_pins.h"

namespace emu {

namespace {

constexpr int kBellows = 5;

int16_t to_i16(double counts) {
  const double r = floor(counts + 0.5);
  if (r > 32767.0) return 32767;
  if (r < -32768.0) return -32768;
  return static_cast<int16_t>(r);
}

}  // namespace

MonotonicClock::MonotonicClock() { clock_gettime(CLOCK_MONOTONIC, &start_); }

double MonotonicClock::seconds() const {
  timespec now;
  clock_gettime(CLOCK_MONOTONIC, &now);
  return static_cast<double>(now.tv_sec - start_.tv_sec) +
         1e-9 * static_cast<double>(now.tv_nsec - start_.tv_nsec);
}

uint32_t MonotonicClock::micros() {
  return static_cast<uint32_t>(static_cast<uint64_t>(seconds() * 1e6));
}

antrum::DeviceConfig make_config(const Options& opts) {
  antrum::DeviceConfig cfg;
  cfg.protocol_version = static_cast<uint8_t>(opts.protocol_version);
  cfg.n_bellows = kBellows;
  cfg.has_pressure = opts.has_pressure;
  cfg.stream_hz = static_cast<uint16_t>(opts.stream_hz);
  cfg.watchdog_ms = static_cast<uint16_t>(opts.watchdog_ms);
  cfg.force_limit_n = static_cast<float>(opts.force_limit_n);
  for (int i = 0; i < kBellows; ++i) {
    antrum::BellowCalibration& c = cfg.cal[i];
    // 1 um a count keeps 31.2 mm of travel inside int16; 0.2 mN a count gives +-6.5 N.
    c.disp_m_per_count = 1.0e-6f * (1.0f + 0.01f * static_cast<float>(i));
    c.disp_offset = static_cast<int16_t>(10 * i - 20);
    c.force_n_per_count = 2.0e-4f * (1.0f + 0.02f * static_cast<float>(i));
    c.force_offset = static_cast<int16_t>(50 + 7 * i);
    c.pressure_pa_per_count = 10.0f;
    c.pressure_offset = static_cast<int16_t>(i - 2);
  }
  return cfg;
}

PlantParams make_plant_params(const Options& opts) {
  PlantParams p;
  p.contact_stiffness_n_per_m = opts.contact_stiffness_n_per_m;
  for (int i = 0; i < kBellows && opts.n_contacts > 0; ++i) {
    p.has_contact[i] = true;
    p.contact_at_m[i] = 1e-3 * opts.contact_at_mm[opts.n_contacts == 1 ? 0 : i];
  }
  return p;
}

void ProxSampler::sense(double plant_s) {
  if (period_s_ <= 0.0 || plant_s < next_s_) return;
  for (int i = 0; i < kBellows; ++i) held_m_[i] = plant_.disp_m(i);
  next_s_ = next_s_ < 0.0 ? plant_s + period_s_ : next_s_ + period_s_;
  if (next_s_ <= plant_s) next_s_ = plant_s + period_s_;  // after a skip
}

PlantSensors::PlantSensors(const Plant& plant, const ProxSampler& prox,
                           const antrum::DeviceConfig& cfg, const Options& opts)
    : plant_(plant), prox_(prox), cfg_(cfg), opts_(opts) {}

int PlantSensors::read(antrum::SensorSample* out) {
  memset(out, 0, sizeof *out);
  for (int i = 0; i < cfg_.n_bellows; ++i) {
    const antrum::BellowCalibration& c = cfg_.cal[i];
    double force_n = plant_.contact_force_n(i);
    if (opts_.force_bias_bellow < 0 || opts_.force_bias_bellow == i) force_n += opts_.force_bias_n;
    out->disp[i] = to_i16(prox_.disp_m(i) / c.disp_m_per_count + c.disp_offset);
    out->force[i] = to_i16(force_n / c.force_n_per_count + c.force_offset);
    out->pressure[i] = to_i16(plant_.pressure_pa(i) / c.pressure_pa_per_count + c.pressure_offset);
  }
  return -1;
}

void PlantValves::set_pressure(uint8_t bellow, int16_t counts) {
  const double pa = static_cast<double>(counts) * cfg_.command_pa_per_count;
  plant_->set_command(bellow, steps_ > 0 ? board_pa(bellow, counts) : pa);
}

// The set-point the regulators see from the board's valves, as the harness reads their pins
// (hil/valves.cpp): PwmValves' duty map in whole steps (board::valve_steps), inflate duty x
// pressure_max + vacuum duty x pressure_min; zero opens the exhaust (atmosphere); a set-point
// under half a step shuts every valve, and the chamber holds its pressure.
double PlantValves::board_pa(uint8_t bellow, int16_t counts) const {
  if (counts == 0) return 0.0;
  const float pa = static_cast<float>(counts) * cfg_.command_pa_per_count;
  const board::ValveSteps s = board::valve_steps(pa, static_cast<float>(cfg_.pressure_min_pa),
                                                 static_cast<float>(cfg_.pressure_max_pa));
  if (s.inflate == 0 && s.vacuum == 0) return plant_->pressure_pa(bellow);
  const double n = static_cast<double>(steps_);
  return s.inflate / n * cfg_.pressure_max_pa + s.vacuum / n * cfg_.pressure_min_pa;
}

void StderrEvents::on_event(const char* name, uint8_t bellow, int32_t value) {
  const double t_s = clock_.seconds();
  if (strcmp(name, "vent_hello") == 0 && first_hello_s_ < 0.0) first_hello_s_ = t_s;
  if (!log_commands_ && strcmp(name, "command") == 0) return;
  fprintf(stderr, "event %s bellow=%d value=%ld t_s=%.6f\n", name, static_cast<int>(bellow),
          static_cast<long>(value), t_s);
  fflush(stderr);
}

}  // namespace emu

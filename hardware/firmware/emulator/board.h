// The emulator's "board": clock, sensors and valves of the core's HAL, backed by the plant.
#pragma once
#include <stdint.h>
#include <time.h>

#include "device.h"
#include "hal.h"
#include "options.h"
#include "plant.h"

namespace emu {

class MonotonicClock final : public antrum::Clock {
 public:
  MonotonicClock();
  uint32_t micros() override;
  double seconds() const;  // since start

 private:
  timespec start_;
};

// The firmware configuration the emulator announces in HELLO: distinct per-bellow offsets and
// scales, so a host that mixes up bellows or ignores the calibration reads wrong values.
antrum::DeviceConfig make_config(const Options& opts);
PlantParams make_plant_params(const Options& opts);

// The displacement as the proximity sensor gives it: with a period (--prox-period-ms), a new
// reading of every bellow each period of plant time, free-running from the start as the
// VCNL4040 does from power-on (hil/i2c_devices.cpp), held in between; else the plant's now.
class ProxSampler {
 public:
  ProxSampler(const Plant& plant, double period_s) : plant_(plant), period_s_(period_s) {}
  void sense(double plant_s);  // after every plant step
  double disp_m(int i) const { return period_s_ > 0.0 ? held_m_[i] : plant_.disp_m(i); }

 private:
  const Plant& plant_;
  double period_s_;
  double next_s_ = -1.0;
  double held_m_[antrum::kMaxBellows] = {};
};

class PlantSensors final : public antrum::SensorBus {
 public:
  PlantSensors(const Plant& plant, const ProxSampler& prox, const antrum::DeviceConfig& cfg,
               const Options& opts);
  int read(antrum::SensorSample* out) override;

 private:
  const Plant& plant_;
  const ProxSampler& prox_;
  const antrum::DeviceConfig& cfg_;
  const Options& opts_;
};

// Set-points into the plant; with steps > 0 (--board-valves) through the board's valves.
class PlantValves final : public antrum::Valves {
 public:
  PlantValves(Plant* plant, const antrum::DeviceConfig& cfg, int steps)
      : plant_(plant), cfg_(cfg), steps_(steps) {}
  void set_pressure(uint8_t bellow, int16_t counts) override;
  void vent_all() override { plant_->vent_all(); }

 private:
  double board_pa(uint8_t bellow, int16_t counts) const;

  Plant* plant_;
  const antrum::DeviceConfig& cfg_;
  int steps_;
};

// Prints "event NAME bellow=B value=V t_s=T" lines on stderr for tests and people to follow.
class StderrEvents final : public antrum::EventSink {
 public:
  StderrEvents(const MonotonicClock& clock, bool log_commands)
      : clock_(clock), log_commands_(log_commands) {}
  void on_event(const char* name, uint8_t bellow, int32_t value) override;
  double first_hello_s() const { return first_hello_s_; }

 private:
  const MonotonicClock& clock_;
  bool log_commands_;
  double first_hello_s_ = -1.0;
};

}  // namespace emu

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

class PlantSensors final : public antrum::SensorBus {
 public:
  PlantSensors(const Plant& plant, const antrum::DeviceConfig& cfg, const Options& opts);
  int read(antrum::SensorSample* out) override;

 private:
  const Plant& plant_;
  const antrum::DeviceConfig& cfg_;
  const Options& opts_;
};

class PlantValves final : public antrum::Valves {
 public:
  PlantValves(Plant* plant, const antrum::DeviceConfig& cfg) : plant_(plant), cfg_(cfg) {}
  void set_pressure(uint8_t bellow, int16_t counts) override;
  void vent_all() override { plant_->vent_all(); }

 private:
  Plant* plant_;
  const antrum::DeviceConfig& cfg_;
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

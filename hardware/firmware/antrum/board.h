// Board bindings of the Antrum sketch: the core's HAL (hal.h) on Wire, Serial and the valve
// pins. In a header, so the Arduino builder's prototype generation leaves it alone.
#pragma once
#include <Arduino.h>
#include <Wire.h>
#include <device.h>

namespace board {

constexpr uint8_t kBellows = 5;
constexpr uint8_t kMuxAddress = 0x70;  // TCA9548A, A0..A2 low
constexpr uint8_t kProxAddress = 0x60;
constexpr uint8_t kProxConfReg = 0x03;  // PS_CONF1/2
constexpr uint8_t kProxDataReg = 0x08;  // PS_DATA, little-endian
constexpr uint8_t kForceAddress = 0x48;
constexpr uint8_t kForceConvReg = 0x00;    // conversion result, big-endian
constexpr uint8_t kForceConfigReg = 0x01;  // AIN0-AIN1, +-4.096 V, continuous, 860 SPS
constexpr uint16_t kForceConfig = 0x02E3;

const uint8_t kInflatePin[kBellows] = {2, 3, 4, 5, 6};
const uint8_t kVacuumPin[kBellows] = {7, 8, 9, 10, 11};
const uint8_t kExhaustPin[kBellows] = {22, 24, 26, 28, 30};  // HIGH: open to atmosphere

// From the lab's calibration session (the host may override it with a calibration file).
// disp: a linear fit over the stroke; the VCNL4040 is not linear over 31 mm, so refit it for
// the working range or linearise in read() below with a lookup table of your sensor.
inline antrum::DeviceConfig make_config() {
  antrum::DeviceConfig cfg;
  cfg.n_bellows = kBellows;
  cfg.has_pressure = false;  // set-points only: no per-bellow pressure sensor on this rig
  cfg.stream_hz = 100;       // 5 x (mux + 2 sensors) at 400 kHz I2C take about 2 ms
  for (uint8_t i = 0; i < kBellows; ++i) {
    cfg.cal[i] = {2.0e-6f, 1200, 1.25e-4f, 0, 10.0f, 0};
  }
  return cfg;
}

class BoardClock final : public antrum::Clock {
 public:
  uint32_t micros() override { return static_cast<uint32_t>(::micros()); }
};

class UsbSerial final : public antrum::SerialPort {
 public:
  size_t writable() override { return static_cast<size_t>(Serial.availableForWrite()); }
  void write(const uint8_t* data, size_t len) override { Serial.write(data, len); }
};

inline bool select_channel(uint8_t ch) {
  Wire.beginTransmission(kMuxAddress);
  Wire.write(static_cast<uint8_t>(1u << ch));
  return Wire.endTransmission() == 0;
}

inline bool write_reg16(uint8_t addr, uint8_t reg, uint8_t first, uint8_t second) {
  Wire.beginTransmission(addr);
  Wire.write(reg);
  Wire.write(first);
  Wire.write(second);
  return Wire.endTransmission() == 0;
}

inline bool read_reg16(uint8_t addr, uint8_t reg, bool little_endian, uint16_t* out) {
  Wire.beginTransmission(addr);
  Wire.write(reg);
  if (Wire.endTransmission(false) != 0) return false;
  if (Wire.requestFrom(addr, static_cast<uint8_t>(2)) != 2) return false;
  const uint16_t a = static_cast<uint16_t>(Wire.read());
  const uint16_t b = static_cast<uint16_t>(Wire.read());
  *out = little_endian ? static_cast<uint16_t>(a | (b << 8)) : static_cast<uint16_t>((a << 8) | b);
  return true;
}

class MuxSensors final : public antrum::SensorBus {
 public:
  bool begin() {
    bool ok = true;
    for (uint8_t i = 0; i < kBellows; ++i) {
      ok &= select_channel(i);
      ok &= write_reg16(kProxAddress, kProxConfReg, 0x00, 0x08);  // on, 16-bit output
      ok &= write_reg16(kForceAddress, kForceConfigReg, kForceConfig >> 8, kForceConfig & 0xFF);
    }
    return ok;
  }

  int read(antrum::SensorSample* out) override {
    for (uint8_t i = 0; i < kBellows; ++i) {
      uint16_t prox = 0;
      uint16_t force = 0;
      if (!select_channel(i) || !read_reg16(kProxAddress, kProxDataReg, true, &prox) ||
          !read_reg16(kForceAddress, kForceConvReg, false, &force)) {
        return i;
      }
      out->disp[i] = static_cast<int16_t>(prox > 32767u ? 32767u : prox);
      out->force[i] = static_cast<int16_t>(force);  // the ADS1115 result is two's complement
      out->pressure[i] = 0;
    }
    return -1;
  }
};

// Proportional valve duty from the set-point; the duty-to-pressure map is part of the lab
// calibration (command_pa_per_count). Zero opens the exhaust.
class PwmValves final : public antrum::Valves {
 public:
  explicit PwmValves(const antrum::DeviceConfig& cfg) : cfg_(cfg) {}

  void set_pressure(uint8_t i, int16_t counts) override {
    const float pa = static_cast<float>(counts) * cfg_.command_pa_per_count;
    const float up = pa > 0 ? pa / static_cast<float>(cfg_.pressure_max_pa) : 0.0f;
    const float down = pa < 0 ? pa / static_cast<float>(cfg_.pressure_min_pa) : 0.0f;
    digitalWrite(kExhaustPin[i], counts == 0 ? HIGH : LOW);
    analogWrite(kInflatePin[i], static_cast<int>(255.0f * up + 0.5f));
    analogWrite(kVacuumPin[i], static_cast<int>(255.0f * down + 0.5f));
  }

  void vent_all() override {
    for (uint8_t i = 0; i < kBellows; ++i) {
      analogWrite(kInflatePin[i], 0);
      analogWrite(kVacuumPin[i], 0);
      digitalWrite(kExhaustPin[i], HIGH);
    }
  }

 private:
  const antrum::DeviceConfig& cfg_;
};

// The board's single instances (this header is included by antrum.ino only).
const antrum::DeviceConfig kConfig = make_config();
BoardClock board_clock;
UsbSerial usb_serial;
MuxSensors sensors;
PwmValves valves(kConfig);
antrum::Device device(kConfig, board_clock, usb_serial, sensors, valves);

}  // namespace board

// Board bindings of the Antrum sketch: the core's HAL (hal.h) on Wire, Serial and the valve
// pins. In a header, so the Arduino builder's prototype generation leaves it alone.
#pragma once
#include <Arduino.h>
#include <Wire.h>
#include <avr/wdt.h>
#include <device.h>
#include <string.h>

#include "hil_probes.h"
#include "valve_pins.h"

// Debug build only (ANTRUM_DEFINES=-DANTRUM_HIL_PROBES bash build_avr.sh DIR): a timing mark
// for the HIL harness. The production build compiles every mark away.
#ifdef ANTRUM_HIL_PROBES
#define ANTRUM_PROBE(id) (GPIOR0 = (id))
#else
#define ANTRUM_PROBE(id) ((void)0)
#endif

namespace board {

constexpr uint8_t kMuxAddress = 0x70;  // TCA9548A, A0..A2 low
constexpr uint8_t kProxAddress = 0x60;
constexpr uint8_t kProxConfReg = 0x03;  // PS_CONF1/2
constexpr uint8_t kProxDataReg = 0x08;  // PS_DATA, little-endian
constexpr uint8_t kForceAddress = 0x48;
constexpr uint8_t kForceConvReg = 0x00;    // conversion result, big-endian
constexpr uint8_t kForceConfigReg = 0x01;  // AIN0-AIN1, +-4.096 V, continuous, 860 SPS
constexpr uint16_t kForceConfig = 0x02E3;

// The AVR's hardware watchdog resets the board when loop() stops coming round (a hang the
// firmware's own 250 ms host watchdog, which runs in loop(), cannot see). 120 ms nominal
// (16K cycles of the 128 kHz watchdog oscillator): the worst loop() pass measured on the
// simulated board is 10.7 ms, the one that sends HELLO (bench/bench_hil.py). A reset vents.
constexpr uint8_t kHardwareWatchdog = WDTO_120MS;

// One bellow's valves to vent: exhaust open (pull-up first, so it never drives low), inflate
// and vacuum shut. The pin numbers are template constants, not loads from the arrays above:
// from .init3 (vent_at_reset) nothing in RAM is initialised yet, not even those arrays.
template <uint8_t I>
inline void vent_bellow_pins() {
  constexpr uint8_t exhaust = kExhaustPin[I], inflate = kInflatePin[I], vacuum = kVacuumPin[I];
  digitalWrite(exhaust, HIGH);
  pinMode(exhaust, OUTPUT);
  digitalWrite(inflate, LOW);
  pinMode(inflate, OUTPUT);
  digitalWrite(vacuum, LOW);
  pinMode(vacuum, OUTPUT);
}

// Every valve pin an output and vented; digitalWrite/pinMode read only their tables in flash.
inline void vent_pins() {
  static_assert(kBellows == 5, "vent_pins() names each bellow");
  vent_bellow_pins<0>();
  vent_bellow_pins<1>();
  vent_bellow_pins<2>();
  vent_bellow_pins<3>();
  vent_bellow_pins<4>();
}

// From the lab's calibration session (the host may override it with a calibration file).
// disp: a linear fit over the stroke; the VCNL4040 is not linear over 31 mm, so refit it for
// the working range or linearise in read() below with a lookup table of your sensor.
inline antrum::DeviceConfig make_config() {
  antrum::DeviceConfig cfg;
  cfg.n_bellows = kBellows;
  cfg.has_pressure = false;  // set-points only: no per-bellow pressure sensor on this rig
  cfg.stream_hz = 100;       // 5 x (mux + 2 sensors) at 400 kHz I2C take 2.9 ms (HIL)
  // Below the force the ADS1115 can report at this calibration: 32767 x 1.25e-4 N = 4.096 N
  // at +-4.096 V. The core's 6 N default could never trip here (a saturated reading is 4.096 N;
  // found on the simulated board).
  cfg.force_limit_n = 4.0f;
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
  void write(const uint8_t* data, size_t len) override {
    ANTRUM_PROBE(kProbeWriteBegin);
    Serial.write(data, len);
    ANTRUM_PROBE(kProbeWriteEnd);
  }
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
    ANTRUM_PROBE(kProbeSweepBegin);
    const int failed = sweep(out);
    ANTRUM_PROBE(kProbeSweepEnd);
    return failed;
  }

 private:
  static int sweep(antrum::SensorSample* out) {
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

// The 16-bit timers' compare outputs of valve_pins.h in fast PWM, TOP = ICRn (mode 14), clk/8.
// A duty of d steps out of kValvePwmSteps is OCRnx = d - 1 with the output connected
// (non-inverting, COMnx1); zero disconnects it, so the pin is its PORT bit, low: fast PWM
// at OCRnx = 0 would still pulse once a period.
struct PwmOut {
  volatile uint16_t* ocr;
  volatile uint8_t* tccra;
  uint8_t com;

  void write(uint16_t steps) const {
    if (ocr == nullptr) return;  // not a valve pin of valve_pins.h
    if (steps == 0) {
      *tccra &= static_cast<uint8_t>(~com);
      return;
    }
    *ocr = steps - 1;
    *tccra |= com;
  }
};

inline PwmOut pwm_out(uint8_t pin) {
  switch (pin) {
    case 2: return {&OCR3B, &TCCR3A, _BV(COM3B1)};
    case 3: return {&OCR3C, &TCCR3A, _BV(COM3C1)};
    case 5: return {&OCR3A, &TCCR3A, _BV(COM3A1)};
    case 6: return {&OCR4A, &TCCR4A, _BV(COM4A1)};
    case 7: return {&OCR4B, &TCCR4A, _BV(COM4B1)};
    case 8: return {&OCR4C, &TCCR4A, _BV(COM4C1)};
    case 11: return {&OCR1A, &TCCR1A, _BV(COM1A1)};
    case 12: return {&OCR1B, &TCCR1A, _BV(COM1B1)};
    case 44: return {&OCR5C, &TCCR5A, _BV(COM5C1)};
    case 45: return {&OCR5B, &TCCR5A, _BV(COM5B1)};
    default: return {nullptr, nullptr, 0};
  }
}

// Timers 1, 3, 4 and 5 for the valves, every output disconnected (init() set them up for
// analogWrite's 8-bit PWM; nothing else in the sketch uses them).
inline void start_valve_pwm() {
  TCCR1A = _BV(WGM11);
  TCCR3A = _BV(WGM31);
  TCCR4A = _BV(WGM41);
  TCCR5A = _BV(WGM51);
  ICR1 = ICR3 = ICR4 = ICR5 = kValvePwmSteps - 1;
  TCCR1B = _BV(WGM13) | _BV(WGM12) | _BV(CS11);
  TCCR3B = _BV(WGM33) | _BV(WGM32) | _BV(CS31);
  TCCR4B = _BV(WGM43) | _BV(WGM42) | _BV(CS41);
  TCCR5B = _BV(WGM53) | _BV(WGM52) | _BV(CS51);
}

// Proportional valve duty from the set-point; the duty-to-pressure map is part of the lab
// calibration (command_pa_per_count): inflate duty = p / pressure_max, vacuum duty = p /
// pressure_min (valve_steps, valve_pins.h). Zero opens the exhaust.
class PwmValves final : public antrum::Valves {
 public:
  explicit PwmValves(const antrum::DeviceConfig& cfg) : cfg_(cfg) {}

  // After start_valve_pwm(): the compare registers of each bellow's valves.
  void begin() {
    for (uint8_t i = 0; i < kBellows; ++i) {
      inflate_[i] = pwm_out(kInflatePin[i]);
      vacuum_[i] = pwm_out(kVacuumPin[i]);
    }
  }

  void set_pressure(uint8_t i, int16_t counts) override {
    const float pa = static_cast<float>(counts) * cfg_.command_pa_per_count;
    const ValveSteps s = valve_steps(pa, static_cast<float>(cfg_.pressure_min_pa),
                                     static_cast<float>(cfg_.pressure_max_pa));
    digitalWrite(kExhaustPin[i], counts == 0 ? HIGH : LOW);
    inflate_[i].write(s.inflate);
    vacuum_[i].write(s.vacuum);
  }

  void vent_all() override {
    for (uint8_t i = 0; i < kBellows; ++i) {
      inflate_[i].write(0);
      vacuum_[i].write(0);
      digitalWrite(kExhaustPin[i], HIGH);
    }
  }

 private:
  const antrum::DeviceConfig& cfg_;
  PwmOut inflate_[kBellows] = {};
  PwmOut vacuum_[kBellows] = {};
};

#ifdef ANTRUM_HIL_PROBES
// Marks when the core has applied a COMMAND: the end of its decoding, for the HIL budget.
class ProbeEvents final : public antrum::EventSink {
 public:
  void on_event(const char* name, uint8_t, int32_t) override {
    if (strcmp(name, "command") == 0) ANTRUM_PROBE(kProbeCommandDone);
  }
};
ProbeEvents probe_events;
#define ANTRUM_EVENTS (&probe_events)
#else
#define ANTRUM_EVENTS nullptr
#endif

// The board's single instances (this header is included by antrum.ino only).
const antrum::DeviceConfig kConfig = make_config();
BoardClock board_clock;
UsbSerial usb_serial;
MuxSensors sensors;
PwmValves valves(kConfig);
antrum::Device device(kConfig, board_clock, usb_serial, sensors, valves, ANTRUM_EVENTS);

}  // namespace board

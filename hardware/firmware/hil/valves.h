// The valve outputs as the board's driver stage sees them, read from the AVR's registers: for
// each pin its data direction and port bit, or, when its timer's compare output drives it
// (COMnx bits), the PWM duty from the waveform mode, TOP and OCRnx. An input pin (after a
// reset, before setup()) drives nothing: the driver's gate pull-down keeps that valve shut.
//
// Pins: antrum/valve_pins.h, the sketch's own definition (Arduino Mega numbering).
#pragma once
#include <stdint.h>

#include "events.h"

struct avr_t;

namespace hil {

constexpr int kBellows = 5;

struct PinDrive {
  double duty = 0.0;         // fraction of time high, 0..1
  int ocr = -1;              // compare value when a timer drives the pin, else -1
  int top = -1;              // the timer's TOP in that mode
  const char* how = "input";  // input, port, fast (PWM), phase (correct PWM), compare
};

class ValvePins {
 public:
  ValvePins(avr_t* avr, const Events& events, bool log_pins);

  void sample();  // reads every valve pin now; logs what changed
  double inflate(int i) const { return inflate_[i].duty; }
  double vacuum(int i) const { return vacuum_[i].duty; }
  bool exhaust_open(int i) const { return exhaust_[i].duty > 0.5; }
  bool vented() const;  // every inflate and vacuum valve shut, every exhaust open

  // The chamber set-point the regulators see (Pa), by the board's duty map (PwmValves):
  // inflate duty x pressure_max + vacuum duty x pressure_min, atmosphere (0) with the exhaust
  // open, and the chamber's own pressure (no flow) with every valve shut.
  double command_pa(int i, double pressure_min_pa, double pressure_max_pa, double chamber_pa) const;

 private:
  PinDrive read_pin(int arduino_pin) const;
  void log_change(const char* valve, int bellow, int pin, const PinDrive& now, PinDrive* last);

  avr_t* avr_;
  const Events& events_;
  bool log_pins_;
  bool first_ = true;
  bool vented_ = false;
  bool conflict_ = false;
  PinDrive inflate_[kBellows], vacuum_[kBellows], exhaust_[kBellows];
};

}  // namespace hil

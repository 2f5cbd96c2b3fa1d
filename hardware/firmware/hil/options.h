// Command-line options of the hardware-in-the-loop harness (antrum-hil --help).
#pragma once
#include <stdint.h>

#include <string>

#include "i2c_bus.h"

namespace hil {

struct Options {
  std::string elf;                   // the firmware: build/avr/antrum.elf of make firmware-avr
  double f_cpu_hz = 16e6;            // the Mega 2560's crystal
  double plant_rate_hz = 4000.0;     // plant steps (and valve/sensor sampling) per second
  int n_contacts = 0;                // 0: none, 1: same for every bellow, 5: one each
  double contact_at_mm[kChannels] = {};
  double contact_stiffness_n_per_m = -1.0;
  double host_baud = 0.0;            // 0: the baud rate the host set on the pty
  bool log_pins = false;             // one event per valve pin change
  SensorFault faults[I2cBus::kMaxFaults];
  int n_faults = 0;
  double hang_after_s = -1.0;        // CPU stuck (cli; rjmp .) this long after the first HELLO
  double budget_after_s = -1.0;      // cycle budget counted from this long after the first HELLO
  uint32_t seed = 1;                 // character phases on the line
};

// Parses argv into opts; on error prints why (and the usage) to stderr and returns false.
bool parse_options(int argc, char** argv, Options* opts);
void print_usage();

}  // namespace hil

// Command-line options of the pty emulator.
#pragma once
#include <stdint.h>

#include "plant.h"

namespace emu {

struct Options {
  double stream_hz = 200.0;
  double baud = 115200.0;
  bool baud_limit = true;
  int protocol_version = antrum::kProtocolVersion;
  int watchdog_ms = 250;
  bool has_pressure = true;
  double force_limit_n = 6.0;
  double plant_rate_hz = 4000.0;
  // The board's sensing and actuation (off by default): the valves' PWM steps of PwmValves
  // (--board-valves: antrum/valve_pins.h's kValvePwmSteps; 0 applies the set-point as sent),
  // and the displacement held between readings of the proximity sensor (0: read at each
  // sample), as the VCNL4040 makes a new PS_DATA every 5 ms at the sketch's PS_CONF.
  int valve_pwm_steps = 0;
  double prox_period_ms = 0.0;
  // Contact spring (off unless --contact-at-mm is given).
  int n_contacts = 0;  // 0: none, 1: same for every bellow, n: one per bellow
  double contact_at_mm[antrum::kMaxBellows] = {};
  double contact_stiffness_n_per_m = -1.0;
  // Sensor and line faults.
  double force_bias_n = 0.0;
  int force_bias_bellow = -1;  // -1: every bellow
  double garbage_rate = 0.0;   // per frame: junk bytes before it
  double bitflip_rate = 0.0;   // per frame: one bit flipped
  double truncate_rate = 0.0;  // per frame: cut short, delimiter kept
  double outage_after_s = -1.0;  // link dead for outage_for_s, counted from the first HELLO
  double outage_for_s = 0.0;
  uint32_t seed = 1;
  bool log_commands = false;
  bool self_test = false;
};

// Parses argv into opts; on error prints why (and the usage) to stderr and returns false.
bool parse_options(int argc, char** argv, Options* opts);

void print_usage();

}  // namespace emu

#include "options.h"

#include <stdio.h>
#include <string.h>

#include "hostrun/args.h"
#include "valve_pins.h"

namespace emu {

namespace {

using hostrun::in_range;

// Applies one flag without a value; returns false if `name` is not one.
bool apply_flag(Options* o, const char* name) {
  if (strcmp(name, "--no-baud-limit") == 0) o->baud_limit = false;
  else if (strcmp(name, "--no-pressure-sensor") == 0) o->has_pressure = false;
  else if (strcmp(name, "--board-valves") == 0) o->valve_pwm_steps = board::kValvePwmSteps;
  else if (strcmp(name, "--log-commands") == 0) o->log_commands = true;
  else if (strcmp(name, "--self-test") == 0) o->self_test = true;
  else return false;
  return true;
}

// Applies one "--name value" pair; returns false if the value is invalid.
bool apply(Options* o, const char* name, const char* value) {
  double v = 0.0;
  if (strcmp(name, "--contact-at-mm") == 0) {
    return hostrun::parse_list(value, o->contact_at_mm, antrum::kMaxBellows, &o->n_contacts);
  }
  if (!hostrun::parse_double(value, &v)) return false;
  if (strcmp(name, "--stream-hz") == 0) o->stream_hz = v;
  else if (strcmp(name, "--baud") == 0) o->baud = v;
  else if (strcmp(name, "--protocol-version") == 0) o->protocol_version = static_cast<int>(v);
  else if (strcmp(name, "--watchdog-ms") == 0) o->watchdog_ms = static_cast<int>(v);
  else if (strcmp(name, "--force-limit-n") == 0) o->force_limit_n = v;
  else if (strcmp(name, "--plant-rate-hz") == 0) o->plant_rate_hz = v;
  else if (strcmp(name, "--prox-period-ms") == 0) o->prox_period_ms = v;
  else if (strcmp(name, "--contact-stiffness-n-per-m") == 0) o->contact_stiffness_n_per_m = v;
  else if (strcmp(name, "--force-bias-n") == 0) o->force_bias_n = v;
  else if (strcmp(name, "--force-bias-bellow") == 0) o->force_bias_bellow = static_cast<int>(v);
  else if (strcmp(name, "--garbage-rate") == 0) o->garbage_rate = v;
  else if (strcmp(name, "--bitflip-rate") == 0) o->bitflip_rate = v;
  else if (strcmp(name, "--truncate-rate") == 0) o->truncate_rate = v;
  else if (strcmp(name, "--outage-after-s") == 0) o->outage_after_s = v;
  else if (strcmp(name, "--outage-for-s") == 0) o->outage_for_s = v;
  else if (strcmp(name, "--seed") == 0) o->seed = static_cast<uint32_t>(v);
  else return false;
  return true;
}

const char* validate(const Options& o) {
  if (!in_range(o.stream_hz, 1.0, 5000.0)) return "--stream-hz must be in 1..5000";
  if (!in_range(o.baud, 300.0, 1e7)) return "--baud must be in 300..1e7";
  if (!in_range(o.protocol_version, 0, 255)) return "--protocol-version must be in 0..255";
  if (!in_range(o.watchdog_ms, 1, 60000)) return "--watchdog-ms must be in 1..60000";
  if (!in_range(o.plant_rate_hz, 1000.0, 1e6)) return "--plant-rate-hz must be >= 1000";
  if (!in_range(o.prox_period_ms, 0.0, 1000.0)) return "--prox-period-ms must be in 0..1000";
  if (o.n_contacts > 1 && o.n_contacts != 5) return "--contact-at-mm takes 1 or 5 values";
  if (o.n_contacts > 0 && o.contact_stiffness_n_per_m < 0.0) {
    return "--contact-at-mm needs --contact-stiffness-n-per-m K (K >= 0)";
  }
  if (!in_range(o.force_bias_bellow, -1, 4)) return "--force-bias-bellow must be -1..4";
  if (!in_range(o.garbage_rate, 0, 1) || !in_range(o.bitflip_rate, 0, 1) ||
      !in_range(o.truncate_rate, 0, 1)) {
    return "fault rates must be in 0..1";
  }
  return nullptr;
}

}  // namespace

void print_usage() {
  fprintf(stderr,
          "usage: antrum-emulator [options]\n"
          "  prints the pty slave path on its first stdout line, then speaks the Antrum\n"
          "  protocol on it with a real-time bellow plant behind (docs/model.md section 2).\n"
          "  --stream-hz HZ (200)  --baud B (115200)  --no-baud-limit  --protocol-version N (1)\n"
          "  --watchdog-ms MS (250)  --no-pressure-sensor  --force-limit-n N (6.0)\n"
          "  --plant-rate-hz HZ (4000)  --contact-at-mm X[,X,X,X,X]\n"
          "  --board-valves (the board's PWM steps)  --prox-period-ms MS (0: every sample)\n"
          "  --contact-stiffness-n-per-m K  --force-bias-n N  --force-bias-bellow I (-1: all)\n"
          "  --garbage-rate P  --bitflip-rate P  --truncate-rate P  --seed S\n"
          "  --outage-after-s T --outage-for-s D  --log-commands  --self-test  --help\n");
}

bool parse_options(int argc, char** argv, Options* opts) {
  return hostrun::parse_command_line(
      argc, argv,
      {"antrum-emulator", print_usage, [opts](const char* a) { return apply_flag(opts, a); },
       [opts](const char* name, const char* value) { return apply(opts, name, value); },
       [opts] { return validate(*opts); }});
}

}  // namespace emu

#include "options.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "valve_pins.h"

namespace emu {

namespace {

bool parse_double(const char* s, double* out) {
  char* end = nullptr;
  *out = strtod(s, &end);
  return end != s && *end == '\0';
}

bool parse_list(const char* s, double* out, int max_n, int* n) {
  *n = 0;
  const char* p = s;
  while (*p != '\0') {
    if (*n >= max_n) return false;
    char* end = nullptr;
    out[*n] = strtod(p, &end);
    if (end == p) return false;
    ++*n;
    if (*end == ',') ++end;
    else if (*end != '\0') return false;
    p = end;
  }
  return *n > 0;
}

bool in_range(double v, double lo, double hi) { return v >= lo && v <= hi; }

// Applies one "--name value" pair; returns false if the value is invalid.
bool apply(Options* o, const char* name, const char* value) {
  double v = 0.0;
  if (strcmp(name, "--contact-at-mm") == 0) {
    return parse_list(value, o->contact_at_mm, antrum::kMaxBellows, &o->n_contacts);
  }
  if (!parse_double(value, &v)) return false;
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
  for (int i = 1; i < argc; ++i) {
    const char* a = argv[i];
    if (strcmp(a, "--no-baud-limit") == 0) opts->baud_limit = false;
    else if (strcmp(a, "--no-pressure-sensor") == 0) opts->has_pressure = false;
    else if (strcmp(a, "--board-valves") == 0) opts->valve_pwm_steps = board::kValvePwmSteps;
    else if (strcmp(a, "--log-commands") == 0) opts->log_commands = true;
    else if (strcmp(a, "--self-test") == 0) opts->self_test = true;
    else if (strcmp(a, "--help") == 0 || strcmp(a, "-h") == 0) {
      print_usage();
      exit(0);
    } else if (i + 1 < argc && apply(opts, a, argv[i + 1])) {
      ++i;
    } else {
      fprintf(stderr, "antrum-emulator: bad option or value: %s\n", a);
      print_usage();
      return false;
    }
  }
  const char* why = validate(*opts);
  if (why != nullptr) {
    fprintf(stderr, "antrum-emulator: %s\n", why);
    return false;
  }
  return true;
}

}  // namespace emu

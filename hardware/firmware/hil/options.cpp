#include "options.h"

#include <stdio.h>
#include <string.h>

#include "hostrun/args.h"

namespace hil {

namespace {

// PART:CHANNEL:KIND[:AFTER_S[:FOR_S]], e.g. force:2:nack:0.5 or prox:3:sda-low:0.5:0.4
bool parse_fault(const char* spec, SensorFault* f) {
  char part[16], kind[16];
  double after = 0.0, dur = -1.0;
  int ch = 0;
  const int n = sscanf(spec, "%15[a-z]:%d:%15[a-z-]:%lf:%lf", part, &ch, kind, &after, &dur);
  if (n < 3) return false;
  if (strcmp(part, "mux") == 0) f->part = Part::kMux;
  else if (strcmp(part, "prox") == 0) f->part = Part::kProx;
  else if (strcmp(part, "force") == 0) f->part = Part::kForce;
  else return false;
  if (strcmp(kind, "nack") == 0) f->kind = FaultKind::kNack;
  else if (strcmp(kind, "sda-low") == 0) f->kind = FaultKind::kSdaLow;
  else return false;
  f->channel = ch;
  f->after_s = after;
  f->for_s = n >= 5 ? dur : -1.0;
  return ch >= 0 && ch < kChannels && after >= 0.0;
}

bool apply_flag(Options* o, const char* name) {
  if (strcmp(name, "--log-pins") != 0) return false;
  o->log_pins = true;
  return true;
}

bool apply(Options* o, const char* name, const char* value) {
  double v = 0.0;
  if (strcmp(name, "--elf") == 0) {
    o->elf = value;
    return true;
  }
  if (strcmp(name, "--contact-at-mm") == 0) {
    return hostrun::parse_list(value, o->contact_at_mm, kChannels, &o->n_contacts);
  }
  if (strcmp(name, "--sensor-fault") == 0) {
    return o->n_faults < I2cBus::kMaxFaults && parse_fault(value, &o->faults[o->n_faults++]);
  }
  if (!hostrun::parse_double(value, &v)) return false;
  if (strcmp(name, "--f-cpu-hz") == 0) o->f_cpu_hz = v;
  else if (strcmp(name, "--plant-rate-hz") == 0) o->plant_rate_hz = v;
  else if (strcmp(name, "--contact-stiffness-n-per-m") == 0) o->contact_stiffness_n_per_m = v;
  else if (strcmp(name, "--host-baud") == 0) o->host_baud = v;
  else if (strcmp(name, "--hang-after-s") == 0) o->hang_after_s = v;
  else if (strcmp(name, "--budget-after-s") == 0) o->budget_after_s = v;
  else if (strcmp(name, "--seed") == 0) o->seed = static_cast<uint32_t>(v);
  else return false;
  return true;
}

const char* validate(const Options& o) {
  if (o.elf.empty()) return "--elf PATH is required (build/avr/antrum.elf of make firmware-avr)";
  if (o.f_cpu_hz < 1e6 || o.f_cpu_hz > 32e6) return "--f-cpu-hz must be in 1e6..32e6";
  if (o.plant_rate_hz < 1000.0 || o.plant_rate_hz > 1e5) return "--plant-rate-hz: 1000..1e5";
  if (o.n_contacts > 1 && o.n_contacts != kChannels) return "--contact-at-mm takes 1 or 5 values";
  if (o.n_contacts > 0 && o.contact_stiffness_n_per_m < 0.0) {
    return "--contact-at-mm needs --contact-stiffness-n-per-m K (K >= 0)";
  }
  if (o.host_baud < 0.0) return "--host-baud must be > 0";
  return nullptr;
}

}  // namespace

void print_usage() {
  fprintf(stderr,
          "usage: antrum-hil --elf build/avr/antrum.elf [options]\n"
          "  runs the Mega 2560 firmware on simavr at 16 MHz behind a pseudo-terminal (its\n"
          "  path is the first stdout line) with the board's I2C sensors, valve pins and the\n"
          "  bellow plant, in simulated time kept in step with wall time. Events on stderr.\n"
          "  --f-cpu-hz F (16e6)  --plant-rate-hz HZ (4000)  --host-baud B (the pty's)\n"
          "  --contact-at-mm X[,X,X,X,X] --contact-stiffness-n-per-m K  --log-pins  --seed S\n"
          "  --sensor-fault PART:CH:KIND[:AFTER_S[:FOR_S]]  (PART mux|prox|force, KIND\n"
          "      nack|sda-low, times from the first HELLO; repeatable)\n"
          "  --hang-after-s T  (the CPU hangs with interrupts off T s after the first HELLO)\n"
          "  --budget-after-s T  (debug build's cycle budget: from T s after the first HELLO)\n");
}

bool parse_options(int argc, char** argv, Options* opts) {
  return hostrun::parse_command_line(
      argc, argv,
      {"antrum-hil", print_usage, [opts](const char* a) { return apply_flag(opts, a); },
       [opts](const char* name, const char* value) { return apply(opts, name, value); },
       [opts] { return validate(*opts); }});
}

}  // namespace hil

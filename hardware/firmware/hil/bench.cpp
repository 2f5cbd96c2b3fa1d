#include "bench.h"

namespace hil {

namespace {

// board.h: kForceConfig selects the ADS1115's +-4.096 V range; the lab calibrates counts there.
constexpr double kCalibrationLsbV = 4.096 / 32768.0;

}  // namespace

emu::PlantParams plant_params(const Options& opts) {
  emu::PlantParams p;
  p.contact_stiffness_n_per_m = opts.contact_stiffness_n_per_m;
  for (int i = 0; i < kBellows && opts.n_contacts > 0; ++i) {
    p.has_contact[i] = true;
    p.contact_at_m[i] = 1e-3 * opts.contact_at_mm[opts.n_contacts == 1 ? 0 : i];
  }
  return p;
}

Bench::Bench(const Options& opts, const BoardCalibration& cal, ValvePins* valves, I2cBus* bus)
    : cal_(cal), valves_(valves), bus_(bus), plant_(plant_params(opts), kBellows) {}

void Bench::step(double t_s, double dt_s) {
  valves_->sample();
  for (int i = 0; i < kBellows; ++i) {
    // Before the first HELLO the duty map is unknown; the firmware is vented then anyway.
    const double u = cal_.known ? valves_->command_pa(i, cal_.pressure_min_pa, cal_.pressure_max_pa,
                                                      plant_.pressure_pa(i))
                                : 0.0;
    plant_.set_command(i, u);
  }
  plant_.step(dt_s);
  for (int i = 0; i < kBellows; ++i) {
    double counts = 0.0, volts = 0.0;
    if (cal_.known && i < cal_.n_bellows) {
      counts = plant_.disp_m(i) / cal_.disp_m_per_count[i] + cal_.disp_offset[i];
      const double force_counts = plant_.contact_force_n(i) / cal_.force_n_per_count[i];
      volts = (force_counts + cal_.force_offset[i]) * kCalibrationLsbV;
    }
    bus_->prox(i).sense(t_s, counts);
    bus_->force(i).sense(t_s, volts);
  }
  bus_->update(t_s);
}

void Bench::coast(double dropped_s, double h_s) {
  for (double done_s = 0.0; done_s + 0.5 * h_s < dropped_s; done_s += h_s) plant_.step(h_s);
}

}  // namespace hil

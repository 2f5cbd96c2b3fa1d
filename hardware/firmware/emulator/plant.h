// The bellow plant of docs/model.md section 2, one independent bellow per channel:
//   m x'' + c x' + (k0 + k2 x^2) x = A_b p - F,   p' = (u - p) / tau_p
// plus an optional linear contact spring F = K max(0, x - x_c) and hard travel stops.
#pragma once
#include "protocol.h"

namespace emu {

struct PlantParams {
  double mass_kg = 0.005;
  double k0_n_per_m = 60.0;
  double k2_n_per_m3 = 5.0e4;
  double damping_n_s_per_m = 0.77;
  double area_m2 = 3.318e-5;
  double tau_p_s = 0.20;
  double pressure_min_pa = -80e3;
  double pressure_max_pa = 150e3;
  double disp_min_m = -2e-3;
  double disp_max_m = 31.2e-3;
  bool has_contact[antrum::kMaxBellows] = {};
  double contact_at_m[antrum::kMaxBellows] = {};
  double contact_stiffness_n_per_m = 0.0;
};

class Plant {
 public:
  Plant(const PlantParams& params, int n_bellows);

  void set_command(int bellow, double u_pa);  // clamped to the regulator's range
  void vent_all();                            // u = 0 (atmosphere) on every bellow
  void step(double dt_s);                     // one classical RK4 step of every bellow

  double disp_m(int i) const { return x_[i]; }
  double velocity_m_per_s(int i) const { return v_[i]; }
  double pressure_pa(int i) const { return p_[i]; }
  double command_pa(int i) const { return u_[i]; }
  double contact_force_n(int i) const { return contact_force(i, x_[i]); }

 private:
  double contact_force(int i, double x) const;
  void derivative(int i, double x, double v, double p, double* dx, double* dv, double* dp) const;

  PlantParams prm_;
  int n_;
  double x_[antrum::kMaxBellows] = {};
  double v_[antrum::kMaxBellows] = {};
  double p_[antrum::kMaxBellows] = {};
  double u_[antrum::kMaxBellows] = {};
};

}  // namespace emu

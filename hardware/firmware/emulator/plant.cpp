#include "plant.h"

namespace emu {

Plant::Plant(const PlantParams& params, int n_bellows) : prm_(params), n_(n_bellows) {}

void Plant::set_command(int bellow, double u_pa) {
  if (bellow < 0 || bellow >= n_) return;
  if (u_pa < prm_.pressure_min_pa) u_pa = prm_.pressure_min_pa;
  if (u_pa > prm_.pressure_max_pa) u_pa = prm_.pressure_max_pa;
  u_[bellow] = u_pa;
}

void Plant::vent_all() {
  for (int i = 0; i < n_; ++i) u_[i] = 0.0;
}

double Plant::contact_force(int i, double x) const {
  if (!prm_.has_contact[i]) return 0.0;
  const double compression_m = x - prm_.contact_at_m[i];
  return compression_m > 0.0 ? prm_.contact_stiffness_n_per_m * compression_m : 0.0;
}

void Plant::derivative(int i, double x, double v, double p, double* dx, double* dv,
                       double* dp) const {
  const double spring_n = (prm_.k0_n_per_m + prm_.k2_n_per_m3 * x * x) * x;
  const double net_n =
      prm_.area_m2 * p - contact_force(i, x) - prm_.damping_n_s_per_m * v - spring_n;
  *dx = v;
  *dv = net_n / prm_.mass_kg;
  *dp = (u_[i] - p) / prm_.tau_p_s;
}

void Plant::step(double dt_s) {
  const double h = dt_s;
  for (int i = 0; i < n_; ++i) {
    const double x = x_[i], v = v_[i], p = p_[i];
    double k1x, k1v, k1p, k2x, k2v, k2p, k3x, k3v, k3p, k4x, k4v, k4p;
    derivative(i, x, v, p, &k1x, &k1v, &k1p);
    derivative(i, x + 0.5 * h * k1x, v + 0.5 * h * k1v, p + 0.5 * h * k1p, &k2x, &k2v, &k2p);
    derivative(i, x + 0.5 * h * k2x, v + 0.5 * h * k2v, p + 0.5 * h * k2p, &k3x, &k3v, &k3p);
    derivative(i, x + h * k3x, v + h * k3v, p + h * k3p, &k4x, &k4v, &k4p);
    x_[i] = x + h / 6.0 * (k1x + 2.0 * k2x + 2.0 * k3x + k4x);
    v_[i] = v + h / 6.0 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v);
    p_[i] = p + h / 6.0 * (k1p + 2.0 * k2p + 2.0 * k3p + k4p);
    // Hard travel stops: the tip stops dead against them (no bounce).
    if (x_[i] > prm_.disp_max_m) {
      x_[i] = prm_.disp_max_m;
      if (v_[i] > 0.0) v_[i] = 0.0;
    } else if (x_[i] < prm_.disp_min_m) {
      x_[i] = prm_.disp_min_m;
      if (v_[i] < 0.0) v_[i] = 0.0;
    }
  }
}

}  // namespace emu

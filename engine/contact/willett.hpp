#pragma once
// Capillary bridge: Willett et al., Langmuir 16, 9396 (2000), as in MercuryDPM's
// LiquidBridgeWilletInteraction (PHYSICS.md §2).
//
//   R_eff = 2R* (R for equal spheres, 2R against a wall),  F_max = 2 pi R_eff gamma cos(theta)
//   in contact (xi >= 0):      pull F_max
//   across a gap s = -xi:      willett2000:    F_max / (1 + 1.05 S + 2.5 S^2),        S = s sqrt(R_eff/V_b)
//                              paper_printed:  F_max / sqrt(1 + 1.05 S + 2.5 S^2),   S = s sqrt(2 R_eff/V_b)
//                              (2 R_eff = d_p for equal spheres, as the paper prints it)
//   rupture at s > s_c = (1 + theta/2) V_b^{1/3}  (theta in radians).
// The pull is attractive, acts along n and adds to F_n; it does not enter the Coulomb cap.
// History: one flag per pair, set at contact and cleared at rupture (hysteresis: a pair that
// approaches without touching feels nothing).
#include <cmath>
#include <numbers>

namespace wetdem {

enum class CapillaryForm { willett2000, paper_printed };

struct WillettBridge {
  struct Params {
    double f_max;    // 2 pi R_eff gamma cos(theta), per contact
    double s_scale;  // S = s * s_scale
    CapillaryForm form;
  };

  // F_max from gamma cos(theta) (PairParams::gamma_cos_theta), as the contact laws use it, and from
  // gamma and theta (the local Bond number of a run).
  static double f_max(double r_eff, double gamma_cos_theta) {
    return 2.0 * std::numbers::pi * r_eff * gamma_cos_theta;
  }
  static double f_max(double r_eff, double gamma, double theta) {
    return 2.0 * std::numbers::pi * r_eff * gamma * std::cos(theta);
  }
  static double rupture_distance(double theta, double v_b) { return (1.0 + 0.5 * theta) * std::cbrt(v_b); }
  static double s_scale(CapillaryForm form, double r_eff, double v_b) {
    return form == CapillaryForm::willett2000 ? std::sqrt(r_eff / v_b) : std::sqrt(2.0 * r_eff / v_b);
  }

  // Pull magnitude across a gap s >= 0 (the caller checks s <= s_c).
  static double pull_at_gap(const Params& p, double s) {
    const double S = s * p.s_scale;
    const double q = 1.0 + 1.05 * S + 2.5 * S * S;
    return p.form == CapillaryForm::willett2000 ? p.f_max / q : p.f_max / std::sqrt(q);
  }
};

}  // namespace wetdem

#pragma once
// Materials and the constants of a material pair, mixed once per pair outside the force loop.
//
// Moduli (PHYSICS.md §2): a material gives E* of a pair of itself (effective_modulus) or Young's
// modulus E, and always nu. E = 2(1-nu^2) E*, G = E/(2(1+nu)).
//   1/E* = (1-nu_1^2)/E_1 + (1-nu_2^2)/E_2,   1/G* = (2-nu_1)/G_1 + (2-nu_2)/G_2
// (equal materials: G* = G/(2(2-nu)); a rigid wall drops its term: E* = E/(1-nu^2), G* = G/(2-nu)).
// Friction, rolling friction, damping and the capillary constants of two different materials are
// harmonic means unless a [[pair]] table names them; the contact angle is the arithmetic mean.
#include <optional>
#include <string>
#include <vector>

#include "engine/contact/willett.hpp"

namespace wetdem {

struct Material {
  std::string name;
  double density = 0;          // kg/m^3
  double youngs_modulus = 0;   // E [Pa] (derived from E* when effective_modulus is given)
  double poisson_ratio = 0;    // nu
  double damping_an = 0;       // A_n [s] (solved from restitution when that is given)
  double friction = 0;         // mu_s
  double rolling_friction = 0; // mu_r
  double surface_tension = 0;  // gamma [N/m]; 0: no bridges
  double contact_angle = 0;    // theta [rad]
  double bridge_volume = 0;    // V_b [m^3]
  CapillaryForm capillary_form = CapillaryForm::willett2000;

  double shear_modulus() const { return youngs_modulus / (2.0 * (1.0 + poisson_ratio)); }
  // E* of a pair of this material: E / (2 (1 - nu^2)).
  double effective_modulus() const {
    return youngs_modulus / (2.0 * (1.0 - poisson_ratio * poisson_ratio));
  }
};

// Values a [[pair]] table sets for two named materials; unset ones are mixed.
struct PairOverride {
  int a = -1, b = -1;  // material indices
  std::optional<double> friction, rolling_friction, damping_an, surface_tension, contact_angle,
      bridge_volume;
  std::optional<CapillaryForm> capillary_form;
};

// Constants of one material pair (or particle material against one wall).
struct PairParams {
  double e_star = 0;           // E*
  double g_star = 0;           // G*
  double a_n = 0;              // A_n [s]
  double a_t = 0;              // A_t = 2 A_n E*
  double mu_s = 0;             // sliding friction
  double mu_r = 0;             // rolling friction
  double gamma_cos_theta = 0;  // gamma cos(theta); F_max = 2 pi R_eff gamma cos(theta)
  double bridge_volume = 0;    // V_b
  double s_c = 0;              // rupture distance (1 + theta/2) V_b^{1/3}; 0 without bridges
  CapillaryForm capillary_form = CapillaryForm::willett2000;

  // Without a branch, so that a batch of contacts selects on it in SIMD lanes.
  bool bridges() const { return (gamma_cos_theta > 0) & (bridge_volume > 0); }
};

double harmonic_mean(double a, double b);

// Two particle materials (or a particle against a wall of material b).
PairParams mix(const Material& a, const Material& b, const PairOverride* override_ = nullptr);
// A particle against an infinitely stiff wall: moduli of the particle alone, its other constants.
PairParams mix_rigid_wall(const Material& particle);

// The table of all material pairs, symmetric, indexed a * n + b.
struct PairTable {
  int n = 0;
  std::vector<PairParams> params;
  const PairParams& operator()(int a, int b) const { return params[a * n + b]; }
  double max_rupture_distance() const;
  bool any_bridges() const;
  bool any_rolling() const;
};
PairTable build_pair_table(const std::vector<Material>& materials,
                           const std::vector<PairOverride>& overrides);

}  // namespace wetdem

#pragma once
// How the contact laws combine (MercuryDPM's Interaction<Normal, Friction, Adhesive>, LAMMPS'
// GranularModel): a touching contact runs the normal, tangential, rolling and in-contact
// capillary laws (hertz.hpp, mindlin.hpp, rolling.hpp, willett.hpp); a pair apart feels only a
// bridge formed earlier, across the gap, until it ruptures (LIGGGHTS' surfacesIntersect and
// surfacesClose). Pairs and walls alike: against a wall R* = R_i, the rolling lever 2R* = 2R and
// R_eff = 2R* = 2R.
#include <cmath>
#include <cstdint>
#include <variant>

#include "engine/contact/hertz.hpp"
#include "engine/contact/mindlin.hpp"
#include "engine/contact/rolling.hpp"
#include "engine/contact/willett.hpp"
#include "engine/material.hpp"
#include "engine/vec3.hpp"

namespace wetdem {

// History of one pair (or particle–wall) contact, parallel to the neighbour-list slots.
struct ContactHistory {
  Vec3 ft;                  // elastic tangential force F_t^el (MindlinTangential)
  Vec3 xr;                  // rolling spring xi_r (RollingFriction)
  std::uint8_t bridge = 0;  // liquid bridge present (WillettBridge)
  std::uint8_t touching = 0;
};

// Which optional laws a force loop carries; one instantiation per combination that a scene
// can need. A scene without bridges runs a loop with no capillary code, one without rolling
// friction a loop with no rolling code.
template <bool Rolling, bool Capillary>
struct ContactModel {
  static constexpr bool rolling = Rolling;
  static constexpr bool capillary = Capillary;
};
using AnyContactModel = std::variant<ContactModel<false, false>, ContactModel<true, false>,
                                     ContactModel<false, true>, ContactModel<true, true>>;

// What a touching contact does to particle i (its partner gets the opposite force):
// the force, n x F_t (the tangential torque on i is -R_i n x F_t, on j -R_j n x F_t) and the
// rolling torque 2R* n x F_r (on j the opposite).
struct Contact {
  Vec3 f, n_x_ft, rolling_torque;
};

// The laws of a touching pair or particle–wall contact: normal, tangential, rolling, and the
// bridge pull F_max (formed at contact). v_rel: velocity of i relative to its partner at the
// contact point; w_rel: w_i - w_j (w_i against a wall). R* = R_i against a wall.
template <class Model>
inline Contact touching(const PairParams& pp, ContactHistory& h, const Vec3& nv, const Vec3& v_rel,
                        const Vec3& w_rel, double xi, double r_star, double dt) {
  const double vn = dot(v_rel, nv);
  const Vec3 v_t = v_rel - vn * nv;
  const double sqrt_rxi = std::sqrt(r_star * xi);
  const double fn = HertzNormal::evaluate_at_radius(pp.e_star, pp.a_n, sqrt_rxi, xi, -vn);
  MindlinTangential::History th{h.ft};
  const Vec3 ft =
      MindlinTangential::evaluate({pp.g_star, pp.a_t, pp.mu_s}, th, nv, v_t, sqrt_rxi, fn, dt);
  h.ft = th.f_el;
  h.touching = 1;
  double fn_total = fn;
  if constexpr (Model::capillary) {
    if (pp.bridges()) {
      h.bridge = 1;
      fn_total -= WillettBridge::f_max(2.0 * r_star, pp.gamma_cos_theta);
    }
  }
  Contact c{fn_total * nv + ft, cross(nv, ft), Vec3{}};
  if constexpr (Model::rolling) {
    if (pp.mu_r > 0) {
      const Vec3 v_r = RollingFriction::rolling_velocity(r_star, nv, w_rel);
      RollingFriction::History rh{h.xr};
      const Vec3 fr = RollingFriction::evaluate(
          {pp.mu_r}, rh, nv, v_r, MindlinTangential::stiffness({pp.g_star, 0, 0}, sqrt_rxi),
          pp.a_t * sqrt_rxi, fn, dt);
      h.xr = rh.xi_r;
      c.rolling_torque = (2.0 * r_star) * cross(nv, fr);
    }
  }
  return c;
}

// A bridge across the gap s > 0 (R_eff = 2R*): its pull on i, or nothing once it has ruptured.
inline Vec3 bridge_across_gap(const PairParams& pp, ContactHistory& h, double s, double r_star,
                              const Vec3& n) {
  if (s > pp.s_c) {
    h.bridge = 0;
    return {};
  }
  const double r_eff = 2.0 * r_star;
  const WillettBridge::Params wp{WillettBridge::f_max(r_eff, pp.gamma_cos_theta),
                                 WillettBridge::s_scale(pp.capillary_form, r_eff, pp.bridge_volume),
                                 pp.capillary_form};
  return (-WillettBridge::pull_at_gap(wp, s)) * n;
}

}  // namespace wetdem

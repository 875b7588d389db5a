#pragma once
// Tangential force: Mindlin no-slip spring with history, Parteli–Pöschel damping, Coulomb cap.
//
// History: the elastic tangential force F_t^el of the contact (reset when the contact opens).
// Each step (PHYSICS.md §2):
//   1. rotate F_t^el into the current tangent plane (remove its n-component, keep its magnitude);
//   2. F_t^el <- F_t^el - k_t v_t dt,  k_t = 8 G* sqrt(R* xi);
//   3. trial F = F_t^el - A_t sqrt(R* xi) v_t,  A_t = 2 A_n E*;
//   4. if |F| > mu_s |F_n^rep|: F <- mu_s |F_n^rep| F/|F| and F_t^el <- F (sliding).
// v_t is the tangential velocity of i relative to j at the contact point; the returned force acts
// on i (and its opposite on j). Sources: Mindlin, J. Appl. Mech. 16 (1949); Parteli & Pöschel,
// Granular Matter 18 (2016); MercuryDPM's SlidingFrictionInteraction.
#include <cmath>

#include "engine/vec3.hpp"

namespace wetdem {

struct MindlinTangential {
  struct Params {
    double g_star;  // effective shear modulus G*
    double a_t;     // tangential dissipative constant A_t = 2 A_n E* [Pa s]
    double mu_s;    // sliding friction coefficient
  };
  struct History {
    Vec3 f_el;
  };

  // Removes the normal component of a history vector and restores its magnitude.
  // Between two steps n turns by a tiny angle, so the removed part p = h.n is tiny and the
  // rescaling 1/sqrt(1 - q), q = p^2/|h|^2, is 1 + q/2 + 3q^2/8 to within 1e-18 for q < 1e-6,
  // which spares a square root in the pair loop; larger turns take the exact form.
  static void rotate_into_plane(Vec3& h, const Vec3& n) {
    const double m2 = norm2(h);
    if (m2 == 0.0) return;
    const double p = dot(h, n);
    h -= p * n;
    const double p2 = p * p;
    if (p2 < 1e-6 * m2) {
      const double q = p2 / m2;
      h *= 1.0 + q * (0.5 + 0.375 * q);
    } else {
      const double m2_new = norm2(h);
      if (m2_new > 0.0) h *= std::sqrt(m2 / m2_new);
    }
  }

  static double stiffness(const Params& p, double sqrt_r_xi) { return 8.0 * p.g_star * sqrt_r_xi; }

  // sqrt_r_xi = sqrt(R* xi); fn_rep = |F_n^rep| (Hertz + damping, without the capillary pull).
  static Vec3 evaluate(const Params& p, History& h, const Vec3& n, const Vec3& v_t,
                       double sqrt_r_xi, double fn_rep, double dt) {
    rotate_into_plane(h.f_el, n);
    h.f_el -= (stiffness(p, sqrt_r_xi) * dt) * v_t;
    Vec3 f = h.f_el - (p.a_t * sqrt_r_xi) * v_t;
    const double cap = p.mu_s * fn_rep;
    const double f2 = norm2(f);
    if (f2 > cap * cap) {
      f *= cap / std::sqrt(f2);
      h.f_el = f;
    }
    return f;
  }
};

}  // namespace wetdem

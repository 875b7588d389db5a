#pragma once
// Rolling friction: spring–dashpot–slider on the rolling displacement (MercuryDPM's
// RollingResistance, Luding 2008).
//
//   v_r = -2R* n x (w_i - w_j)            rolling velocity (lever 2R*: R for equal spheres, 2R
//                                           against a wall)
//   xi_r <- rotate into the tangent plane, then xi_r + v_r dt
//   F_r = -k_r xi_r - eta_r v_r,  k_r = k_t = 8 G* sqrt(R* xi),  eta_r = A_t sqrt(R* xi)
//   |F_r| capped at mu_r |F_n^rep|; at the cap the spring is reset to xi_r = -(F_r + eta_r v_r)/k_r
//   torque on i: 2R* n x F_r, on j: the opposite.
// History: the rolling spring xi_r (reset when the contact opens). PHYSICS.md §2.
#include <cmath>

#include "engine/contact/mindlin.hpp"
#include "engine/vec3.hpp"

namespace wetdem {

struct RollingFriction {
  struct Params {
    double mu_r;  // rolling friction coefficient
  };
  struct History {
    Vec3 xi_r;
  };

  static Vec3 rolling_velocity(double r_star, const Vec3& n, const Vec3& w_rel) {
    return (-2.0 * r_star) * cross(n, w_rel);
  }

  static Vec3 evaluate(const Params& p, History& h, const Vec3& n, const Vec3& v_r, double k_r,
                       double eta_r, double fn_rep, double dt) {
    MindlinTangential::rotate_into_plane(h.xi_r, n);
    h.xi_r += dt * v_r;
    Vec3 f = (-k_r) * h.xi_r - eta_r * v_r;
    const double cap = p.mu_r * fn_rep;
    const double f2 = norm2(f);
    if (f2 > cap * cap) {
      f *= cap / std::sqrt(f2);
      h.xi_r = (-1.0 / k_r) * (f + eta_r * v_r);
    }
    return f;
  }
};

}  // namespace wetdem

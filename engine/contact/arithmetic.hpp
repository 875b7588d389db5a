#pragma once
// The two arithmetics the contact laws are evaluated in. Each law is written once, as a template
// on the arithmetic, and both the scalar path (walls, the reference pair loop, a lane redone)
// and the batched SIMD lanes (batch.hpp) call it, so that they evaluate the same expressions
// (the idea of LAMMPS' granular kernels, gran_sub_mod_normal_kernel.h). What differs is only
// where a result would wait for a square root or a division, and the branch a lane cannot take:
//   ScalarArithmetic  one contact at a time: a / b; a law not in use (mu_r = 0) is skipped; a
//                     spring that turned far takes the exact rotation;
//   LaneArithmetic    a * (1/b) and cap/|F| as cap |F|/|F|^2, so that the division runs beside
//                     the square root; every law is evaluated and its result kept where it
//                     applies; the series rotation only, a lane whose spring turned further is
//                     flagged (redo) for the caller to evaluate again in ScalarArithmetic.
// The two agree to round-off (tests/regression/test_batch_kernel.cpp).
//
// Bit-identity note: GCC contracts a*b + c into an FMA across statements (-ffp-contract=fast,
// its default for C++), and which of two products it fuses depends on the order they are formed.
// a_x_minus_b_y keeps that order as each path had it, so trajectories did not move by an ulp when
// the laws were merged; changing it changes results in the last bit.
#include <cmath>

#include "engine/vec3.hpp"

namespace wetdem {

struct ScalarArithmetic {
  static constexpr bool lanes = false;
  static double ratio(double a, double b) { return a / b; }
  static double over_root(double a, double b) { return a / std::sqrt(b); }  // a / sqrt(b)
  static Vec3 a_x_minus_b_y(double a, const Vec3& x, double b, const Vec3& y) {
    return a * x - b * y;
  }
};

struct LaneArithmetic {
  static constexpr bool lanes = true;
  static double ratio(double a, double b) { return a * (1.0 / b); }
  static double over_root(double a, double b) { return a * (std::sqrt(b) * (1.0 / b)); }
  static Vec3 a_x_minus_b_y(double a, const Vec3& x, double b, const Vec3& y) {
    return {a * x.x - b * y.x, a * x.y - b * y.y, a * x.z - b * y.z};
  }
};

}  // namespace wetdem

#pragma once
// The touching-contact laws of a pair (hertz.hpp, mindlin.hpp, rolling.hpp and the in-contact
// pull of willett.hpp) for a batch of contacts at once: the same formulas, but branch-free over
// structure-of-arrays lanes, so that the compiler evaluates several contacts per instruction
// (four with AVX2). A pair contact costs a few square roots and divisions whose latency a
// one-contact-at-a-time loop cannot hide; in lanes they overlap. Where a division would wait for
// a square root it is rearranged to run beside it (1/dist = dist/r^2, cap/|F| = cap |F|/|F|^2,
// 1/m^2 taken before the normal is known), which moves results by an ulp or two.
//
// Results agree with the scalar laws to round-off. The one branch that cannot be folded is the
// tangent-plane rotation of a spring: its series form holds only for the tiny turns of one step,
// so a lane whose spring turned further is flagged (redo) for the caller to evaluate again with
// the scalar laws. System's scalar force loop (System::set_reference_kernel) is the reference
// this is tested against (tests/regression/test_batch_kernel.cpp).
#include <cstdint>

#include "engine/material.hpp"

namespace wetdem {

struct ContactBatch {
  static constexpr int kCapacity = 64;
  int n = 0;
  // In: per contact, i the row's particle and j its partner.
  alignas(64) double dx[kCapacity], dy[kCapacity], dz[kCapacity];  // r_i - r_j, minimum image
  alignas(64) double ri[kCapacity], rj[kCapacity];
  alignas(64) double vx[kCapacity], vy[kCapacity], vz[kCapacity];  // v_i - v_j
  alignas(64) double wix[kCapacity], wiy[kCapacity], wiz[kCapacity];
  alignas(64) double wjx[kCapacity], wjy[kCapacity], wjz[kCapacity];
  alignas(64) double ftx[kCapacity], fty[kCapacity], ftz[kCapacity];  // F_t^el before the step
  alignas(64) double xrx[kCapacity], xry[kCapacity], xrz[kCapacity];  // xi_r before the step
  // Out: force on i, torques on i and on j, the springs after the step.
  alignas(64) double fx[kCapacity], fy[kCapacity], fz[kCapacity];
  alignas(64) double tix[kCapacity], tiy[kCapacity], tiz[kCapacity];
  alignas(64) double tjx[kCapacity], tjy[kCapacity], tjz[kCapacity];
  alignas(64) double ftx_out[kCapacity], fty_out[kCapacity], ftz_out[kCapacity];
  alignas(64) double xrx_out[kCapacity], xry_out[kCapacity], xrz_out[kCapacity];
  alignas(64) std::int64_t redo[kCapacity];  // nonzero: the series rotation does not hold
  // Bookkeeping of the caller: row, partner, history slot and pair-table index of each contact;
  // gap marks a bridge across a gap, whose force (gfx, gfy, gfz) the caller computed itself.
  std::uint32_t row[kCapacity], partner[kCapacity], slot[kCapacity], param[kCapacity];
  std::uint8_t gap[kCapacity];
  double gfx[kCapacity], gfy[kCapacity], gfz[kCapacity];
};

// Evaluates lanes [0, b.n). Uniform: every contact has the constants tab[0] (one material pair).
// Defined in batch.cpp for every combination.
template <bool Rolling, bool Capillary, bool Uniform>
void evaluate_batch(ContactBatch& b, const PairParams* tab, double dt);

}  // namespace wetdem

#pragma once
// Coarse-grained stress tensor σ(y, z) (PHYSICS.md §5; Weinhart, Thornton, Luding & Bokhove,
// Granular Matter 14 (2012) 289, with cells instead of a smooth kernel), compression positive,
// averaged over the periodic x direction and over samples, on the same FieldGrid as
// FieldAccumulator (cell (j, k) = [y0 + j dy, y0 + (j+1) dy) x [z0 + k dz, z0 + (k+1) dz) x all
// of x; fields row-major, index k * ny + j; cell volume V_c = lx dy dz).
//
//   σ_ab = σ^c_ab + σ^k_ab
//   σ^c_ab = 1/(S V_c) Σ_samples Σ_contacts f_a l_b w_c,       l = to - from
//   σ^k_ab = 1/(S V_c) [ Σ_samples Σ_i m_ic v_ia v_ib - M_c V_a V_b ],
//            m_ic = m_i V_ic / (4/3 π r_i³),  M_c = Σ_samples Σ_i m_ic,  V = Σ Σ m_ic v_i / M_c
// i.e. the kinetic part is the velocity fluctuation about the window's mass-weighted mean velocity
// of the cell, built from the first and second moments accumulated per cell.
//
// Contacts. A ContactRecord (engine/contact_record.hpp, as System::contact_forces lists them) is
// one contact's force f ON particle i and its branch segment from `from` to `to` = x_i. Pair (i, j), recorded ONCE per pair: from = x_i - (r_i - r_j) with the
// minimum-image difference (the centre-to-centre segment); particle–wall: from = the contact point
// on the wall. Capillary bridges are recorded the same way (pairs only). For a repulsive contact
// f ∥ (to - from), so tr(f ⊗ l) > 0: compression positive. σ^c need not be symmetric (tangential
// forces); sigma(a, b) returns the f_a l_b component as defined above.
//
// Segment weights w_c: the fraction of the segment's length inside cell c. The segment is linear in
// its parameter t ∈ [0, 1], so this is the fraction of t, the same for the 3-D segment and its (y, z)
// projection: the projection is cut at every grid line it crosses and each piece goes to the cell
// holding its midpoint (half-open cells). Pieces outside the grid are dropped (the weights of a
// segment partly outside sum to its inside fraction). A segment parallel to x (no (y, z) extent)
// puts weight 1 in the cell containing it. Records with a non-finite y or z at either end are
// skipped and counted (skipped_contacts()); a non-finite f with finite ends propagates (NaN cells).
//
// Kinetic part: mobile particles only (fixed == 0), with the exact sphere–cell overlap volumes of
// deposit_sphere_yz (the same weights as FieldAccumulator's φ); parts outside the grid dropped.
// Cells with no mass have σ^k = 0. With S = 0 every σ is NaN.
#include <cstddef>
#include <string>
#include <utility>
#include <vector>

#include "engine/contact_record.hpp"
#include "engine/observers/fields.hpp"
#include "engine/particles.hpp"
#include "engine/state.hpp"
#include "engine/vec3.hpp"

namespace wetdem {

// Per-cell weights (cell index k * ny + j, fraction of the segment's length) of the segment
// from -> to on grid g, appended to out (cleared first). Pieces outside the grid are omitted, so
// the weights sum to the inside fraction (1 for a segment wholly inside). Non-finite y or z at an
// end: nothing. Does not validate g (the caller does).
void segment_cell_weights(const Vec3& from, const Vec3& to, const FieldGrid& g,
                          std::vector<std::pair<std::size_t, double>>& out);

class StressAccumulator {
 public:
  // Throws std::invalid_argument unless dy, dz, lx > 0 and finite, y0, z0 finite, ny, nz >= 1.
  explicit StressAccumulator(const FieldGrid& g);

  void add_sample(const Particles& p, const std::vector<ContactRecord>& contacts);
  std::size_t samples() const { return samples_; }
  std::size_t skipped_contacts() const { return skipped_; }
  const FieldGrid& grid() const { return g_; }

  // σ_ab = contact + kinetic part, averaged over samples; a, b ∈ {0, 1, 2} = x, y, z, else
  // std::out_of_range.
  std::vector<double> sigma(int a, int b) const;
  std::vector<double> contact_sigma(int a, int b) const;
  std::vector<double> kinetic_sigma(int a, int b) const;
  std::vector<double> pressure() const;  // tr(σ)/3

  void save_state(StateArchive& ar, const std::string& prefix) const;
  void restore_state(const StateArchive& ar, const std::string& prefix);  // same grid

 private:
  FieldGrid g_;
  std::size_t samples_ = 0, skipped_ = 0;
  std::vector<double> con_[9];             // Σ f_a l_b w, index 3a + b
  std::vector<double> mass_, mom_[3];      // Σ m_ic, Σ m_ic v_a
  std::vector<double> mom2_[6];            // Σ m_ic v_a v_b, a <= b: xx yy zz xy xz yz
  std::vector<double> scratch_;            // one particle's overlaps
  std::vector<std::pair<std::size_t, double>> weights_;
};

// Local Bond number Bo_loc = f_max / (p d_mean²) per cell (Roy, Luding & Weinhart 2017); NaN where
// p <= 0 or p is NaN. Throws std::invalid_argument unless f_max is finite and >= 0 and d_mean is
// finite and > 0.
std::vector<double> local_bond_number(const std::vector<double>& pressure, double f_max,
                                      double d_mean);

}  // namespace wetdem

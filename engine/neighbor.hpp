#pragma once
// Neighbour search: a cell list builds a half Verlet list (CSR, j > i, rows sorted by j) of all
// pairs with |r_i - r_j| < R_i + R_j + reach, reach = skin + the largest bridge rupture distance
// of the scene. The list is rebuilt when a particle has moved more than skin/2 since the last
// build, so every pair that can touch or hold a bridge before the next rebuild is in it.
#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include "engine/box.hpp"
#include "engine/state.hpp"
#include "engine/vec3.hpp"

namespace wetdem {

class NeighborList {
 public:
  void build(const std::vector<Vec3>& x, const std::vector<double>& r, const Box& box,
             double reach, double skin,
             int threads = 1);
  bool needs_rebuild(const std::vector<Vec3>& x, const Box& box, int threads = 1) const;
  // The pieces of needs_rebuild(), for a caller that visits the particles anyway: the list was
  // built for n particles, and particle i at x has moved more than skin/2 since.
  bool built_for(std::size_t n) const { return x_at_build_.size() == n; }
  bool moved_too_far(std::size_t i, const Vec3& x, const Box& box) const {
    return too_far(displacement2(i, x, box));
  }
  // Its two halves, for a caller that keeps the largest displacement in a register instead of a
  // flag (a NaN displacement is never too far, as in moved_too_far).
  double displacement2(std::size_t i, const Vec3& x, const Box& box) const {
    return norm2(box.min_image(x - x_at_build_[i]));
  }
  bool too_far(double displacement2) const { return displacement2 > 0.25 * skin_ * skin_; }

  std::size_t size() const { return offset.empty() ? 0 : offset.size() - 1; }
  std::size_t pairs() const { return partner.size(); }

  // The list and what decides its next rebuild (the positions at the last build and the skin),
  // under `prefix`. The cell-list scratch is rebuilt from scratch by build() and is not saved.
  // restore_state() checks that the list is well formed (rows ascending, partners in range) and
  // throws std::runtime_error otherwise, leaving the list unchanged.
  void save_state(StateArchive& ar, const std::string& prefix) const;
  void restore_state(const StateArchive& ar, const std::string& prefix);

  std::vector<std::uint32_t> offset;   // row i: partner[offset[i] .. offset[i+1])
  std::vector<std::uint32_t> partner;
  std::vector<std::uint32_t> row;      // parallel to partner: the row of each slot
  long builds = 0;

 private:
  std::vector<Vec3> x_at_build_;
  double skin_ = 0;
  // Cell-list scratch, kept between builds.
  struct CellPoint {
    double x, y, z, r;
  };
  std::vector<std::uint32_t> cell_start_, cell_of_, order_;
  std::vector<CellPoint> cell_x_;  // positions and radii in cell order
};

// row[k] = the row of slot k of a CSR list (offset[i] <= k < offset[i + 1]).
void rows_of_slots(const std::vector<std::uint32_t>& offset, std::vector<std::uint32_t>& row);

// All pairs i < j with |r_i - r_j| < R_i + R_j + reach, by an O(N^2) search (the test oracle).
std::vector<std::pair<std::uint32_t, std::uint32_t>> brute_force_pairs(
    const std::vector<Vec3>& x, const std::vector<double>& r, const Box& box, double reach);

}  // namespace wetdem

#pragma once
// The force computation of one step: pairs (touching, or bridged across a gap) and walls, for the
// whole system on one thread or for one thread's domain (engine/system_domains.cpp). The laws
// and how they combine are in engine/contact/; this is the loop over the neighbour list.
#include <cstddef>
#include <cstdint>
#include <vector>

#include "engine/system.hpp"

namespace wetdem {

// What the pair and wall loops read and write: the whole system's arrays (one thread) or one
// domain's.
struct LoopArrays {
  const std::uint32_t* off;   // rows [0, rows) of pairs
  const std::uint32_t* part;
  const std::uint32_t* row;   // parallel to part: each slot's row
  const PackedParticle* pos;
  std::uint8_t* act;
  ContactHistory* hist;
  const Vec3 *x, *v, *w;
  const double* r;
  const int* mat;
  Vec3 *F, *T;                // zeroed first, for [0, rows)
  std::size_t rows;
  std::size_t own_lo, own_hi;  // the particles whose forces are kept: walls, recorded contacts
  const std::vector<std::uint32_t>* wall_cand;  // per wall, ascending, within [own_lo, own_hi)
  ContactHistory* wall_hist;                    // [w * wall_stride + i - own_lo]
  std::size_t wall_stride;
};

// The constants of one force computation.
struct PairLoop {
  const LoopArrays& a;
  const PairTable& table;
  Box box;
  double dt;
  const std::vector<Wall>& walls;
  bool reference;  // the scalar pair loop (System::set_reference_kernel), not the batched one
};

// Zeroes a.F and a.T for the rows, then adds every pair's and wall's force and torque; the
// particles' forces on the walls are added to wall_sums, and with records every contact's force
// and branch is listed (rows from own_lo). Instantiated for the four ContactModels.
template <class Model>
void contact_loop(const PairLoop& c, ContactBatch& batch, std::vector<ContactRecord>* records,
                    Vec3* wall_sums);

}  // namespace wetdem

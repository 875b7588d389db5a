#pragma once
// Particle state, structure of arrays. Positions and radii are read together in the pair loop.
#include <cstdint>
#include <vector>

#include "engine/vec3.hpp"

namespace wetdem {

struct Particles {
  std::vector<Vec3> x, v, w;  // position, velocity, angular velocity
  std::vector<Vec3> f, t;     // total force (contacts + gravity) and torque of the last step
  std::vector<double> r, m, inv_m, inv_i;  // radius, mass, 1/m, 1/I with I = (2/5) m r^2
  std::vector<int> material;
  std::vector<std::uint8_t> fixed;  // 1: moves with its prescribed v and w, unaffected by forces
  std::vector<std::int64_t> id;     // the scene's particle id

  std::size_t size() const { return x.size(); }
  void add(std::int64_t id_, int material_, double radius, double density, const Vec3& x_,
           const Vec3& v_, const Vec3& w_, bool fixed_);
  // Becomes the particles from[index[0]], from[index[1]], ... (every field); `from` must be
  // another object.
  void assign_selection(const Particles& from, const std::vector<std::uint32_t>& index,
                        int threads = 1);
};

// A particle's position and radius together, as the pair loop reads them.
struct PackedParticle {
  double x, y, z, r;
};

}  // namespace wetdem

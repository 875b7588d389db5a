#pragma once
// The simulation box: periodic axes with their extent, minimum image and wrapping.
#include <array>
#include <cmath>

#include "engine/vec3.hpp"

namespace wetdem {

struct Box {
  std::array<bool, 3> periodic{false, false, false};
  Vec3 lo, hi;       // meaningful on periodic axes
  Vec3 len, inv_len;

  Box() = default;
  Box(std::array<bool, 3> periodic_, const Vec3& lo_, const Vec3& hi_)
      : periodic(periodic_), lo(lo_), hi(hi_), len(hi_ - lo_) {
    for (int k = 0; k < 3; ++k) inv_len[k] = periodic[k] ? 1.0 / len[k] : 0.0;
  }
  bool any_periodic() const { return periodic[0] || periodic[1] || periodic[2]; }

  // Positions are wrapped into the box, so a difference is within one length of its image.
  // Component by component, not through Vec3::operator[]: an indexed vector is kept in memory,
  // and the hot loops would wait on its store and reload.
  Vec3 min_image(Vec3 d) const {
    if (periodic[0]) d.x = image(d.x, len.x);
    if (periodic[1]) d.y = image(d.y, len.y);
    if (periodic[2]) d.z = image(d.z, len.z);
    return d;
  }
  void wrap(Vec3& x) const {
    if (periodic[0]) x.x -= len.x * std::floor((x.x - lo.x) * inv_len.x);
    if (periodic[1]) x.y -= len.y * std::floor((x.y - lo.y) * inv_len.y);
    if (periodic[2]) x.z -= len.z * std::floor((x.z - lo.z) * inv_len.z);
  }

 private:
  static double image(double d, double l) {
    if (d > 0.5 * l) return d - l;
    if (d < -0.5 * l) return d + l;
    return d;
  }

 public:
};

}  // namespace wetdem

#pragma once
// One contact's force and branch, as the engine lists them (System::contact_forces, while
// set_record_contacts is on) and the stress observer takes them (observers/stress.hpp).
#include "engine/vec3.hpp"

namespace wetdem {

// The force f ON particle i and its branch: the segment from `from` (x_i minus the minimum-image
// r_i - r_j, or the contact point on a wall) to `to` = x_i.
struct ContactRecord {
  Vec3 to, from, f;
};

}  // namespace wetdem

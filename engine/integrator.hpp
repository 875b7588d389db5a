#pragma once
// Velocity Verlet for translation and rotation (PHYSICS.md §4), one particle at a time: a step
// is a half-kick with the last forces, the drift, the new forces (plus gravity) and a second
// half-kick. Fixed particles (a rough wall's glued grains) are not kicked: they move with the
// velocity they are given. System's one-thread step and its threaded domains both call these.
#include "engine/box.hpp"
#include "engine/vec3.hpp"

namespace wetdem {

// v += (h / m) F,  w += (h / I) T,  h = dt / 2.
inline void half_kick(Vec3& v, Vec3& w, const Vec3& f, const Vec3& t, double h, double inv_m,
                      double inv_i) {
  v += (h * inv_m) * f;
  w += (h * inv_i) * t;
}

// The end of a step: gravity joins the contact forces f, then (with kick, for a free particle)
// the second half-kick.
inline void end_step(Vec3& f, Vec3& v, Vec3& w, const Vec3& t, double m, const Vec3& gravity,
                     bool kick, double h, double inv_m, double inv_i) {
  f += m * gravity;
  if (kick) half_kick(v, w, f, t, h, inv_m, inv_i);
}

// The kicks at the start of a step, by selects instead of branches on `free` (the glued grains
// among the free particles follow no pattern a processor can predict), with the arithmetic of
// end_step() and half_kick(): with `pending`, the last step's end (gravity into f, then for a
// free particle the half-kick h_pending), then the first half-kick h.
inline void start_step(Vec3& f, Vec3& v, Vec3& w, const Vec3& t, double m, const Vec3& gravity,
                       bool free, bool pending, double h_pending, double h, double inv_m,
                       double inv_i) {
  const auto pick = [free](const Vec3& kicked, const Vec3& old) {
    return Vec3{free ? kicked.x : old.x, free ? kicked.y : old.y, free ? kicked.z : old.z};
  };
  Vec3 fi = f, vi = v, wi = w;
  if (pending) {
    fi += m * gravity;
    f = fi;
    Vec3 vk = vi, wk = wi;
    half_kick(vk, wk, fi, t, h_pending, inv_m, inv_i);
    vi = pick(vk, vi);
    wi = pick(wk, wi);
  }
  Vec3 vk = vi, wk = wi;
  half_kick(vk, wk, fi, t, h, inv_m, inv_i);
  v = pick(vk, vi);
  w = pick(wk, wi);
}

// x + dt v, wrapped into a periodic box.
inline Vec3 drift(const Vec3& x, const Vec3& v, double dt, const Box& box, bool periodic) {
  Vec3 x_new = x + dt * v;
  if (periodic) box.wrap(x_new);
  return x_new;
}

}  // namespace wetdem

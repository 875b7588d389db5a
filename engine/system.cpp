#include "engine/system.hpp"

#include <omp.h>

#include <algorithm>
#include <cmath>
#include <fmt/format.h>
#include <numbers>
#include <stdexcept>
#include <utility>

#include "engine/contact/hertz.hpp"
#include "engine/contact/mindlin.hpp"
#include "engine/contact/rolling.hpp"
#include "engine/contact/willett.hpp"
#include "engine/integrator.hpp"
#include "engine/pair_loop.hpp"

namespace wetdem {

void Particles::add(std::int64_t id_, int material_, double radius, double density, const Vec3& x_,
                    const Vec3& v_, const Vec3& w_, bool fixed_) {
  const double mass = density * (4.0 / 3.0) * std::numbers::pi * radius * radius * radius;
  x.push_back(x_);
  v.push_back(v_);
  w.push_back(w_);
  f.emplace_back();
  t.emplace_back();
  r.push_back(radius);
  m.push_back(mass);
  inv_m.push_back(1.0 / mass);
  inv_i.push_back(1.0 / (0.4 * mass * radius * radius));
  material.push_back(material_);
  fixed.push_back(fixed_ ? 1 : 0);
  id.push_back(id_);
}

void Particles::assign_selection(const Particles& from, const std::vector<std::uint32_t>& index,
                                 int threads) {
  const auto count = static_cast<std::int64_t>(index.size());
  auto pick = [&index, count, threads](auto& to, const auto& src) {
    to.resize(index.size());
#pragma omp parallel for num_threads(threads) if (threads > 1) schedule(static)
    for (std::int64_t k = 0; k < count; ++k) to[k] = src[index[k]];
  };
  pick(x, from.x), pick(v, from.v), pick(w, from.w), pick(f, from.f), pick(t, from.t);
  pick(r, from.r), pick(m, from.m), pick(inv_m, from.inv_m), pick(inv_i, from.inv_i);
  pick(material, from.material), pick(fixed, from.fixed), pick(id, from.id);
}

System::System(const Scene& scene, int threads)
    : gravity_(scene.gravity), dt_(scene.dt), threads_(std::max(1, threads)) {
  for (const auto& s : scene.particles)
    p_.add(s.id, s.material, s.radius, scene.materials[s.material].density, s.position, s.velocity,
           s.angular_velocity, s.fixed);
  table_ = build_pair_table(scene.materials, scene.pairs);
  for (const auto& ws : scene.walls) {
    Wall w;
    w.point = ws.point;
    w.normal = (1.0 / norm(ws.normal)) * ws.normal;
    w.velocity = ws.velocity;
    w.bounds_min = ws.bounds_min;
    w.bounds_max = ws.bounds_max;
    for (int k = 0; k < 3; ++k)
      w.bounded = w.bounded || ws.bounds_min[k] > -1e300 || ws.bounds_max[k] < 1e300;
    for (int m = 0; m < table_.n; ++m)
      w.params.push_back(ws.rigid ? mix_rigid_wall(scene.materials[m])
                                  : table_(m, ws.material < 0 ? m : ws.material));
    walls_.push_back(std::move(w));
  }

  skin_ = neighbor_skin(scene);
  reach_ = skin_ + table_.max_rupture_distance();

  bool rolling = table_.any_rolling(), capillary = table_.any_bridges();
  for (const auto& w : walls_)
    for (const auto& pw : w.params) {
      rolling = rolling || pw.mu_r > 0;
      capillary = capillary || pw.bridges();
    }
  if (rolling && capillary) model_ = ContactModel<true, true>{};
  else if (rolling) model_ = ContactModel<true, false>{};
  else if (capillary) model_ = ContactModel<false, true>{};
  else model_ = ContactModel<false, false>{};

  bool periodic = false;
  for (int k = 0; k < 3; ++k) periodic = periodic || scene.periodic[k];
  if (periodic) {
    box_ = Box(scene.periodic, scene.domain_min, scene.domain_max);
    // The scene reader refuses such a scene with its place in the file; this is for scenes
    // made in code.
    const char* axis = "xyz";
    const double range = interaction_range(scene);
    for (int k = 0; k < 3; ++k)
      if (box_.periodic[k] && box_.len[k] <= 2.0 * range)
        throw InputError(fmt::format(
            "{}: domain: the periodic length along {} ({:g} m) must exceed twice the interaction "
            "range 2 (2 R_max + s_c + skin) = {:g} m",
            scene.file, axis[k], box_.len[k], 2.0 * range));
    for (auto& x : p_.x) box_.wrap(x);
  }

  sort_ = scene.sort ? *scene.sort : p_.size() >= kSortMinParticles;
  if (!p_.id.empty()) {
    const auto [lo, hi] = std::minmax_element(p_.id.begin(), p_.id.end());
    id_base_ = *lo;
    if (!ids_are_dense(*lo, *hi, p_.size()))
      throw InputError(fmt::format("{}: particle ids must be dense: ids from {} to {} for {} particles",
                                   scene.file, *lo, *hi, p_.size()));
    index_of_id_.assign(static_cast<std::size_t>(*hi - *lo + 1), -1);
    for (std::size_t i = 0; i < p_.size(); ++i) index_of_id_[p_.id[i] - id_base_] = static_cast<int>(i);
  }
  wall_hist_.assign(walls_.size() * p_.size(), ContactHistory{});
  wall_force_.assign(walls_.size(), Vec3{});
  rebuild_neighbors();
  compute_forces();
}

void System::set_bridges(bool on) {
  if (on == bridges_on()) return;
  if (!on) {
    // The bridges in place go (at the start of a cell run: those between touching glued grains,
    // formed by the constructor's force computation).
    sync();
    domains_live_ = false;  // a threaded run's domains are rebuilt from hist_ at the next step
    for (auto& h : hist_) h.bridge = 0;
    for (auto& h : wall_hist_) h.bridge = 0;
    for (auto& pp : table_.params) gamma_on_.push_back(std::exchange(pp.gamma_cos_theta, 0.0));
    for (auto& w : walls_)
      for (auto& pp : w.params) gamma_on_.push_back(std::exchange(pp.gamma_cos_theta, 0.0));
    bridges_on_ = false;
    return;
  }
  std::size_t k = 0;
  for (auto& pp : table_.params) pp.gamma_cos_theta = gamma_on_[k++];
  for (auto& w : walls_)
    for (auto& pp : w.params) pp.gamma_cos_theta = gamma_on_[k++];
  gamma_on_.clear();
  bridges_on_ = true;
}

bool System::has_rolling() const {
  return std::visit([](auto m) { return decltype(m)::rolling; }, model_);
}
bool System::has_capillary() const {
  return std::visit([](auto m) { return decltype(m)::capillary; }, model_);
}

int System::index_of(std::int64_t id) const {
  const std::int64_t k = id - id_base_;
  if (k < 0 || k >= static_cast<std::int64_t>(index_of_id_.size())) return -1;
  return index_of_id_[static_cast<std::size_t>(k)];
}

namespace {

// Interleaves the low 21 bits of x, y, z (Morton / Z-order code).
std::uint64_t spread(std::uint64_t v) {
  v &= 0x1fffff;
  v = (v | v << 32) & 0x1f00000000ffffULL;
  v = (v | v << 16) & 0x1f0000ff0000ffULL;
  v = (v | v << 8) & 0x100f00f00f00f00fULL;
  v = (v | v << 4) & 0x10c30c30c30c30c3ULL;
  v = (v | v << 2) & 0x1249249249249249ULL;
  return v;
}

}  // namespace

void System::sort_particles(std::vector<std::uint32_t>& order) const {
  // Cells of the interaction range, numbered along a Morton curve; ties keep the current order.
  const std::size_t n = p_.size();
  if (n == 0) {
    order.clear();
    return;
  }
  const double r_max = *std::max_element(p_.r.begin(), p_.r.end());
  const double width = 2.0 * r_max + reach_;
  // Non-finite or far-flung positions (a diverging run, before its guard stops it) get a key
  // like any other: coordinates outside [0, 2^21) cells are clamped, NaN taken as 0.
  Vec3 lo{0, 0, 0};
  bool first = true;
  for (const auto& x : p_.x) {
    if (!std::isfinite(x.x) || !std::isfinite(x.y) || !std::isfinite(x.z)) continue;
    for (int k = 0; k < 3; ++k) lo[k] = first ? x[k] : std::min(lo[k], x[k]);
    first = false;
  }
  std::vector<std::pair<std::uint64_t, std::uint32_t>> key(n);
  for (std::size_t i = 0; i < n; ++i) {
    std::uint64_t c[3];
    for (int k = 0; k < 3; ++k) {
      const double u = (p_.x[i][k] - lo[k]) / width;
      c[k] = u >= 0 ? static_cast<std::uint64_t>(std::min(u, 2097151.0)) : 0;
    }
    key[i] = {spread(c[0]) | spread(c[1]) << 1 | spread(c[2]) << 2, static_cast<std::uint32_t>(i)};
  }
  std::sort(key.begin(), key.end());
  order.resize(n);
  for (std::size_t i = 0; i < n; ++i) order[i] = key[i].second;
}

void System::apply_order(const std::vector<std::uint32_t>& order) {
  const Particles old = p_;
  p_.assign_selection(old, order, threads_);
  const std::size_t n = p_.size();
  std::vector<ContactHistory> wh(wall_hist_.size());
  for (std::size_t w = 0; w < walls_.size(); ++w)
    for (std::size_t i = 0; i < n; ++i) wh[w * n + i] = wall_hist_[w * n + order[i]];
  wall_hist_.swap(wh);
  for (std::size_t i = 0; i < n; ++i) index_of_id_[p_.id[i] - id_base_] = static_cast<int>(i);
}

void System::rebuild_neighbors() {
  // Contact history follows its pair through re-sorting and the new list. A pair's row belongs
  // to its smaller index; when re-sorting swaps the two, the tangential spring (the force on the
  // row's particle) changes sign, while the rolling spring is symmetric (v_r is unchanged when
  // n and w_i - w_j both change sign).
  const std::size_t n = p_.size();
  std::vector<std::uint32_t> order, new_of;
  if (sort_) {
    sort_particles(order);
    new_of.resize(n);
    for (std::uint32_t k = 0; k < n; ++k) new_of[order[k]] = k;
  }
  struct Carried {
    std::uint64_t key;  // row << 32 | partner, in the new numbering
    ContactHistory h;
  };
  std::vector<Carried> carried;
  for (std::size_t i = 0; i + 1 < nlist_.offset.size(); ++i)
    for (std::uint32_t k = nlist_.offset[i]; k < nlist_.offset[i + 1]; ++k) {
      if (!active_[k]) continue;
      ContactHistory h = hist_[k];
      std::uint32_t a = static_cast<std::uint32_t>(i), b = nlist_.partner[k];
      if (sort_) a = new_of[a], b = new_of[b];
      if (a > b) {
        std::swap(a, b);
        h.ft = -h.ft;
      }
      carried.push_back({static_cast<std::uint64_t>(a) << 32 | b, h});
    }
  if (sort_) apply_order(order);
  nlist_.build(p_.x, p_.r, box_, reach_, skin_, threads_);
  hist_.assign(nlist_.partner.size(), ContactHistory{});
  active_.assign(nlist_.partner.size(), 0);
  // Each carried pair finds its own slot: in any order, on any number of threads.
  const auto n_carried = static_cast<std::int64_t>(carried.size());
#pragma omp parallel for num_threads(threads_) if (threads_ > 1) schedule(static)
  for (std::int64_t q = 0; q < n_carried; ++q) {
    const Carried& c = carried[static_cast<std::size_t>(q)];
    const auto row = static_cast<std::uint32_t>(c.key >> 32);
    const auto partner = static_cast<std::uint32_t>(c.key & 0xffffffffu);
    const auto first = nlist_.partner.begin() + nlist_.offset[row];
    const auto last = nlist_.partner.begin() + nlist_.offset[row + 1];
    const auto it = std::lower_bound(first, last, partner);
    if (it == last || *it != partner) continue;  // cannot happen: an active pair is within reach
    const auto k = static_cast<std::size_t>(it - nlist_.partner.begin());
    hist_[k] = c.h;
    active_[k] = 1;
  }
  drop_unreachable_pairs();
  refresh_packed_positions();
  find_wall_candidates();
}

void System::drop_unreachable_pairs() {
  // The list reaches R_i + R_j + skin + s_c, so that a bridge stays listed until it ruptures; but
  // a bridge forms only at contact, and before the next rebuild no particle moves more than
  // skin/2. A pair without history farther apart than R_i + R_j + skin can therefore neither
  // touch nor hold a bridge until then: its force is zero in every step, and it is dropped from
  // the list (about half the listed pairs of a wet bed), so the pair loop does not test it. The
  // margin covers the round-off of the distances. Dry, the list holds no such pair.
  if (reach_ <= skin_) return;
  const std::size_t n = p_.size();
  const double margin = skin_ * (1.0 + 1e-6);
  std::vector<std::uint32_t>& off = nlist_.offset;
  std::vector<std::uint32_t>& part = nlist_.partner;
  std::uint32_t kept = 0, k = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const std::uint32_t k_end = off[i + 1];
    off[i] = kept;
    for (; k < k_end; ++k) {
      const std::uint32_t j = part[k];
      const double cut = p_.r[i] + p_.r[j] + margin;
      if (!active_[k] && norm2(box_.min_image(p_.x[i] - p_.x[j])) >= cut * cut) continue;
      part[kept] = j;
      hist_[kept] = hist_[k];
      active_[kept] = active_[k];
      ++kept;
    }
  }
  if (n > 0) off[n] = kept;
  part.resize(kept);
  hist_.resize(kept);
  active_.resize(kept);
  rows_of_slots(off, nlist_.row);
}

void System::refresh_packed_positions() {
  const auto n = static_cast<std::int64_t>(p_.size());
  pos_.resize(p_.size());
#pragma omp parallel for num_threads(threads_) if (threads_ > 1) schedule(static)
  for (std::int64_t i = 0; i < n; ++i) pos_[i] = {p_.x[i].x, p_.x[i].y, p_.x[i].z, p_.r[i]};
}

void System::find_wall_candidates() {
  // Particles that can reach a wall before the next rebuild: within R + s_c + skin of its plane
  // (a particle moves less than skin/2 between rebuilds). A wall moving along its normal is not
  // covered by that criterion, so it keeps all particles.
  const std::size_t n = p_.size();
  wall_candidates_.assign(walls_.size(), {});
  for (std::size_t w = 0; w < walls_.size(); ++w) {
    const Wall& wall = walls_[w];
    double s_c = 0;
    for (const auto& pp : wall.params) s_c = std::max(s_c, pp.s_c);
    const bool moving_normal = dot(wall.velocity, wall.normal) != 0.0;
    auto& list = wall_candidates_[w];
    for (std::size_t i = 0; i < n; ++i) {
      const double d = dot(p_.x[i] - wall.point, wall.normal);
      if (moving_normal || d < p_.r[i] + s_c + skin_)
        list.push_back(static_cast<std::uint32_t>(i));
      else wall_hist_[w * n + i] = ContactHistory{};
    }
  }
}

void System::step() {
  if (threads_ > 1) {
    step_domains();
    return;
  }
  const double h = 0.5 * dt_;
  const std::size_t n = p_.size();
  const bool periodic = box_.any_periodic();
  pos_.resize(n);
  // The last step's end (gravity and its second half-kick, left pending by force_loop), the first
  // half-kick and the drift, with the rebuild check and the packed positions in the same pass;
  // then the forces.
  const bool unbuilt = !nlist_.built_for(p_.size());
  double far = 0;  // the largest squared displacement since the list was built
  {
    Vec3* __restrict x = p_.x.data();
    Vec3* __restrict v = p_.v.data();
    Vec3* __restrict w = p_.w.data();
    Packed* __restrict pos = pos_.data();
    Vec3* __restrict f = p_.f.data();
    const Vec3* t = p_.t.data();
    const double* r = p_.r.data();
    const double* m = p_.m.data();
    const bool pending = p_kick_pending_;
    const double hp = pending_h_;
    const Vec3 g = gravity_;
    const double* inv_m = p_.inv_m.data();
    const double* inv_i = p_.inv_i.data();
    const auto* fixed = p_.fixed.data();
    const Box box = box_;
    const double dt = dt_;
    const NeighborList& nl = nlist_;
    for (std::size_t i = 0; i < n; ++i) {
      start_step(f[i], v[i], w[i], t[i], m[i], g, !fixed[i], pending, hp, h, inv_m[i], inv_i[i]);
      const Vec3 xi = drift(x[i], v[i], dt, box, periodic);
      x[i].x = xi.x, x[i].y = xi.y, x[i].z = xi.z;
      pos[i].x = xi.x, pos[i].y = xi.y, pos[i].z = xi.z, pos[i].r = r[i];
      far = std::max(far, nl.displacement2(i, xi, box));
    }
  }
  p_kick_pending_ = false;
  ++steps_;
  time_ = static_cast<double>(steps_) * dt_;
  for (auto& w : walls_) w.point += dt_ * w.velocity;
  if (unbuilt || nlist_.too_far(far)) rebuild_neighbors();
  std::visit([this](auto model) { force_loop<decltype(model)>(true); }, model_);
}

void System::run(long steps) {
  for (long s = 0; s < steps; ++s) step();
}

void System::compute_forces() {
  // On one thread, whatever the thread count: a threaded step sums each particle's forces in the
  // same order, so this is the force a threaded run would compute.
  sync();
  domains_live_ = false;
  refresh_packed_positions();
  std::visit([this](auto model) { force_loop<decltype(model)>(false); }, model_);
}

template <class Model>
void System::force_loop(bool kick) {
  const std::size_t n = p_.size();
  const LoopArrays a{nlist_.offset.data(), nlist_.partner.data(), nlist_.row.data(), pos_.data(), active_.data(),
                     hist_.data(), p_.x.data(), p_.v.data(), p_.w.data(), p_.r.data(),
                     p_.material.data(), p_.f.data(), p_.t.data(), n, 0, n,
                     wall_candidates_.data(), wall_hist_.data(), n};
  std::fill(wall_force_.begin(), wall_force_.end(), Vec3{});
  records_.clear();
  batch_.resize(1);
  contact_loop<Model>({a, table_, box_, dt_, walls_, reference_kernel_}, batch_[0],
                        record_ ? &records_ : nullptr, wall_force_.data());
  if (kick) {
    // Gravity and the second half-kick are left to the next step's first pass over the particles
    // (or to sync()), as in the threaded step, which saves a pass over them.
    p_kick_pending_ = true;
    pending_h_ = 0.5 * dt_;
    return;
  }
  for (std::size_t i = 0; i < n; ++i)
    end_step(p_.f[i], p_.v[i], p_.w[i], p_.t[i], p_.m[i], gravity_, false, 0.5 * dt_, p_.inv_m[i],
             p_.inv_i[i]);
}

void System::finish_pending_kick() {
  const std::size_t n = p_.size();
  for (std::size_t i = 0; i < n; ++i)
    end_step(p_.f[i], p_.v[i], p_.w[i], p_.t[i], p_.m[i], gravity_, !p_.fixed[i], pending_h_,
             p_.inv_m[i], p_.inv_i[i]);
  p_kick_pending_ = false;
}

void System::set_threads(int threads) {
  sync();
  domains_live_ = false;
  threads_ = threads < 1 ? 1 : threads;
}

Energy System::energy() const {
  sync();
  Energy e;
  const std::size_t n = p_.size();
  for (std::size_t i = 0; i < n; ++i) {
    if (p_.fixed[i]) continue;
    e.kinetic += 0.5 * p_.m[i] * norm2(p_.v[i]);
    e.rotational += 0.5 / p_.inv_i[i] * norm2(p_.w[i]);
    e.gravity -= p_.m[i] * dot(gravity_, p_.x[i]);
  }
  for (std::size_t i = 0; i < n; ++i) {
    for (std::uint32_t k = nlist_.offset[i]; k < nlist_.offset[i + 1]; ++k) {
      const std::uint32_t j = nlist_.partner[k];
      const double rsum = p_.r[i] + p_.r[j];
      const double xi = rsum - norm(box_.min_image(p_.x[i] - p_.x[j]));
      if (xi <= 0) continue;
      const double r_star = p_.r[i] * p_.r[j] / rsum;
      e.elastic += HertzNormal::energy(
          HertzNormal::rho_h(table_(p_.material[i], p_.material[j]).e_star, r_star), xi);
    }
    for (const auto& wall : walls_) {
      const double xi = p_.r[i] - dot(p_.x[i] - wall.point, wall.normal);
      if (xi <= 0) continue;
      e.elastic += HertzNormal::energy(
          HertzNormal::rho_h(wall.params[p_.material[i]].e_star, p_.r[i]), xi);
    }
  }
  return e;
}

Overlap System::largest_overlap() const {
  sync();
  Overlap o;
  const std::size_t n = p_.size();
  for (std::size_t i = 0; i < n; ++i) {
    for (std::uint32_t k = nlist_.offset[i]; k < nlist_.offset[i + 1]; ++k) {
      const std::uint32_t j = nlist_.partner[k];
      if (p_.fixed[i] || p_.fixed[j]) continue;
      const double xi = p_.r[i] + p_.r[j] - norm(box_.min_image(p_.x[i] - p_.x[j]));
      const double ratio = xi / std::min(p_.r[i], p_.r[j]);
      if (ratio > o.ratio) o = {ratio, p_.id[i], p_.id[j], -1};
    }
    if (p_.fixed[i]) continue;
    for (std::size_t w = 0; w < walls_.size(); ++w) {
      if (!walls_[w].acts_on(p_.x[i])) continue;
      const double xi = p_.r[i] - dot(p_.x[i] - walls_[w].point, walls_[w].normal);
      if (xi / p_.r[i] > o.ratio) o = {xi / p_.r[i], p_.id[i], -1, static_cast<int>(w)};
    }
  }
  return o;
}

double System::kinetic_energy() const {
  sync();
  double e = 0;
  for (std::size_t i = 0; i < p_.size(); ++i)
    if (!p_.fixed[i]) e += p_.m[i] * norm2(p_.v[i]) + norm2(p_.w[i]) / p_.inv_i[i];
  return 0.5 * e;
}

std::size_t System::free_particles() const {
  return p_.size() - static_cast<std::size_t>(std::count(p_.fixed.begin(), p_.fixed.end(), 1));
}

Vec3 System::momentum() const {
  sync();
  Vec3 pm;
  for (std::size_t i = 0; i < p_.size(); ++i)
    if (!p_.fixed[i]) pm += p_.m[i] * p_.v[i];
  return pm;
}

std::size_t System::contacts() const {
  sync();
  std::size_t c = 0;
  for (const auto& h : hist_) c += h.touching;
  for (const auto& h : wall_hist_) c += h.touching;
  return c;
}

std::size_t System::bridges() const {
  sync();
  std::size_t c = 0;
  for (const auto& h : hist_) c += h.bridge;
  for (const auto& h : wall_hist_) c += h.bridge;
  return c;
}

}  // namespace wetdem

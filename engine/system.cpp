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
#include "engine/parallel.hpp"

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
  refresh_packed_positions();
  find_wall_candidates();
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
  // The first half-kick and the drift, with the rebuild check and the packed positions in the
  // same pass; then the forces, ending with the second half-kick.
  bool moved = !nlist_.built_for(p_.size());
  {
    Vec3* __restrict x = p_.x.data();
    Vec3* __restrict v = p_.v.data();
    Vec3* __restrict w = p_.w.data();
    Packed* __restrict pos = pos_.data();
    const Vec3* f = p_.f.data();
    const Vec3* t = p_.t.data();
    const double* r = p_.r.data();
    const double* inv_m = p_.inv_m.data();
    const double* inv_i = p_.inv_i.data();
    const auto* fixed = p_.fixed.data();
    const Box box = box_;
    const double dt = dt_;
    const NeighborList& nl = nlist_;
    for (std::size_t i = 0; i < n; ++i) {
      if (!fixed[i]) {
        v[i] += (h * inv_m[i]) * f[i];
        w[i] += (h * inv_i[i]) * t[i];
      }
      Vec3 xi = x[i] + dt * v[i];
      if (periodic) box.wrap(xi);
      x[i] = xi;
      pos[i] = {xi.x, xi.y, xi.z, r[i]};
      moved = moved || nl.moved_too_far(i, xi, box);
    }
  }
  ++steps_;
  time_ = static_cast<double>(steps_) * dt_;
  for (auto& w : walls_) w.point += dt_ * w.velocity;
  if (moved) rebuild_neighbors();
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

// What the pair and wall loops read and write: the whole system's arrays (one thread) or one
// domain's.
struct System::LoopArrays {
  const std::uint32_t* off;   // rows [0, rows) of pairs
  const std::uint32_t* part;
  const Packed* pos;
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

template <class Model>
void System::forces(const LoopArrays& a, ContactBatch& batch, std::vector<ContactForce>* records,
                    Vec3* wall_sums) const {
  const Vec3* x = a.x;
  const Vec3* v = a.v;
  const Vec3* w = a.w;
  const double* r = a.r;
  const int* mat = a.mat;
  const double dt = dt_;
  const std::size_t own_lo = a.own_lo;  // rows below it are ghosts': not recorded

  // Rows [begin, end) into the force and torque arrays F, T. A pair's forces go to both
  // particles; a pair's row is its smaller index.
  // Everything the loop reads goes through local pointers: its stores (forces, the byte-sized
  // active flags) could otherwise alias the members and force reloads on every pair.
  const std::uint32_t* off = a.off;
  const std::uint32_t* part = a.part;
  const Packed* pos = a.pos;
  std::uint8_t* act = a.act;
  ContactHistory* hist = a.hist;
  const PairParams* tab = table_.params.data();
  const int n_mat = table_.n;
  const Box box = box_;

  // The reference: one contact at a time, each law evaluated where the pair is met.
  auto pairs_reference = [&, off, part, pos, act, hist, tab, n_mat, box](
                             std::size_t begin, std::size_t end, Vec3* __restrict F,
                             Vec3* __restrict T, std::vector<ContactForce>* records_on) {
    for (std::size_t i = begin; i < end; ++i) {
      std::vector<ContactForce>* rec = i >= own_lo ? records_on : nullptr;
      const Packed pi = pos[i];
      const double ri = pi.r;
      const int mi = mat[i];
      const Vec3 vi = v[i], wi = w[i];
      Vec3 fi, ti;  // row sums, stored once: F[i] cannot alias F[j] but the compiler cannot know
      const std::uint32_t k_end = off[i + 1];
      for (std::uint32_t k = off[i]; k < k_end; ++k) {
        const std::uint32_t j = part[k];
        const Packed pj = pos[j];
        const Vec3 d = box.min_image({pi.x - pj.x, pi.y - pj.y, pi.z - pj.z});
        const double r2 = norm2(d);
        const double rsum = ri + pj.r;
        if (r2 >= rsum * rsum) {
          // Apart: only a bridge formed earlier acts, until it ruptures. Most listed pairs are
          // apart with no history, and the compact flag spares reading it.
          if (!act[k]) continue;
          ContactHistory& h = hist[k];
          if (h.touching) h = ContactHistory{Vec3{}, Vec3{}, h.bridge, 0};
          if constexpr (Model::capillary) {
            if (h.bridge) {
              const double dist = std::sqrt(r2);
              const Vec3 f = bridge_across_gap(tab[mi * n_mat + mat[j]], h, dist - rsum,
                                               ri * pj.r / rsum, (1.0 / dist) * d);
              fi += f;
              F[j] -= f;
              if (rec) rec->push_back({x[i], x[i] - d, f});
            }
          }
          act[k] = h.bridge;
          continue;
        }
        ContactHistory& h = hist[k];
        act[k] = 1;
        const double dist = std::sqrt(r2);
        const double inv = 1.0 / (dist * rsum);  // one division for both 1/dist and R*
        const Vec3 nv = (inv * rsum) * d;
        const double xi = rsum - dist;
        const double li = ri - 0.5 * xi, lj = pj.r - 0.5 * xi;
        const Vec3 wj = w[j];
        const Contact c = touching<Model>(tab[mi * n_mat + mat[j]], h, nv,
                                          vi - v[j] - cross(li * wi + lj * wj, nv), wi - wj, xi,
                                          ri * pj.r * dist * inv, dt);
        fi += c.f;
        if (rec) rec->push_back({x[i], x[i] - d, c.f});
        ti += c.rolling_torque - ri * c.n_x_ft;
        F[j] -= c.f;
        T[j] -= c.rolling_torque + pj.r * c.n_x_ft;
      }
      F[i] += fi;
      T[i] += ti;
    }
  };

  // Batched: a first pass over the rows finds the touching pairs (and the bridges across a gap)
  // and gathers what their laws read into a batch; evaluate_batch runs the laws for the whole
  // batch in SIMD lanes; a last pass adds the forces in the order of the reference loop, so the
  // sums are formed in the same order.
  auto pairs_batched = [&, off, part, pos, act, hist, tab, n_mat, box](
                           std::size_t begin, std::size_t end, Vec3* __restrict F,
                           Vec3* __restrict T, std::vector<ContactForce>* rec, ContactBatch& b) {
    // Locals, not the closure's copies: the byte-sized stores (flags) could alias those and
    // force reloads on every pair.
    const std::uint32_t* const offs = off;
    const std::uint32_t* const parts = part;
    const Packed* const packed = pos;
    std::uint8_t* const active = act;
    ContactHistory* const histories = hist;
    const PairParams* const table = tab;
    const int n_mats = n_mat;
    const Box bx = box;
    const Vec3* const vel = v;
    const Vec3* const omega = w;
    const int* const mats = mat;
    const bool uniform = n_mats == 1;
    struct RowSums {
      std::size_t row;  // the row whose sums fi, ti are being formed
      Vec3 fi, ti;
    } sums{begin, {}, {}};
    auto drain = [&b, &sums, table, dt, x, histories, F, T, rec, uniform, own_lo](int count) {
      b.n = count;
      if (uniform) evaluate_batch<Model::rolling, Model::capillary, true>(b, table, dt);
      else evaluate_batch<Model::rolling, Model::capillary, false>(b, table, dt);
      for (int l = 0; l < count; ++l) {
        if (!b.redo[l]) continue;
        if constexpr (Model::capillary) {
          if (b.gap[l]) continue;
        }
        // The spring turned too far for the series rotation: the scalar laws, from the inputs.
        const double rsum = b.ri[l] + b.rj[l];
        const Vec3 d{b.dx[l], b.dy[l], b.dz[l]};
        const double dist = std::sqrt(norm2(d));
        const double inv = 1.0 / (dist * rsum);
        const Vec3 nv = (inv * rsum) * d;
        const double xi = rsum - dist;
        const double li = b.ri[l] - 0.5 * xi, lj = b.rj[l] - 0.5 * xi;
        const Vec3 wi{b.wix[l], b.wiy[l], b.wiz[l]}, wj{b.wjx[l], b.wjy[l], b.wjz[l]};
        ContactHistory h{{b.ftx[l], b.fty[l], b.ftz[l]}, {b.xrx[l], b.xry[l], b.xrz[l]}, 0, 1};
        const Contact c = touching<Model>(
            table[b.param[l]], h, nv, Vec3{b.vx[l], b.vy[l], b.vz[l]} - cross(li * wi + lj * wj, nv),
            wi - wj, xi, b.ri[l] * b.rj[l] * dist * inv, dt);
        b.fx[l] = c.f.x, b.fy[l] = c.f.y, b.fz[l] = c.f.z;
        const Vec3 t_i = c.rolling_torque - b.ri[l] * c.n_x_ft;
        const Vec3 t_j = c.rolling_torque + b.rj[l] * c.n_x_ft;
        b.tix[l] = t_i.x, b.tiy[l] = t_i.y, b.tiz[l] = t_i.z;
        b.tjx[l] = t_j.x, b.tjy[l] = t_j.y, b.tjz[l] = t_j.z;
        b.ftx_out[l] = h.ft.x, b.fty_out[l] = h.ft.y, b.ftz_out[l] = h.ft.z;
        b.xrx_out[l] = h.xr.x, b.xry_out[l] = h.xr.y, b.xrz_out[l] = h.xr.z;
      }
      std::size_t row = sums.row;
      Vec3 fi = sums.fi, ti = sums.ti;
      for (int l = 0; l < count; ++l) {
        const std::size_t i = b.row[l];
        if (i != row) {
          F[row] += fi;
          T[row] += ti;
          fi = ti = Vec3{};
          row = i;
        }
        const std::uint32_t j = b.partner[l];
        if constexpr (Model::capillary) {  // a dry batch holds no bridges across a gap
          if (b.gap[l]) {
            const Vec3 f{b.gfx[l], b.gfy[l], b.gfz[l]};
            fi += f;
            F[j] -= f;
            if (rec && i >= own_lo) rec->push_back({x[i], x[i] - Vec3{b.dx[l], b.dy[l], b.dz[l]}, f});
            continue;
          }
        }
        const Vec3 f{b.fx[l], b.fy[l], b.fz[l]};
        fi += f;
        if (rec && i >= own_lo) rec->push_back({x[i], x[i] - Vec3{b.dx[l], b.dy[l], b.dz[l]}, f});
        ti += Vec3{b.tix[l], b.tiy[l], b.tiz[l]};
        const Vec3 tj{b.tjx[l], b.tjy[l], b.tjz[l]};
        F[j] -= f;
        T[j] -= tj;
        ContactHistory& h = histories[b.slot[l]];
        h.ft = {b.ftx_out[l], b.fty_out[l], b.ftz_out[l]};
        if constexpr (Model::rolling) h.xr = {b.xrx_out[l], b.xry_out[l], b.xrz_out[l]};
      }
      sums = {row, fi, ti};
    };
    // A row's pairs in pieces: first the slots of the pairs that touch or have history, without
    // branches (about half of the listed pairs touch, a branch on it is a coin toss), then those.
    constexpr std::uint32_t kPiece = 64;
    std::uint32_t cand[kPiece];
    int nb = 0;
    for (std::size_t i = begin; i < end; ++i) {
      const Packed pi = packed[i];
      const double ri = pi.r;
      const int mi = mats[i];
      const Vec3 vi = vel[i], wi = omega[i];
      const std::uint32_t k_end = offs[i + 1];
      for (std::uint32_t k0 = offs[i]; k0 < k_end; k0 += kPiece) {
        const std::uint32_t k1 = std::min(k_end, k0 + kPiece);
        int m = 0;
        for (std::uint32_t k = k0; k < k1; ++k) {
          const Packed pj = packed[parts[k]];
          const Vec3 d = bx.min_image({pi.x - pj.x, pi.y - pj.y, pi.z - pj.z});
          const double rsum = ri + pj.r;
          cand[m] = k;
          m += (norm2(d) < rsum * rsum) | active[k];
        }
        for (int c = 0; c < m; ++c) {
          const std::uint32_t k = cand[c];
          const std::uint32_t j = parts[k];
          const Packed pj = packed[j];
          const Vec3 d = bx.min_image({pi.x - pj.x, pi.y - pj.y, pi.z - pj.z});
          const double r2 = norm2(d);
          const double rsum = ri + pj.r;
          const int p = mi * n_mats + mats[j];
          std::uint8_t gap = 0;
          Vec3 f_gap;
          ContactHistory& h = histories[k];
          if (r2 >= rsum * rsum) {
            // Apart with history: only a bridge formed earlier acts, until it ruptures.
            if (h.touching) h = ContactHistory{Vec3{}, Vec3{}, h.bridge, 0};
            active[k] = h.bridge;
            if constexpr (!Model::capillary) continue;
            if (!h.bridge) continue;
            const double dist = std::sqrt(r2);
            f_gap = bridge_across_gap(table[p], h, dist - rsum, ri * pj.r / rsum, (1.0 / dist) * d);
            active[k] = h.bridge;
            gap = 1;
          } else {
            active[k] = 1;
            h.touching = 1;
            if constexpr (Model::capillary) {
              if (table[p].bridges()) h.bridge = 1;
            }
          }
          const int l = nb++;
          const Vec3 vj = vel[j], wj = omega[j];
          b.dx[l] = d.x, b.dy[l] = d.y, b.dz[l] = d.z;
          b.ri[l] = ri, b.rj[l] = pj.r;
          b.vx[l] = vi.x - vj.x, b.vy[l] = vi.y - vj.y, b.vz[l] = vi.z - vj.z;
          b.wix[l] = wi.x, b.wiy[l] = wi.y, b.wiz[l] = wi.z;
          b.wjx[l] = wj.x, b.wjy[l] = wj.y, b.wjz[l] = wj.z;
          b.ftx[l] = h.ft.x, b.fty[l] = h.ft.y, b.ftz[l] = h.ft.z;
          if constexpr (Model::rolling) b.xrx[l] = h.xr.x, b.xry[l] = h.xr.y, b.xrz[l] = h.xr.z;
          b.row[l] = static_cast<std::uint32_t>(i);
          b.partner[l] = j;
          b.slot[l] = k;
          b.param[l] = static_cast<std::uint32_t>(p);
          if constexpr (Model::capillary) {
            b.gap[l] = gap;
            b.gfx[l] = f_gap.x, b.gfy[l] = f_gap.y, b.gfz[l] = f_gap.z;
          }
          if (nb == ContactBatch::kCapacity) {
            drain(nb);
            nb = 0;
          }
        }
      }
    }
    drain(nb);
    // The last row's sums. An empty range (no particles, or a thread's domain without any when
    // there are more threads than particles) has no row to add them to.
    if (begin < end) {
      F[sums.row] += sums.fi;
      T[sums.row] += sums.ti;
    }
  };

  // Walls: the same laws with R* = R_i, m* = m_i, lever 2R for rolling, R_eff = 2R, for the
  // particles of [begin, end) that can reach each wall.
  auto walls = [&](std::size_t begin, std::size_t end, Vec3* __restrict F, Vec3* __restrict T,
                   Vec3* __restrict WF, std::vector<ContactForce>* rec) {
    // Locals, as in the pair loop: the stores to F and T could alias the captured variables.
    const Vec3* const px = x;
    const Vec3* const pv = v;
    const Vec3* const pw = w;
    const double* const pr = r;
    const int* const pmat = mat;
    const double step_dt = dt;
    const std::size_t stride = a.wall_stride;
    const Wall* const wall_list = walls_.data();
    const std::size_t n_walls = walls_.size();
    const std::vector<std::uint32_t>* const candidates = a.wall_cand;
    ContactHistory* const wall_history = a.wall_hist;
    for (std::size_t wi = 0; wi < n_walls; ++wi) {
      const Wall& wall = wall_list[wi];
      const auto& cand = candidates[wi];
      Vec3 on_wall;
      for (auto c = std::lower_bound(cand.begin(), cand.end(), static_cast<std::uint32_t>(begin));
           c != cand.end() && *c < end; ++c) {
        const std::size_t i = *c;
        const double ri = pr[i];
        const PairParams& pp = wall.params[pmat[i]];
        ContactHistory& h = wall_history[wi * stride + (i - own_lo)];
        if (!wall.acts_on(px[i])) {
          if (h.touching || h.bridge) h = ContactHistory{};
          continue;
        }
        const Vec3& nv = wall.normal;
        const double xi = ri - dot(px[i] - wall.point, nv);
        if (xi <= 0) {
          if (h.touching) h = ContactHistory{Vec3{}, Vec3{}, h.bridge, 0};
          if constexpr (Model::capillary) {
            if (h.bridge) {
              const Vec3 f = bridge_across_gap(pp, h, -xi, ri, nv);
              F[i] += f;
              on_wall -= f;
              if (rec) rec->push_back({px[i], px[i] - (ri - xi) * nv, f});
            }
          }
          continue;
        }
        const Contact ct = touching<Model>(pp, h, nv,
                                           pv[i] - wall.velocity - (ri - 0.5 * xi) * cross(pw[i], nv),
                                           pw[i], xi, ri, step_dt);
        F[i] += ct.f;
        on_wall -= ct.f;
        if (rec) rec->push_back({px[i], px[i] - (ri - xi) * nv, ct.f});
        T[i] += ct.rolling_torque - ri * ct.n_x_ft;
      }
      WF[wi] += on_wall;
    }
  };

  std::fill(a.F, a.F + a.rows, Vec3{});
  std::fill(a.T, a.T + a.rows, Vec3{});
  if (reference_kernel_) pairs_reference(0, a.rows, a.F, a.T, records);
  else pairs_batched(0, a.rows, a.F, a.T, records, batch);
  walls(a.own_lo, a.own_hi, a.F, a.T, wall_sums, records);
}

template <class Model>
void System::force_loop(bool kick) {
  const std::size_t n = p_.size();
  const LoopArrays a{nlist_.offset.data(), nlist_.partner.data(), pos_.data(), active_.data(),
                     hist_.data(), p_.x.data(), p_.v.data(), p_.w.data(), p_.r.data(),
                     p_.material.data(), p_.f.data(), p_.t.data(), n, 0, n,
                     wall_candidates_.data(), wall_hist_.data(), n};
  std::fill(wall_force_.begin(), wall_force_.end(), Vec3{});
  records_.clear();
  batch_.resize(1);
  forces<Model>(a, batch_[0], record_ ? &records_ : nullptr, wall_force_.data());
  const double h = 0.5 * dt_;
  for (std::size_t i = 0; i < n; ++i) {
    p_.f[i] += p_.m[i] * gravity_;
    if (kick && !p_.fixed[i]) {
      p_.v[i] += (h * p_.inv_m[i]) * p_.f[i];
      p_.w[i] += (h * p_.inv_i[i]) * p_.t[i];
    }
  }
}

template <class Model>
void System::force_loop_domains() {
  synced_ = false;
  const int nt = threads_;
  const bool record = record_;
#pragma omp parallel num_threads(nt)
  for_each_share(domains_.size(), [&](std::size_t dom) {
      Domain& d = domains_[dom];
      Particles& q = d.p;
      const std::size_t lo = d.lo, hi = d.lo + (d.end - d.begin);
      const LoopArrays a{d.offset.data(), d.partner.data(), d.pos.data(), d.active.data(),
                         d.hist.data(), q.x.data(), q.v.data(), q.w.data(), q.r.data(),
                         q.material.data(), q.f.data(), q.t.data(), q.size(), lo, hi,
                         d.wall_candidates.data(), d.wall_hist.data(), hi - lo};
      std::fill(d.wf.begin(), d.wf.end(), Vec3{});
      d.records.clear();
      forces<Model>(a, d.batch, record ? &d.records : nullptr, d.wf.data());
  });
  // Gravity and the second half-kick are left to the next step's first pass over the particles
  // (or to gather_domains()), which saves a pass over them.
  kick_pending_ = true;
  pending_h_ = 0.5 * dt_;
  std::fill(wall_force_.begin(), wall_force_.end(), Vec3{});
  records_.clear();
  for (const Domain& d : domains_) {
    for (std::size_t wi = 0; wi < wall_force_.size(); ++wi) wall_force_[wi] += d.wf[wi];
    if (record_) records_.insert(records_.end(), d.records.begin(), d.records.end());
  }
}

void System::split_domains() {
  const std::size_t n = p_.size(), nw = walls_.size();
  const auto nt = static_cast<std::size_t>(threads_);
  domains_.resize(nt);
  const std::uint32_t* off = nlist_.offset.data();
  const std::uint32_t* part = nlist_.partner.data();
  // Equal numbers of particles. (Equal shares of listed pairs plus a per-particle cost were
  // measured no faster.) The results do not depend on where the cuts fall.
  std::vector<std::size_t> cut(nt + 1);
  for (std::size_t t = 0; t <= nt; ++t) cut[t] = n * t / nt;
  // In four passes, each over the domains in parallel: the local copies; where
  // each ghost is owned; what each domain exports; where in the owner's exports each ghost is.
  auto build_local = [&](std::size_t tid) {
    Domain& d = domains_[tid];
    d.begin = cut[tid];
    d.end = cut[tid + 1];
    const std::size_t b = d.begin, e = d.end, n_own = e - b;
    // Ghosts: the rows below begin that have a partner here, and the partners of these rows
    // from end on (a pair's row is its smaller index, so no other particle is reached).
    std::vector<std::uint32_t> below, above;
    for (std::size_t i = 0; i < b; ++i)
      for (std::uint32_t k = off[i]; k < off[i + 1]; ++k)
        if (part[k] >= b && part[k] < e) {
          below.push_back(static_cast<std::uint32_t>(i));
          break;
        }
    for (std::size_t i = b; i < e; ++i)
      for (std::uint32_t k = off[i]; k < off[i + 1]; ++k)
        if (part[k] >= e) above.push_back(part[k]);
    std::sort(above.begin(), above.end());
    above.erase(std::unique(above.begin(), above.end()), above.end());
    d.lo = below.size();
    const std::size_t lo = d.lo, hi = lo + n_own;
    d.global = below;
    for (std::size_t i = b; i < e; ++i) d.global.push_back(static_cast<std::uint32_t>(i));
    d.global.insert(d.global.end(), above.begin(), above.end());
    auto local = [&](std::uint32_t j) -> std::uint32_t {
      if (j >= b && j < e) return static_cast<std::uint32_t>(lo + j - b);
      return static_cast<std::uint32_t>(
          hi + (std::lower_bound(above.begin(), above.end(), j) - above.begin()));
    };
    const std::size_t nl = d.global.size();
    d.p.assign_selection(p_, d.global);
    d.pos.resize(nl);
    for (std::size_t l = 0; l < nl; ++l)
      d.pos[l] = {d.p.x[l].x, d.p.x[l].y, d.p.x[l].z, d.p.r[l]};
    d.offset.assign(nl + 1, 0);
    d.partner.clear();
    d.hist.clear();
    d.active.clear();
    for (std::size_t l = 0; l < nl; ++l) {
      const std::uint32_t i = d.global[l];
      if (l < hi)
        for (std::uint32_t k = off[i]; k < off[i + 1]; ++k) {
          const std::uint32_t j = part[k];
          if (l < lo && (j < b || j >= e)) continue;  // a ghost row: only its pairs with owned
          d.partner.push_back(local(j));
          d.hist.push_back(hist_[k]);
          d.active.push_back(active_[k]);
        }
      d.offset[l + 1] = static_cast<std::uint32_t>(d.partner.size());
    }
    d.wall_candidates.assign(nw, {});
    d.wall_hist.resize(nw * n_own);
    for (std::size_t w = 0; w < nw; ++w) {
      for (const std::uint32_t i : wall_candidates_[w])
        if (i >= b && i < e) d.wall_candidates[w].push_back(static_cast<std::uint32_t>(lo + i - b));
      std::copy(wall_hist_.begin() + static_cast<std::ptrdiff_t>(w * n + b),
                wall_hist_.begin() + static_cast<std::ptrdiff_t>(w * n + e),
                d.wall_hist.begin() + static_cast<std::ptrdiff_t>(w * n_own));
    }
    d.wf.assign(nw, Vec3{});
  };
  auto find_owners = [&](std::size_t tid) {
    // Where each ghost's state is computed: its owner's domain.
    Domain& d = domains_[tid];
    const std::size_t lo = d.lo, hi = d.lo + (d.end - d.begin), nl = d.global.size();
    d.ghosts.clear();
    for (std::size_t l = 0; l < nl; ++l) {
      if (l >= lo && l < hi) continue;
      const std::uint32_t i = d.global[l];
      const auto o = static_cast<std::size_t>(std::upper_bound(cut.begin(), cut.end(), i) - cut.begin() - 1);
      d.ghosts.push_back({static_cast<std::uint32_t>(l), static_cast<std::uint32_t>(o),
                          static_cast<std::uint32_t>(domains_[o].lo + i - domains_[o].begin)});
    }
  };
  auto find_exports = [&](std::size_t tid) {
    Domain& d = domains_[tid];
    // What this domain exports: its particles that are ghosts elsewhere, written to `out` after
    // each drift, so the other threads read that compact buffer and not the lines this thread
    // works on.
    d.exports.clear();
    for (const Domain& other : domains_)
      for (const GhostSource& g : other.ghosts)
        if (g.domain == tid) d.exports.push_back(g.src);
    std::sort(d.exports.begin(), d.exports.end());
    d.exports.erase(std::unique(d.exports.begin(), d.exports.end()), d.exports.end());
    d.out.resize(d.exports.size());
  };
  auto point_ghosts = [&](std::size_t tid) {
    Domain& d = domains_[tid];
    for (GhostSource& g : d.ghosts) {
      const auto& ex = domains_[g.domain].exports;
      g.src = static_cast<std::uint32_t>(std::lower_bound(ex.begin(), ex.end(), g.src) - ex.begin());
    }
  };
#pragma omp parallel num_threads(threads_)
  {
    for_each_share(nt, build_local);
#pragma omp barrier
    for_each_share(nt, find_owners);
#pragma omp barrier
    for_each_share(nt, find_exports);
#pragma omp barrier
    for_each_share(nt, point_ghosts);
  }
  domains_live_ = true;
  synced_ = true;
  kick_pending_ = false;
}

void System::gather_domains() {
  const std::size_t n = p_.size(), nw = walls_.size();
#pragma omp parallel num_threads(threads_)
  for_each_share(domains_.size(), [&](std::size_t dom) {
      const Domain& d = domains_[dom];
      const std::size_t b = d.begin, e = d.end, n_own = e - b;
      const bool pending = kick_pending_;
      for (std::size_t i = b; i < e; ++i) {
        const std::size_t l = d.lo + i - b;
        p_.x[i] = d.p.x[l];
        p_.v[i] = d.p.v[l];
        p_.w[i] = d.p.w[l];
        p_.f[i] = d.p.f[l];
        p_.t[i] = d.p.t[l];
        if (pending) {  // as the next step will do it
          p_.f[i] += p_.m[i] * gravity_;
          if (!p_.fixed[i]) {
            p_.v[i] += (pending_h_ * p_.inv_m[i]) * p_.f[i];
            p_.w[i] += (pending_h_ * p_.inv_i[i]) * p_.t[i];
          }
        }
      }
      // The owned rows hold all their pairs, in the global order.
      const std::uint32_t k0 = d.offset[d.lo], k1 = d.offset[d.lo + n_own];
      std::copy(d.hist.begin() + k0, d.hist.begin() + k1, hist_.begin() + nlist_.offset[b]);
      std::copy(d.active.begin() + k0, d.active.begin() + k1, active_.begin() + nlist_.offset[b]);
      for (std::size_t w = 0; w < nw; ++w)
        std::copy(d.wall_hist.begin() + static_cast<std::ptrdiff_t>(w * n_own),
                  d.wall_hist.begin() + static_cast<std::ptrdiff_t>((w + 1) * n_own),
                  wall_hist_.begin() + static_cast<std::ptrdiff_t>(w * n + b));
  });
  synced_ = true;
}

void System::step_domains() {
  if (!domains_live_) {
    if (!nlist_.built_for(p_.size())) rebuild_neighbors();
    split_domains();
  }
  synced_ = false;  // from the first half-kick on, the domains are ahead of p_
  const double h = 0.5 * dt_, dt = dt_;
  const bool pending = kick_pending_;
  const double hp = pending_h_;
  const Vec3 g = gravity_;
  const bool periodic = box_.any_periodic();
  const Box box = box_;
  const NeighborList& nl = nlist_;
  bool moved = false;
#pragma omp parallel num_threads(threads_) reduction(|| : moved)
  {
    for_each_share(domains_.size(), [&](std::size_t dom) {
      Domain& d = domains_[dom];
      Particles& q = d.p;
      Vec3* __restrict x = q.x.data();
      Vec3* __restrict v = q.v.data();
      Vec3* __restrict w = q.w.data();
      Packed* __restrict pos = d.pos.data();
      const std::size_t lo = d.lo, hi = d.lo + (d.end - d.begin), b = d.begin;
      Vec3* __restrict f = q.f.data();
      const Vec3* t = q.t.data();
      for (std::size_t i = lo; i < hi; ++i) {
        if (pending) {  // the last step's end: gravity and its second half-kick
          f[i] += q.m[i] * g;
          if (!q.fixed[i]) {
            v[i] += (hp * q.inv_m[i]) * f[i];
            w[i] += (hp * q.inv_i[i]) * t[i];
          }
        }
        if (!q.fixed[i]) {
          v[i] += (h * q.inv_m[i]) * f[i];
          w[i] += (h * q.inv_i[i]) * t[i];
        }
        Vec3 xi = x[i] + dt * v[i];
        if (periodic) box.wrap(xi);
        x[i] = xi;
        pos[i] = {xi.x, xi.y, xi.z, q.r[i]};
        moved = moved || nl.moved_too_far(b + i - lo, xi, box);
      }
      for (std::size_t k = 0; k < d.exports.size(); ++k) {
        const std::uint32_t i = d.exports[k];
        d.out[k] = {x[i], v[i], w[i]};
      }
    });
#pragma omp barrier
    for_each_share(domains_.size(), [&](std::size_t dom) {
      Domain& d = domains_[dom];
      Particles& q = d.p;
      for (const GhostSource& s : d.ghosts) {
        const GhostState& o = domains_[s.domain].out[s.src];
        q.x[s.local] = o.x;
        q.v[s.local] = o.v;
        q.w[s.local] = o.w;
        d.pos[s.local] = {o.x.x, o.x.y, o.x.z, q.r[s.local]};
      }
    });
  }
  kick_pending_ = false;
  ++steps_;
  time_ = static_cast<double>(steps_) * dt_;
  for (auto& wl : walls_) wl.point += dt_ * wl.velocity;
  if (moved) {
    gather_domains();
    rebuild_neighbors();
    split_domains();
  }
  std::visit([this](auto model) { force_loop_domains<decltype(model)>(); }, model_);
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

// ---------------------------------------------------------------------------------------------
// Checkpoint and restart

namespace {

void put_history(StateArchive& ar, const std::string& name, const std::vector<ContactHistory>& h) {
  std::vector<Vec3> ft(h.size()), xr(h.size());
  std::vector<std::uint8_t> bridge(h.size()), touching(h.size());
  for (std::size_t k = 0; k < h.size(); ++k) {
    ft[k] = h[k].ft;
    xr[k] = h[k].xr;
    bridge[k] = h[k].bridge;
    touching[k] = h[k].touching;
  }
  ar.put(name + "ft", ft);
  ar.put(name + "xr", xr);
  ar.put_ints(name + "bridge", bridge);
  ar.put_ints(name + "touching", touching);
}

struct Restorer {
  const StateArchive& ar;
  const std::string& prefix;

  std::runtime_error error(const std::string& what) const {
    return std::runtime_error("checkpoint " + prefix + ": " + what);
  }
  const std::vector<double>& sized(const std::string& name, std::size_t size) const {
    const auto& d = ar.get(prefix + name);
    if (d.size() != size)
      throw error(
          fmt::format("entry {} has {} values where this system needs {}", name, d.size(), size));
    return d;
  }
  std::vector<double> doubles(const std::string& name, std::size_t size) const {
    return sized(name, size);
  }
  std::vector<Vec3> vec3s(const std::string& name, std::size_t size) const {
    sized(name, 3 * size);
    return ar.vec3s(prefix + name);
  }
  // Integers stored as doubles, refused unless integral and within [lo, hi].
  template <class Int>
  std::vector<Int> ints(const std::string& name, std::size_t size, double lo, double hi) const {
    const auto& d = sized(name, size);
    std::vector<Int> out(size);
    for (std::size_t k = 0; k < size; ++k) {
      if (!(d[k] >= lo && d[k] <= hi) || d[k] != std::floor(d[k]))
        throw error(
            fmt::format("entry {} holds {:g}, not an integer in [{:g}, {:g}]", name, d[k], lo, hi));
      out[k] = static_cast<Int>(d[k]);
    }
    return out;
  }
  std::vector<ContactHistory> history(const std::string& name, std::size_t size) const {
    const std::vector<Vec3> ft = vec3s(name + "ft", size), xr = vec3s(name + "xr", size);
    const auto bridge = ints<std::uint8_t>(name + "bridge", size, 0, 1);
    const auto touching = ints<std::uint8_t>(name + "touching", size, 0, 1);
    std::vector<ContactHistory> h(size);
    for (std::size_t k = 0; k < size; ++k) h[k] = {ft[k], xr[k], bridge[k], touching[k]};
    return h;
  }
};

}  // namespace

void System::save_state(StateArchive& ar, const std::string& prefix) const {
  sync();
  const std::string pp = prefix + "particles/";
  ar.put(pp + "count", static_cast<double>(p_.size()));
  ar.put(pp + "x", p_.x);
  ar.put(pp + "v", p_.v);
  ar.put(pp + "w", p_.w);
  ar.put(pp + "f", p_.f);
  ar.put(pp + "t", p_.t);
  ar.put(pp + "r", p_.r);
  ar.put(pp + "m", p_.m);
  ar.put(pp + "inv_m", p_.inv_m);
  ar.put(pp + "inv_i", p_.inv_i);
  ar.put_ints(pp + "material", p_.material);
  ar.put_ints(pp + "fixed", p_.fixed);
  ar.put_ints(pp + "id", p_.id);

  ar.put(prefix + "time", time_);
  ar.put(prefix + "steps", static_cast<double>(steps_));
  ar.put(prefix + "dt", dt_);
  ar.put(prefix + "threads", static_cast<double>(threads_));
  ar.put(prefix + "skin", skin_);
  ar.put(prefix + "reach", reach_);
  ar.put(prefix + "sort", sort_ ? 1.0 : 0.0);

  const std::string pw = prefix + "walls/";
  std::vector<Vec3> point, normal, velocity;
  for (const Wall& w : walls_) {
    point.push_back(w.point);
    normal.push_back(w.normal);
    velocity.push_back(w.velocity);
  }
  ar.put(pw + "count", static_cast<double>(walls_.size()));
  ar.put(pw + "point", point);
  ar.put(pw + "normal", normal);
  ar.put(pw + "velocity", velocity);
  ar.put(pw + "force", wall_force_);
  // The candidate lists date from the last rebuild, not from the current positions.
  std::vector<std::uint32_t> cand_offset{0}, cand;
  for (const auto& c : wall_candidates_) {
    cand.insert(cand.end(), c.begin(), c.end());
    cand_offset.push_back(static_cast<std::uint32_t>(cand.size()));
  }
  ar.put_ints(pw + "candidate_offset", cand_offset);
  ar.put_ints(pw + "candidates", cand);
  put_history(ar, pw + "history/", wall_hist_);

  nlist_.save_state(ar, prefix + "neighbors/");
  put_history(ar, prefix + "pairs/history/", hist_);
  ar.put_ints(prefix + "pairs/active", active_);
}

int System::saved_threads(const StateArchive& ar, const std::string& prefix) {
  return static_cast<int>(ar.scalar(prefix + "threads"));
}

void System::restore_state(const StateArchive& ar, const std::string& prefix) {
  // Everything is read and checked into locals first, so a refused checkpoint leaves the system
  // as it was.
  const Restorer in{ar, prefix};
  const std::size_t n = p_.size(), nw = walls_.size();
  const double saved_n = ar.scalar(prefix + "particles/count");
  const double saved_nw = ar.scalar(prefix + "walls/count");
  if (saved_n != static_cast<double>(n) || saved_nw != static_cast<double>(nw))
    throw in.error(
        fmt::format("it holds {:g} particles and {:g} walls, this scene has {} and {}: "
                    "a checkpoint of another scene",
                    saved_n, saved_nw, n, nw));

  const std::string pp = "particles/";
  Particles q;
  q.x = in.vec3s(pp + "x", n);
  q.v = in.vec3s(pp + "v", n);
  q.w = in.vec3s(pp + "w", n);
  q.f = in.vec3s(pp + "f", n);
  q.t = in.vec3s(pp + "t", n);
  q.r = in.doubles(pp + "r", n);
  q.m = in.doubles(pp + "m", n);
  q.inv_m = in.doubles(pp + "inv_m", n);
  q.inv_i = in.doubles(pp + "inv_i", n);
  q.material = in.ints<int>(pp + "material", n, 0, table_.n - 1);
  q.fixed = in.ints<std::uint8_t>(pp + "fixed", n, 0, 1);
  q.id = in.ints<std::int64_t>(pp + "id", n, -9007199254740992.0, 9007199254740992.0);
  // The same particles as this scene's, in whatever order the saved run had sorted them.
  std::vector<std::uint8_t> seen(n, 0);
  for (std::size_t k = 0; k < n; ++k) {
    const int i = index_of(q.id[k]);
    if (i < 0 || seen[i])
      throw in.error(fmt::format("particle id {} is {} this scene: a checkpoint of another scene",
                                 q.id[k], i < 0 ? "not in" : "twice in"));
    seen[i] = 1;
    if (q.r[k] != p_.r[i] || q.m[k] != p_.m[i] || q.material[k] != p_.material[i] ||
        q.fixed[k] != p_.fixed[i])
      throw in.error(
          fmt::format("particle id {} differs from this scene's in radius, mass, "
                      "material or fixedness: a checkpoint of another scene",
                      q.id[k]));
  }

  // Derived from the scene; they decide when the list is rebuilt and what it holds.
  if (ar.scalar(prefix + "skin") != skin_ || ar.scalar(prefix + "reach") != reach_ ||
      ar.scalar(prefix + "sort") != (sort_ ? 1.0 : 0.0))
    throw in.error(
        "its skin, interaction range or sorting differ from this scene's: a checkpoint "
        "of another scene");

  const double time = ar.scalar(prefix + "time"), dt = ar.scalar(prefix + "dt");
  const auto steps = in.ints<long>("steps", 1, 0, 9007199254740992.0)[0];

  const std::string pw = "walls/";
  const std::vector<Vec3> point = in.vec3s(pw + "point", nw), normal = in.vec3s(pw + "normal", nw);
  const std::vector<Vec3> velocity = in.vec3s(pw + "velocity", nw);
  for (std::size_t w = 0; w < nw; ++w)
    if (normal[w] != walls_[w].normal)
      throw in.error(fmt::format("wall {} has another normal in this scene: a checkpoint of "
                                 "another scene", w));
  std::vector<Vec3> wall_force = in.vec3s(pw + "force", nw);
  const auto cand_offset =
      in.ints<std::uint32_t>(pw + "candidate_offset", nw + 1, 0, static_cast<double>(nw * n));
  const auto cand_all =
      in.ints<std::uint32_t>(pw + "candidates", cand_offset[nw], 0, n ? n - 1.0 : 0.0);
  if (cand_offset[0] != 0 || !std::is_sorted(cand_offset.begin(), cand_offset.end()))
    throw in.error("wall candidate offsets do not ascend from 0");
  std::vector<std::vector<std::uint32_t>> candidates(nw);
  for (std::size_t w = 0; w < nw; ++w) {
    candidates[w].assign(cand_all.begin() + cand_offset[w], cand_all.begin() + cand_offset[w + 1]);
    // The force loop finds each thread's rows in these lists by binary search.
    if (!std::is_sorted(candidates[w].begin(), candidates[w].end()))
      throw in.error(fmt::format("the candidate list of wall {} is not ascending", w));
  }
  std::vector<ContactHistory> wall_hist = in.history(pw + "history/", nw * n);

  NeighborList nl;
  nl.restore_state(ar, prefix + "neighbors/");
  if (nl.size() != n) throw in.error("the neighbour list is not of this scene's particles");
  std::vector<ContactHistory> hist = in.history("pairs/history/", nl.pairs());
  std::vector<std::uint8_t> active = in.ints<std::uint8_t>("pairs/active", nl.pairs(), 0, 1);

  p_ = std::move(q);
  time_ = time;
  steps_ = steps;
  dt_ = dt;
  for (std::size_t w = 0; w < nw; ++w) {
    walls_[w].point = point[w];
    walls_[w].velocity = velocity[w];
  }
  wall_force_ = std::move(wall_force);
  wall_candidates_ = std::move(candidates);
  wall_hist_ = std::move(wall_hist);
  nlist_ = std::move(nl);
  hist_ = std::move(hist);
  active_ = std::move(active);
  for (std::size_t i = 0; i < n; ++i) index_of_id_[p_.id[i] - id_base_] = static_cast<int>(i);
  refresh_packed_positions();
  records_.clear();
  domains_live_ = false;  // split again from the restored state at the next step
  synced_ = true;
  kick_pending_ = false;
}

}  // namespace wetdem

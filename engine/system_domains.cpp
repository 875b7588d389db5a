// System's threaded step: one domain per thread (see System::Domain in system.hpp).
#include <omp.h>

#include <algorithm>

#include "engine/integrator.hpp"
#include "engine/pair_loop.hpp"
#include "engine/parallel.hpp"
#include "engine/system.hpp"

namespace wetdem {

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
      const LoopArrays a{d.offset.data(), d.partner.data(), d.row.data(), d.pos.data(), d.active.data(),
                         d.hist.data(), q.x.data(), q.v.data(), q.w.data(), q.r.data(),
                         q.material.data(), q.f.data(), q.t.data(), q.size(), lo, hi,
                         d.wall_candidates.data(), d.wall_hist.data(), hi - lo};
      std::fill(d.wf.begin(), d.wf.end(), Vec3{});
      d.records.clear();
      contact_loop<Model>({a, table_, box_, dt_, walls_, reference_kernel_}, d.batch,
                            record ? &d.records : nullptr, d.wf.data());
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
  // Equal numbers of particles. The results do not depend on where the cuts fall.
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
    rows_of_slots(d.offset, d.row);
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
        if (pending)  // as the next step will do it
          end_step(p_.f[i], p_.v[i], p_.w[i], p_.t[i], p_.m[i], gravity_, !p_.fixed[i], pending_h_,
                   p_.inv_m[i], p_.inv_i[i]);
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
  double far = 0;  // the largest squared displacement since the list was built
#pragma omp parallel num_threads(threads_) reduction(max : far)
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
        // With `pending`, the last step's end first: gravity and its second half-kick.
        start_step(f[i], v[i], w[i], t[i], q.m[i], g, !q.fixed[i], pending, hp, h, q.inv_m[i],
                   q.inv_i[i]);
        const Vec3 xi = drift(x[i], v[i], dt, box, periodic);
        x[i].x = xi.x, x[i].y = xi.y, x[i].z = xi.z;
        pos[i].x = xi.x, pos[i].y = xi.y, pos[i].z = xi.z, pos[i].r = q.r[i];
        far = std::max(far, nl.displacement2(b + i - lo, xi, box));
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
  if (nl.too_far(far)) {
    gather_domains();
    rebuild_neighbors();
    split_domains();
  }
  std::visit([this](auto model) { force_loop_domains<decltype(model)>(); }, model_);
}

}  // namespace wetdem

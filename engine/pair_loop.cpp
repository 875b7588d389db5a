#include "engine/pair_loop.hpp"

#include <algorithm>
#include <cmath>

#include "engine/contact/model.hpp"

namespace wetdem {

namespace {

// The reference: one contact at a time, each law evaluated where the pair is met.
template <class Model>
void pairs_reference(const PairLoop& c, std::size_t begin, std::size_t end, Vec3* __restrict F,
                     Vec3* __restrict T, std::vector<ContactRecord>* records_on) {
  const LoopArrays& a = c.a;
  const Vec3* x = a.x;
  const Vec3* v = a.v;
  const Vec3* w = a.w;
  const double* r = a.r;
  const int* mat = a.mat;
  const double dt = c.dt;
  const std::size_t own_lo = a.own_lo;  // rows below it are ghosts': not recorded
  // Everything the loop reads goes through local pointers: its stores (forces, the byte-sized
  // active flags) could otherwise alias the members and force reloads on every pair.
  const std::uint32_t* off = a.off;
  const std::uint32_t* part = a.part;
  const PackedParticle* pos = a.pos;
  std::uint8_t* act = a.act;
  ContactHistory* hist = a.hist;
  const PairParams* tab = c.table.params.data();
  const int n_mat = c.table.n;
  const Box box = c.box;
  (void)r;
  for (std::size_t i = begin; i < end; ++i) {
    std::vector<ContactRecord>* rec = i >= own_lo ? records_on : nullptr;
    const PackedParticle pi = pos[i];
    const double ri = pi.r;
    const int mi = mat[i];
    const Vec3 vi = v[i], wi = w[i];
    Vec3 fi, ti;  // row sums, stored once: F[i] cannot alias F[j] but the compiler cannot know
    const std::uint32_t k_end = off[i + 1];
    for (std::uint32_t k = off[i]; k < k_end; ++k) {
      const std::uint32_t j = part[k];
      const PackedParticle pj = pos[j];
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
}

// Batched: the listed pairs in pieces of a fixed number of slots, whatever their rows: a first
// pass finds the touching pairs (and the bridges across a gap) and enters what their laws read
// into a batch; evaluate_batch runs the laws for the whole batch in SIMD lanes; a last pass adds
// the forces in the order of the reference loop, so the sums are formed in the same order.
// Fixed pieces and the slots' rows (LoopArrays::row) keep the loops free of branches on where a
// row ends, which a processor cannot predict (a row holds a few pairs).
template <class Model>
void pairs_batched(const PairLoop& c, std::size_t begin, std::size_t end, Vec3* __restrict F,
                   Vec3* __restrict T, std::vector<ContactRecord>* rec, ContactBatch& b) {
  const LoopArrays& a = c.a;
  const std::size_t own_lo = a.own_lo;  // rows below it are ghosts': not recorded
  // Everything the loop reads goes through local pointers: its stores (forces, the byte-sized
  // active flags) could otherwise alias the members and force reloads on every pair.
  const Vec3* const x = a.x;
  const std::uint32_t* const rows = a.row;
  const std::uint32_t* const parts = a.part;
  const PackedParticle* const packed = a.pos;
  std::uint8_t* const active = a.act;
  ContactHistory* const histories = a.hist;
  const PairParams* const table = c.table.params.data();
  const int n_mats = c.table.n;
  const Box bx = c.box;
  const Vec3* const vel = a.v;
  const Vec3* const omega = a.w;
  const int* const mats = a.mat;
  const double dt = c.dt;
  const bool uniform = n_mats == 1;
  // The sums of the row being met: the reference forms them from zero in slot order and adds
  // them to F[i] and T[i] once, at the row's end. Until then F[i] and T[i] do not change (a row's
  // partners are above it), so base + sum stored after each of its contacts leaves the same value
  // without a branch on the row's end.
  struct RowSums {
    std::size_t row;
    Vec3 f_base, t_base, fi, ti;
  } sums{static_cast<std::size_t>(-1), {}, {}, {}, {}};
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
    RowSums s = sums;
    for (int l = 0; l < count; ++l) {
      const std::size_t i = b.row[l];
      const bool fresh = i != s.row;
      s.row = i;
      const Vec3 fo = F[i], to = T[i];
      s.f_base = {fresh ? fo.x : s.f_base.x, fresh ? fo.y : s.f_base.y, fresh ? fo.z : s.f_base.z};
      s.t_base = {fresh ? to.x : s.t_base.x, fresh ? to.y : s.t_base.y, fresh ? to.z : s.t_base.z};
      s.fi = {fresh ? 0.0 : s.fi.x, fresh ? 0.0 : s.fi.y, fresh ? 0.0 : s.fi.z};
      s.ti = {fresh ? 0.0 : s.ti.x, fresh ? 0.0 : s.ti.y, fresh ? 0.0 : s.ti.z};
      const std::uint32_t j = b.partner[l];
      if constexpr (Model::capillary) {  // a dry batch holds no bridges across a gap
        if (b.gap[l]) {
          const Vec3 f{b.gfx[l], b.gfy[l], b.gfz[l]};
          s.fi += f;
          F[i] = s.f_base + s.fi;
          T[i] = s.t_base + s.ti;
          F[j] -= f;
          if (rec && i >= own_lo) rec->push_back({x[i], x[i] - Vec3{b.dx[l], b.dy[l], b.dz[l]}, f});
          continue;
        }
      }
      const Vec3 f{b.fx[l], b.fy[l], b.fz[l]};
      s.fi += f;
      if (rec && i >= own_lo) rec->push_back({x[i], x[i] - Vec3{b.dx[l], b.dy[l], b.dz[l]}, f});
      s.ti += Vec3{b.tix[l], b.tiy[l], b.tiz[l]};
      F[i] = s.f_base + s.fi;
      T[i] = s.t_base + s.ti;
      const Vec3 tj{b.tjx[l], b.tjy[l], b.tjz[l]};
      F[j] -= f;
      T[j] -= tj;
      ContactHistory& h = histories[b.slot[l]];
      h.ft = {b.ftx_out[l], b.fty_out[l], b.ftz_out[l]};
      if constexpr (Model::rolling) h.xr = {b.xrx_out[l], b.xry_out[l], b.xrz_out[l]};
    }
    sums = s;
  };
  // First the slots of the pairs that touch or have history, without branches (about half of
  // the listed pairs touch, a branch on it is a coin toss), with what the test found; then those.
  constexpr std::uint32_t kPiece = 64;
  std::uint32_t cand[kPiece];
  double cdx[kPiece], cdy[kPiece], cdz[kPiece];
  std::uint8_t touch[kPiece];
  int nb = 0;
  const std::uint32_t k_begin = a.off[begin], k_end = a.off[end];
  for (std::uint32_t k0 = k_begin; k0 < k_end; k0 += kPiece) {
    const std::uint32_t k1 = std::min(k_end, k0 + kPiece);
    int m = 0;
    for (std::uint32_t k = k0; k < k1; ++k) {
      const PackedParticle pi = packed[rows[k]];
      const PackedParticle pj = packed[parts[k]];
      const Vec3 d = bx.min_image({pi.x - pj.x, pi.y - pj.y, pi.z - pj.z});
      const double rsum = pi.r + pj.r;
      const std::uint8_t t = norm2(d) < rsum * rsum;
      cand[m] = k;
      cdx[m] = d.x, cdy[m] = d.y, cdz[m] = d.z;
      touch[m] = t;
      m += t | active[k];
    }
    for (int q = 0; q < m; ++q) {
      const std::uint32_t k = cand[q];
      const std::uint32_t i = rows[k];
      const std::uint32_t j = parts[k];
      const double ri = packed[i].r, rj = packed[j].r;
      const int p = uniform ? 0 : mats[i] * n_mats + mats[j];
      std::uint8_t gap = 0;
      Vec3 f_gap;
      ContactHistory& h = histories[k];
      if (!touch[q]) {
        // Apart with history: only a bridge formed earlier acts, until it ruptures.
        if (h.touching) h = ContactHistory{Vec3{}, Vec3{}, h.bridge, 0};
        active[k] = h.bridge;
        if constexpr (!Model::capillary) continue;
        if (!h.bridge) continue;
        const Vec3 d{cdx[q], cdy[q], cdz[q]};
        const double rsum = ri + rj;
        const double dist = std::sqrt(norm2(d));
        f_gap = bridge_across_gap(table[p], h, dist - rsum, ri * rj / rsum, (1.0 / dist) * d);
        active[k] = h.bridge;
        gap = 1;
      } else {
        // A pair touching in the last step already has both flags (active is set whenever
        // touching is): most contacts last many steps, so the stores are skipped.
        if (!h.touching) {
          active[k] = 1;
          h.touching = 1;
        }
        if constexpr (Model::capillary) {
          if (table[p].bridges()) h.bridge = 1;
        }
      }
      const int l = nb++;
      const Vec3 vi = vel[i], vj = vel[j], wi = omega[i], wj = omega[j];
      b.dx[l] = cdx[q], b.dy[l] = cdy[q], b.dz[l] = cdz[q];
      b.ri[l] = ri, b.rj[l] = rj;
      b.vx[l] = vi.x - vj.x, b.vy[l] = vi.y - vj.y, b.vz[l] = vi.z - vj.z;
      b.wix[l] = wi.x, b.wiy[l] = wi.y, b.wiz[l] = wi.z;
      b.wjx[l] = wj.x, b.wjy[l] = wj.y, b.wjz[l] = wj.z;
      b.ftx[l] = h.ft.x, b.fty[l] = h.ft.y, b.ftz[l] = h.ft.z;
      if constexpr (Model::rolling) b.xrx[l] = h.xr.x, b.xry[l] = h.xr.y, b.xrz[l] = h.xr.z;
      b.row[l] = i;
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
  drain(nb);
}

// Walls: the same laws with R* = R_i, m* = m_i, lever 2R for rolling, R_eff = 2R, for the
// particles of [begin, end) that can reach each wall.
template <class Model>
void walls(const PairLoop& c, std::size_t begin, std::size_t end, Vec3* __restrict F,
           Vec3* __restrict T, Vec3* __restrict WF, std::vector<ContactRecord>* rec) {
  const LoopArrays& a = c.a;
  const Vec3* x = a.x;
  const Vec3* v = a.v;
  const Vec3* w = a.w;
  const double* r = a.r;
  const int* mat = a.mat;
  const double dt = c.dt;
  const std::size_t own_lo = a.own_lo;  // rows below it are ghosts': not recorded
  // Everything the loop reads goes through local pointers: its stores (forces, the byte-sized
  // active flags) could otherwise alias the members and force reloads on every pair.
  const std::uint32_t* off = a.off;
  const std::uint32_t* part = a.part;
  const PackedParticle* pos = a.pos;
  std::uint8_t* act = a.act;
  ContactHistory* hist = a.hist;
  const PairParams* tab = c.table.params.data();
  const int n_mat = c.table.n;
  const Box box = c.box;
  (void)off, (void)part, (void)pos, (void)act, (void)hist, (void)tab, (void)n_mat, (void)box;
  // Locals, as in the pair loop: the stores to F and T could alias the captured variables.
  const Vec3* const px = x;
  const Vec3* const pv = v;
  const Vec3* const pw = w;
  const double* const pr = r;
  const int* const pmat = mat;
  const double step_dt = dt;
  const std::size_t stride = a.wall_stride;
  const Wall* const wall_list = c.walls.data();
  const std::size_t n_walls = c.walls.size();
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
}

}  // namespace

template <class Model>
void contact_loop(const PairLoop& c, ContactBatch& batch, std::vector<ContactRecord>* records,
                    Vec3* wall_sums) {
  const LoopArrays& a = c.a;
  std::fill(a.F, a.F + a.rows, Vec3{});
  std::fill(a.T, a.T + a.rows, Vec3{});
  if (c.reference) pairs_reference<Model>(c, 0, a.rows, a.F, a.T, records);
  else pairs_batched<Model>(c, 0, a.rows, a.F, a.T, records, batch);
  walls<Model>(c, a.own_lo, a.own_hi, a.F, a.T, wall_sums, records);
}

#define WETDEM_CONTACT_FORCES(R, C)                                                          \
  template void contact_loop<ContactModel<R, C>>(const PairLoop&, ContactBatch&,           \
                                                   std::vector<ContactRecord>*, Vec3*);
WETDEM_CONTACT_FORCES(false, false)
WETDEM_CONTACT_FORCES(true, false)
WETDEM_CONTACT_FORCES(false, true)
WETDEM_CONTACT_FORCES(true, true)
#undef WETDEM_CONTACT_FORCES

}  // namespace wetdem

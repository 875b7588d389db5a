#include "engine/neighbor.hpp"

#include "engine/parallel.hpp"


#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <stdexcept>

namespace wetdem {
namespace {

// Distinct cells along one axis that neighbour cell c (n cells; periodic wraps). With fewer than
// three cells on a periodic axis, -1 and +1 are the same cell and must be visited once.
int axis_neighbors(int c, int n, bool periodic, std::array<int, 3>& out) {
  int k = 0;
  for (int d = -1; d <= 1; ++d) {
    int q = c + d;
    if (periodic) {
      q = (q % n + n) % n;
    } else if (q < 0 || q >= n) {
      continue;
    }
    if (std::find(out.begin(), out.begin() + k, q) == out.begin() + k) out[k++] = q;
  }
  return k;
}

// A saved index array, refused unless every value is an integer in [0, limit]: a damaged
// checkpoint must not turn into out-of-range reads in the pair loop.
std::vector<std::uint32_t> saved_indices(const StateArchive& ar, const std::string& name,
                                         double limit) {
  const std::vector<double>& d = ar.get(name);
  std::vector<std::uint32_t> out(d.size());
  for (std::size_t k = 0; k < d.size(); ++k) {
    if (!(d[k] >= 0 && d[k] <= limit) || d[k] != std::floor(d[k]))
      throw std::runtime_error("checkpoint: entry " + name + " holds an invalid index");
    out[k] = static_cast<std::uint32_t>(d[k]);
  }
  return out;
}

}  // namespace

void NeighborList::save_state(StateArchive& ar, const std::string& prefix) const {
  ar.put_ints(prefix + "offset", offset);
  ar.put_ints(prefix + "partner", partner);
  ar.put(prefix + "builds", static_cast<double>(builds));
  ar.put(prefix + "x_at_build", x_at_build_);
  ar.put(prefix + "skin", skin_);
}

void NeighborList::restore_state(const StateArchive& ar, const std::string& prefix) {
  std::vector<Vec3> x = ar.vec3s(prefix + "x_at_build");
  const std::size_t n = x.size();
  std::vector<std::uint32_t> off = saved_indices(
      ar, prefix + "offset", static_cast<double>(std::numeric_limits<std::uint32_t>::max()));
  std::vector<std::uint32_t> part = saved_indices(ar, prefix + "partner", n ? n - 1.0 : 0.0);
  const auto bad = [&prefix](const char* what) {
    return std::runtime_error("checkpoint: neighbour list " + prefix + ": " + what);
  };
  if (off.empty()) {
    if (n != 0 || !part.empty()) throw bad("no rows but particles or partners");
  } else {
    if (off.size() != n + 1) throw bad("row count differs from the particle count");
    if (off[0] != 0 || off[n] != part.size()) throw bad("row offsets do not span the partners");
    for (std::size_t i = 0; i < n; ++i)
      if (off[i] > off[i + 1]) throw bad("row offsets decrease");
    for (std::size_t i = 0; i < n; ++i) {
      // Rows are ascending partners j > i: the rebuild finds carried history by binary search.
      for (std::uint32_t k = off[i]; k < off[i + 1]; ++k)
        if (part[k] <= (k == off[i] ? i : part[k - 1]))
          throw bad("a row is not ascending above its particle");
    }
  }
  const double builds_saved = ar.scalar(prefix + "builds");
  const double skin = ar.scalar(prefix + "skin");
  offset = std::move(off);
  partner = std::move(part);
  rows_of_slots(offset, row);
  builds = static_cast<long>(builds_saved);
  x_at_build_ = std::move(x);
  skin_ = skin;
}

void NeighborList::build(const std::vector<Vec3>& x, const std::vector<double>& r, const Box& box,
                         double reach, double skin, int threads) {
  const std::size_t n = x.size();
  skin_ = skin;
  x_at_build_ = x;
  ++builds;
  offset.assign(n + 1, 0);
  partner.clear();
  row.clear();
  if (n == 0) return;

  const double r_max = *std::max_element(r.begin(), r.end());
  double width = 2.0 * r_max + reach;
  Vec3 lo, ext;
  for (int k = 0; k < 3; ++k) {
    if (box.periodic[k]) {
      lo[k] = box.lo[k];
      ext[k] = box.len[k];
    } else {
      double a = std::numeric_limits<double>::max(), b = -a;
      for (const auto& p : x) {
        if (!std::isfinite(p[k])) continue;  // a diverging run, before its guard stops it
        a = std::min(a, p[k]);
        b = std::max(b, p[k]);
      }
      if (a > b) a = b = 0;
      lo[k] = a;
      ext[k] = std::max(b - a, 0.0) * (1 + 1e-12) + 1e-300;
    }
  }
  // Cells of at least the interaction range; widened when scattered particles would make the
  // grid much larger than the particle count.
  std::array<int, 3> nc{};
  for (;;) {
    double total = 1;
    for (int k = 0; k < 3; ++k) {
      // Clamped before the conversion (a periodic length or a spread of 1e10 cells, NaN).
      const double cells = std::floor(ext[k] / width);
      nc[k] = cells >= 1 ? static_cast<int>(std::min(cells, 1e9)) : 1;
      total *= nc[k];
    }
    if (total <= 8.0 * static_cast<double>(n) + 64) break;
    width *= 1.5;
  }
  Vec3 inv_w;
  for (int k = 0; k < 3; ++k) inv_w[k] = nc[k] / ext[k];
  const std::size_t ncells = static_cast<std::size_t>(nc[0]) * nc[1] * nc[2];

  cell_of_.resize(n);
  cell_start_.assign(ncells + 1, 0);
  for (std::size_t i = 0; i < n; ++i) {
    std::array<int, 3> c{};
    for (int k = 0; k < 3; ++k) {
      double u = (x[i][k] - lo[k]) * inv_w[k];
      if (box.periodic[k]) u -= nc[k] * std::floor(u / nc[k]);
      // Clamped before the conversion: NaN (a diverged particle) and far-flung values included.
      c[k] = u >= 0 ? static_cast<int>(std::min(u, static_cast<double>(nc[k] - 1))) : 0;
    }
    cell_of_[i] = static_cast<std::uint32_t>((c[2] * nc[1] + c[1]) * nc[0] + c[0]);
    ++cell_start_[cell_of_[i] + 1];
  }
  for (std::size_t c = 0; c < ncells; ++c) cell_start_[c + 1] += cell_start_[c];
  order_.resize(n);
  {
    std::vector<std::uint32_t> fill(cell_start_.begin(), cell_start_.end() - 1);
    for (std::size_t i = 0; i < n; ++i) order_[fill[cell_of_[i]]++] = static_cast<std::uint32_t>(i);
  }

  // Positions and radii in cell order, so a cell's particles are read one after another.
  cell_x_.resize(n);
  for (std::size_t s = 0; s < n; ++s) {
    const std::uint32_t i = order_[s];
    cell_x_[s] = {x[i].x, x[i].y, x[i].z, r[i]};
  }

  // Rows in parallel over contiguous blocks, each block's partners gathered apart and then
  // placed at its offset: the list is the same for any thread count.
  const int nt = std::max(1, std::min<int>(threads, static_cast<int>(n)));
  std::vector<std::vector<std::uint32_t>> block(static_cast<std::size_t>(nt));
  auto build_block = [&](std::size_t t) {
    const std::size_t begin = n * t / nt, end = n * (t + 1) / nt;
    std::vector<std::uint32_t>& out = block[t];
    out.clear();
    std::vector<std::uint32_t> row;
    const CellPoint* const cx_s = cell_x_.data();
    const std::uint32_t* const ord = order_.data();
    const std::uint32_t* const start = cell_start_.data();
    const Box bx = box;
    for (std::size_t i = begin; i < end; ++i) {
      const int c = static_cast<int>(cell_of_[i]);
      const int cx = c % nc[0], cy = (c / nc[0]) % nc[1], cz = c / (nc[0] * nc[1]);
      std::array<int, 3> ax{}, ay{}, az{};
      const int kx = axis_neighbors(cx, nc[0], box.periodic[0], ax);
      const int ky = axis_neighbors(cy, nc[1], box.periodic[1], ay);
      const int kz = axis_neighbors(cz, nc[2], box.periodic[2], az);
      std::size_t cells[27];
      std::size_t nq = 0, candidates = 0;
      for (int a = 0; a < kz; ++a)
        for (int b = 0; b < ky; ++b)
          for (int d = 0; d < kx; ++d) {
            const std::size_t q = (static_cast<std::size_t>(az[a]) * nc[1] + ay[b]) * nc[0] + ax[d];
            cells[nq++] = q;
            candidates += start[q + 1] - start[q];
          }
      // Without branches on the candidates (about one in ten is a partner): each is written,
      // and the count moves on only for a partner.
      row.resize(candidates);
      std::uint32_t* const buf = row.data();
      const Vec3 xi = x[i];
      const double ri = r[i];
      const auto self = static_cast<std::uint32_t>(i);
      std::size_t m = 0;
      for (std::size_t u = 0; u < nq; ++u)
        for (std::uint32_t s = start[cells[u]], s1 = start[cells[u] + 1]; s < s1; ++s) {
          const CellPoint pj = cx_s[s];
          const std::uint32_t j = ord[s];
          const double cut = ri + pj.r + reach;  // as the oracle forms it
          const bool near = norm2(bx.min_image({xi.x - pj.x, xi.y - pj.y, xi.z - pj.z})) < cut * cut;
          buf[m] = j;
          m += static_cast<std::size_t>(near & (j > self));
        }
      row.resize(m);
      std::sort(row.begin(), row.end());
      out.insert(out.end(), row.begin(), row.end());
      offset[i + 1] = static_cast<std::uint32_t>(row.size());  // a count until the sums below
    }
  };
  const auto blocks = static_cast<std::size_t>(nt);
#pragma omp parallel num_threads(nt) if (nt > 1)
  {
    for_each_share(blocks, build_block);
#pragma omp barrier
#pragma omp single
    {
      for (std::size_t i = 0; i < n; ++i) offset[i + 1] += offset[i];
      partner.resize(offset[n]);
    }
    for_each_share(blocks, [&](std::size_t t) {
      std::copy(block[t].begin(), block[t].end(), partner.begin() + offset[n * t / nt]);
    });
  }
  rows_of_slots(offset, row);
}

bool NeighborList::needs_rebuild(const std::vector<Vec3>& x, const Box& box, int threads) const {
  if (!built_for(x.size())) return true;
  const auto n = static_cast<std::int64_t>(x.size());
  bool moved = false;
#pragma omp parallel for num_threads(threads) if (threads > 1) reduction(|| : moved) schedule(static)
  for (std::int64_t i = 0; i < n; ++i) moved = moved || moved_too_far(i, x[i], box);
  return moved;
}

void rows_of_slots(const std::vector<std::uint32_t>& offset, std::vector<std::uint32_t>& row) {
  row.resize(offset.empty() ? 0 : offset.back());
  for (std::size_t i = 0; i + 1 < offset.size(); ++i)
    std::fill(row.begin() + offset[i], row.begin() + offset[i + 1], static_cast<std::uint32_t>(i));
}

std::vector<std::pair<std::uint32_t, std::uint32_t>> brute_force_pairs(
    const std::vector<Vec3>& x, const std::vector<double>& r, const Box& box, double reach) {
  std::vector<std::pair<std::uint32_t, std::uint32_t>> out;
  for (std::uint32_t i = 0; i < x.size(); ++i)
    for (std::uint32_t j = i + 1; j < x.size(); ++j) {
      const double cut = r[i] + r[j] + reach;
      if (norm2(box.min_image(x[i] - x[j])) < cut * cut) out.emplace_back(i, j);
    }
  return out;
}

}  // namespace wetdem

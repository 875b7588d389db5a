// System's checkpoint: save_state() and restore_state() (see system.hpp).
#include <algorithm>
#include <cmath>
#include <fmt/format.h>
#include <stdexcept>

#include "engine/system.hpp"

namespace wetdem {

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
  p_kick_pending_ = false;
}

}  // namespace wetdem

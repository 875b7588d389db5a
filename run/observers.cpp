#include "run/observers.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <numbers>
#include <stdexcept>
#include <utility>

#include "engine/contact/willett.hpp"

namespace fs = std::filesystem;

namespace wetdem {

// ---- Traces --------------------------------------------------------------------------------------

TracesObserver::TracesObserver(const Scene& scene, long n_steps) {
  for (const auto& t : scene.traces) {
    Trace tr{t.particle, t.every, -1, {}};
    const long n_rows = std::min<long>(n_steps / t.every + 1, 1L << 20);  // grows beyond
    tr.rows.reserve(static_cast<std::size_t>(n_rows) * RunRecord::trace_columns().size());
    traces_.push_back(std::move(tr));
  }
}

void TracesObserver::Trace::record(const System& sys) {
  const Particles& p = sys.particles();
  if (index < 0 || static_cast<std::size_t>(index) >= p.size() || p.id[index] != id) {
    index = sys.index_of(id);
    if (index < 0) throw std::runtime_error(fmt::format("traced particle {} is not in the system", id));
  }
  const auto i = static_cast<std::size_t>(index);
  rows.push_back(sys.time());
  for (const auto* field : {&p.x, &p.v, &p.w, &p.f, &p.t}) {
    const Vec3& q = (*field)[i];
    rows.insert(rows.end(), {q.x, q.y, q.z});
  }
}

void TracesObserver::begin(const System& sys) {
  for (auto& t : traces_) {
    t.rows.clear();
    t.record(sys);
  }
}

bool TracesObserver::due(long k) const {
  return std::any_of(traces_.begin(), traces_.end(), [k](const Trace& t) { return k % t.every == 0; });
}

void TracesObserver::sample(const System& sys, long k) {
  for (auto& t : traces_)
    if (k % t.every == 0) t.record(sys);
}

void TracesObserver::save_state(StateArchive& ar) const {
  for (std::size_t q = 0; q < traces_.size(); ++q) ar.put(fmt::format("trace/{}", q), traces_[q].rows);
}

void TracesObserver::restore_state(const StateArchive& ar) {
  for (std::size_t q = 0; q < traces_.size(); ++q) traces_[q].rows = ar.get(fmt::format("trace/{}", q));
}

void TracesObserver::write(RunRecord& record, const System&) const {
  for (const auto& t : traces_) record.write_trace(t.id, t.every, t.rows);
}

// ---- Series --------------------------------------------------------------------------------------

SeriesObserver::SeriesObserver(const Scene& scene) : series_(scene, scene.dt) {}

void SeriesObserver::write(RunRecord& record, const System&) const {
  record.write_series(series_.rows(), CellSeries::columns(), series_.every_steps(), series_.profiles(),
                      series_.strip_centres());
}

// ---- Fields --------------------------------------------------------------------------------------

FieldsObserver::FieldsObserver(const Scene& scene, const CellSeries* series)
    : scene_(scene), series_(series), image_y_(scene.periodic[1]), image_z_(scene.periodic[2]) {
  // One accumulator per time window, on cells of cell_dp mean diameters filling the domain in
  // (y, z).
  const SceneFieldGrid sg = scene_field_grid(scene);
  d_mean_ = sg.d_mean;
  const FieldGrid& g = sg.grid;
  for (const auto& w : scene.fields->windows)
    windows_.push_back({w[0], w[1], FieldAccumulator(g), StressAccumulator(g)});
  every_ = std::max(1L, std::lround(std::min(scene.fields->every / scene.dt, 9e15)));
}

bool FieldsObserver::due(long k) const {
  if (windows_.empty() || k < 1 || k % every_ != 0) return false;
  const double t = static_cast<double>(k) * scene_.dt, eps = 0.5 * scene_.dt;
  for (const auto& w : windows_)
    if (t >= w.t0 - eps && t <= w.t1 + eps) return true;
  return false;
}

// On periodic y or z axes (explicit scenes) the grid spans one period: spheres and branch
// segments that cross its edges are also deposited as their images one period away, so no volume
// or stress is lost at the boundary (x needs nothing: every cell spans all x).
std::vector<Vec3> FieldsObserver::shifts(double y_lo, double y_hi, double z_lo, double z_hi) const {
  const Vec3 period = scene_.domain_max - scene_.domain_min;
  std::vector<Vec3> out;
  std::vector<double> sy{0}, sz{0};
  if (image_y_ && y_lo < scene_.domain_min.y) sy.push_back(period.y);
  if (image_y_ && y_hi > scene_.domain_max.y) sy.push_back(-period.y);
  if (image_z_ && z_lo < scene_.domain_min.z) sz.push_back(period.z);
  if (image_z_ && z_hi > scene_.domain_max.z) sz.push_back(-period.z);
  for (double a : sy)
    for (double b : sz)
      if (a != 0 || b != 0) out.push_back({0, a, b});
  return out;
}

void FieldsObserver::sample(const System& sys, long) {
  const double t = sys.time(), eps = 0.5 * scene_.dt;
  const std::vector<ContactRecord>* contacts = &sys.contact_forces();
  const Particles* p = &sys.particles();
  Particles imaged;
  if (image_y_ || image_z_) {
    contacts_.clear();
    contacts_.reserve(sys.contact_forces().size());
    for (const auto& c : sys.contact_forces()) {
      contacts_.push_back(c);
      for (const Vec3& sh : shifts(std::min(c.to.y, c.from.y), std::max(c.to.y, c.from.y),
                                   std::min(c.to.z, c.from.z), std::max(c.to.z, c.from.z)))
        contacts_.push_back({c.to + sh, c.from + sh, c.f});
    }
    contacts = &contacts_;
    imaged = *p;
    for (std::size_t i = 0; i < p->size(); ++i) {
      if (p->fixed[i]) continue;
      const Vec3& x = p->x[i];
      const double r = p->r[i];
      for (const Vec3& sh : shifts(x.y - r, x.y + r, x.z - r, x.z + r))
        imaged.add(p->id[i], p->material[i], r, p->m[i] / (4.0 / 3.0 * std::numbers::pi * r * r * r),
                   x + sh, p->v[i], p->w[i], false);
    }
    p = &imaged;
  }
  for (auto& w : windows_)
    if (t >= w.t0 - eps && t <= w.t1 + eps) {
      w.acc.add_sample(*p);
      w.stress.add_sample(*p, *contacts);
    }
}

void FieldsObserver::save_state(StateArchive& ar) const {
  for (std::size_t q = 0; q < windows_.size(); ++q) {
    windows_[q].acc.save_state(ar, fmt::format("fields/{}/", q));
    windows_[q].stress.save_state(ar, fmt::format("stress/{}/", q));
  }
}

void FieldsObserver::restore_state(const StateArchive& ar) {
  for (std::size_t q = 0; q < windows_.size(); ++q) {
    windows_[q].acc.restore_state(ar, fmt::format("fields/{}/", q));
    windows_[q].stress.restore_state(ar, fmt::format("stress/{}/", q));
  }
}

void FieldsObserver::write(RunRecord& record, const System&) const {
  // The bed material's F_max = pi <d> gamma cos(theta) (the law's, at R_eff = <d>/2), for the
  // local Bond number Bo_loc = F_max / (p <d>^2).
  const int bed = scene_.cell ? scene_.cell->material
                              : (scene_.particles.empty() ? 0 : scene_.particles.front().material);
  const Material& m = scene_.materials[static_cast<std::size_t>(bed)];
  const double f_max = WillettBridge::f_max(0.5 * d_mean_, m.surface_tension, m.contact_angle);
  for (std::size_t k = 0; k < windows_.size(); ++k) {
    const auto& w = windows_[k];
    const FieldGrid& g = w.acc.grid();
    RunRecord::FieldWindow out;
    out.ny = static_cast<std::size_t>(g.ny);
    out.phi = w.acc.phi();
    out.vx = w.acc.velocity(0);
    out.vy = w.acc.velocity(1);
    out.vz = w.acc.velocity(2);
    out.strain_rate = strain_rate(out.vx, g);
    const std::vector<std::uint8_t> band = shear_band(out.strain_rate, g);
    out.band.assign(band.begin(), band.end());
    out.mass_samples = w.acc.mass_samples();
    // Cells too empty for a velocity (NaN there) get no stress either: marked, never zero.
    auto mark = [&](std::vector<double> f) {
      for (std::size_t c = 0; c < f.size(); ++c)
        if (!std::isfinite(out.vx[c])) f[c] = std::nan("");
      return f;
    };
    out.pressure = mark(w.stress.pressure());
    out.bo_local = local_bond_number(out.pressure, f_max, d_mean_);
    int s = 0;
    for (int a = 0; a < 3; ++a)
      for (int b = a; b < 3; ++b) out.sigma[s++] = mark(w.stress.sigma(a, b));
    // The band's bulk by geometry: a diameter clear of the glued floor and side layers, two below
    // the surface of the window (the series' profiles averaged over it), never chosen by φ; the
    // (Bo_loc, φ) pairs of the fit are its band cells.
    out.z_surf.assign(static_cast<std::size_t>(g.ny), std::nan(""));
    if (series_ && series_->samples() > 0) {
      const std::size_t cols = CellSeries::columns().size();
      std::vector<double> t;
      for (std::size_t i = 0; i + cols <= series_->rows().size(); i += cols)
        t.push_back(series_->rows()[i]);
      out.z_surf = window_surface(series_->strip_centres(), series_->profiles(), t, w.t0, w.t1, g);
    }
    out.geometry = scene_bulk_geometry(scene_, d_mean_);
    const std::vector<std::uint8_t> bulk = geometric_bulk_cells(g, out.geometry, out.z_surf);
    out.bulk.assign(bulk.begin(), bulk.end());
    for (std::size_t c = 0; c < band.size(); ++c)
      if (band[c] && bulk[c] && std::isfinite(out.bo_local[c]) && std::isfinite(out.phi[c]))
        out.band_pairs.insert(out.band_pairs.end(), {out.bo_local[c], out.phi[c]});
    out.y.resize(out.ny);
    out.z.resize(static_cast<std::size_t>(g.nz));
    for (std::size_t j = 0; j < out.y.size(); ++j) out.y[j] = g.y0 + (j + 0.5) * g.dy;
    for (std::size_t j = 0; j < out.z.size(); ++j) out.z[j] = g.z0 + (j + 0.5) * g.dz;
    out.t0 = w.t0;
    out.t1 = w.t1;
    out.samples = w.acc.samples();
    record.write_field_window(k, out);
  }
}

// ---- Snapshots -----------------------------------------------------------------------------------

SnapshotsObserver::SnapshotsObserver(const Scene& scene) {
  for (double t : scene.snapshots->times) steps_.push_back(std::lround(t / scene.dt));
}

void SnapshotsObserver::sample(const System& sys, long k) {
  while (next_ < steps_.size() && steps_[next_] == k) {
    const Particles& p = sys.particles();
    RunRecord::Snapshot f{sys.time(), {}, {}, {}, {}, {}};
    for (std::size_t i = 0; i < p.size(); ++i) {
      f.position.insert(f.position.end(), {p.x[i].x, p.x[i].y, p.x[i].z});
      f.velocity.insert(f.velocity.end(), {p.v[i].x, p.v[i].y, p.v[i].z});
      f.radius.push_back(p.r[i]);
      f.id.push_back(static_cast<double>(p.id[i]));
      f.fixed.push_back(p.fixed[i]);
    }
    frames_.push_back(std::move(f));
    ++next_;
  }
}

void SnapshotsObserver::save_state(StateArchive& ar) const {
  ar.put("snapshots/next", static_cast<double>(next_));
  for (std::size_t q = 0; q < frames_.size(); ++q) {
    const auto& f = frames_[q];
    const std::string g = fmt::format("snapshots/{}/", q);
    ar.put(g + "t", f.t);
    ar.put(g + "position", f.position);
    ar.put(g + "radius", f.radius);
    ar.put(g + "velocity", f.velocity);
    ar.put(g + "id", f.id);
    ar.put(g + "fixed", f.fixed);
  }
}

void SnapshotsObserver::restore_state(const StateArchive& ar) {
  next_ = static_cast<std::size_t>(ar.scalar("snapshots/next"));
  frames_.clear();
  for (std::size_t q = 0; ar.has(fmt::format("snapshots/{}/t", q)); ++q) {
    const std::string g = fmt::format("snapshots/{}/", q);
    frames_.push_back({ar.scalar(g + "t"), ar.get(g + "position"), ar.get(g + "radius"),
                       ar.get(g + "velocity"), ar.get(g + "id"), ar.get(g + "fixed")});
  }
}

void SnapshotsObserver::write(RunRecord& record, const System&) const {
  for (std::size_t k = 0; k < frames_.size(); ++k) record.write_snapshot(k, frames_[k]);
}

namespace {

// An XDMF descriptor of the snapshots, so that ParaView opens them as a time series of points.
std::string xdmf(const std::vector<RunRecord::Snapshot>& frames, const std::string& h5_name) {
  std::string out =
      "<?xml version=\"1.0\" ?>\n<Xdmf Version=\"3.0\">\n <Domain>\n"
      "  <Grid Name=\"particles\" GridType=\"Collection\" CollectionType=\"Temporal\">\n";
  for (std::size_t k = 0; k < frames.size(); ++k) {
    const std::size_t n = frames[k].radius.size();
    const std::string g = fmt::format("{}:/snapshots/{}", h5_name, k);
    auto item = [&](const char* name, int cols) {
      return fmt::format("<DataItem Dimensions=\"{} {}\" NumberType=\"Float\" Precision=\"8\" "
                         "Format=\"HDF\">{}/{}</DataItem>",
                         n, cols, g, name);
    };
    out += fmt::format("   <Grid Name=\"t{}\" GridType=\"Uniform\">\n    <Time Value=\"{:.17g}\"/>\n", k,
                       frames[k].t);
    out += fmt::format("    <Topology TopologyType=\"Polyvertex\" NumberOfElements=\"{}\"/>\n", n);
    out += "    <Geometry GeometryType=\"XYZ\">" + item("position", 3) + "</Geometry>\n";
    for (const auto& [name, cols] : {std::pair{"radius", 1}, {"velocity", 3}, {"id", 1}, {"fixed", 1}})
      out += fmt::format("    <Attribute Name=\"{}\" AttributeType=\"{}\" Center=\"Node\">{}</Attribute>\n",
                         name, cols == 3 ? "Vector" : "Scalar", item(name, cols));
    out += "   </Grid>\n";
  }
  return out + "  </Grid>\n </Domain>\n</Xdmf>\n";
}

}  // namespace

void SnapshotsObserver::write_beside(const std::string& out_dir) const {
  if (frames_.empty()) return;
  // Written after the run file it describes, under a temporary name and renamed.
  const fs::path x = fs::path(out_dir) / "run.xdmf";
  const fs::path tmp = fs::path(out_dir) / "run.xdmf.tmp";
  {
    std::FILE* fp = std::fopen(tmp.c_str(), "w");
    if (!fp) throw std::runtime_error(fmt::format("{}: cannot write", tmp.string()));
    const std::string text = xdmf(frames_, "run.h5");
    const bool ok = std::fwrite(text.data(), 1, text.size(), fp) == text.size();
    if (std::fclose(fp) != 0 || !ok) throw std::runtime_error(fmt::format("{}: cannot write", tmp.string()));
  }
  fs::rename(tmp, x);
}

// ---- Stationarity --------------------------------------------------------------------------------

StationarityObserver::StationarityObserver(const Scene& scene, const CellSeries* series)
    : monitor_(scene, scene.dt), series_(series) {}

void StationarityObserver::sample(const System& sys, long k) {
  if (series_ && series_->due(k))  // the series' sample of this step (sampled before this one)
    monitor_.add_surface_sample(sys.time(),
                                series_->rows()[series_->rows().size() - CellSeries::columns().size() + 1]);
  monitor_.after_step(k, sys);
}

void StationarityObserver::write(RunRecord& record, const System& end) const {
  record.write_stationarity(
      monitor_.stationary(), monitor_.stationary() ? monitor_.stationary_at() : end.time(),
      monitor_.stationary() ? monitor_.reason()
                            : std::string("ran the full duration: not stationary within the tolerance"),
      monitor_.band_phi_times(), monitor_.band_phi());
}

// ---- The scene's observers -----------------------------------------------------------------------

std::vector<std::unique_ptr<Observer>> make_observers(const Scene& scene, long n_steps) {
  std::vector<std::unique_ptr<Observer>> out;
  // The series first (the fields' bulk reads its surface profiles), in the same calling order.
  std::unique_ptr<SeriesObserver> s;
  const CellSeries* series = nullptr;
  if (scene.series) {
    s = std::make_unique<SeriesObserver>(scene);
    series = &s->series();
  }
  if (scene.fields) out.push_back(std::make_unique<FieldsObserver>(scene, series));
  out.push_back(std::make_unique<TracesObserver>(scene, n_steps));
  if (s) out.push_back(std::move(s));
  if (scene.snapshots) out.push_back(std::make_unique<SnapshotsObserver>(scene));
  if (scene.stop_when_stationary) out.push_back(std::make_unique<StationarityObserver>(scene, series));
  return out;
}

}  // namespace wetdem

#pragma once
// The observers of `wetdem run` (run/observer.hpp), one per [output] table of the scene and one
// for stop_when_stationary, over the engine's measurements (engine/observers/):
//   TracesObserver       [[output.trace]]: the rows of single particles, every `every` steps
//   SeriesObserver       [output.series]: CellSeries (A/A0, energy, coordination, wall forces and
//                        the surface profile), at shear step 0 and every `every` seconds
//   FieldsObserver       [output.fields]: φ, v and σ per time window (FieldAccumulator,
//                        StressAccumulator) with periodic images, and per window the strain rate,
//                        the shear band, the local Bond number, the band's bulk by geometry and
//                        its (Bo_loc, φ) pairs
//   SnapshotsObserver    [output.snapshots]: particle states at the requested times (+ run.xdmf)
//   StationarityObserver stop_when_stationary: StationarityMonitor, fed by the series' A/A0
// make_observers builds those the scene asks for, in the order the driver calls them.
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "engine/observers/fields.hpp"
#include "engine/observers/series.hpp"
#include "engine/observers/stationarity.hpp"
#include "engine/observers/stress.hpp"
#include "engine/scene.hpp"
#include "run/observer.hpp"

namespace wetdem {

// One trace per [[output.trace]]: the particle's t, x, v, w, f, torque every `every` steps from
// step 0 (RunRecord::trace_columns()); checkpoint entries trace/<q>.
class TracesObserver : public Observer {
 public:
  TracesObserver(const Scene& scene, long n_steps);
  void begin(const System& sys) override;  // clears and records row 0
  bool due(long k) const override;
  void sample(const System& sys, long k) override;
  bool spans_deposition() const override { return true; }
  void save_state(StateArchive& ar) const override;
  void restore_state(const StateArchive& ar) override;
  void write(RunRecord& record, const System& end) const override;

 private:
  struct Trace {
    std::int64_t id = 0, every = 1;
    int index = -1;  // cached particle index, re-found if the engine re-orders particles
    std::vector<double> rows;
    void record(const System& sys);
  };
  std::vector<Trace> traces_;
};

// CellSeries; checkpoint entries series/.
class SeriesObserver : public Observer {
 public:
  explicit SeriesObserver(const Scene& scene);
  void begin(const System& sys) override { series_.sample(sys); }
  bool due(long k) const override { return series_.due(k); }
  void sample(const System& sys, long) override { series_.sample(sys); }
  void save_state(StateArchive& ar) const override { series_.save_state(ar, "series/"); }
  void restore_state(const StateArchive& ar) override { series_.restore_state(ar, "series/"); }
  void write(RunRecord& record, const System& end) const override;
  const CellSeries& series() const { return series_; }

 private:
  CellSeries series_;
};

// The field windows; checkpoint entries fields/<q>/ and stress/<q>/. Samples are taken at the end
// of steps k >= 1 that are multiples of `every` inside a window (the stress needs the contact
// forces of that step, which the engine lists only while asked: needs_contacts()). The band's
// bulk of each window (geometric_bulk_cells) lies on the surface of the run's series averaged
// over the window (window_surface): `series` is the run's CellSeries, read when the windows are
// written; without one (no [output.series]) no surface is known and no cell is bulk.
class FieldsObserver : public Observer {
 public:
  explicit FieldsObserver(const Scene& scene, const CellSeries* series = nullptr);
  void begin(const System&) override {}
  bool needs_contacts(long k) const override { return due(k); }
  bool due(long k) const override;
  void sample(const System& sys, long k) override;
  void save_state(StateArchive& ar) const override;
  void restore_state(const StateArchive& ar) override;
  void write(RunRecord& record, const System& end) const override;

 private:
  struct Window {
    double t0, t1;
    FieldAccumulator acc;
    StressAccumulator stress;
  };
  // Image shifts of an object spanning [y_lo, y_hi] x [z_lo, z_hi] across periodic y, z edges.
  std::vector<Vec3> shifts(double y_lo, double y_hi, double z_lo, double z_hi) const;

  const Scene& scene_;
  const CellSeries* series_ = nullptr;
  std::vector<Window> windows_;
  long every_ = 1;
  double d_mean_ = 0;
  bool image_y_ = false, image_z_ = false;
  std::vector<ContactRecord> contacts_;  // one sample's, with images
};

// Snapshots at the requested times (in whole steps); checkpoint entries snapshots/.
class SnapshotsObserver : public Observer {
 public:
  explicit SnapshotsObserver(const Scene& scene);
  void begin(const System& sys) override { sample(sys, 0); }
  bool due(long k) const override { return next_ < steps_.size() && steps_[next_] == k; }
  void sample(const System& sys, long k) override;
  void save_state(StateArchive& ar) const override;
  void restore_state(const StateArchive& ar) override;
  void write(RunRecord& record, const System& end) const override;
  void write_beside(const std::string& out_dir) const override;  // run.xdmf

 private:
  std::vector<long> steps_;  // ascending
  std::size_t next_ = 0;
  std::vector<RunRecord::Snapshot> frames_;
};

// stop_when_stationary: the monitor, given each A/A0 sample of the series (when there is one);
// checkpoint entries stationarity/.
class StationarityObserver : public Observer {
 public:
  StationarityObserver(const Scene& scene, const CellSeries* series);
  void begin(const System&) override { monitor_.add_surface_sample(0.0, 1.0); }
  bool due(long) const override { return true; }
  void sample(const System& sys, long k) override;
  bool stop() const override { return monitor_.stationary(); }
  double stopped_at() const override { return monitor_.stationary_at(); }
  std::string stop_reason() const override { return monitor_.reason(); }
  void save_state(StateArchive& ar) const override { monitor_.save_state(ar, "stationarity/"); }
  void restore_state(const StateArchive& ar) override { monitor_.restore_state(ar, "stationarity/"); }
  void write(RunRecord& record, const System& end) const override;
  const StationarityMonitor& monitor() const { return monitor_; }

 private:
  StationarityMonitor monitor_;
  const CellSeries* series_;
};

// The scene's observers, in the order they sample: fields, traces, series, snapshots,
// stationarity (which reads the series' sample of the same step). `scene` must outlive them.
std::vector<std::unique_ptr<Observer>> make_observers(const Scene& scene, long n_steps);

}  // namespace wetdem

#pragma once
// What a run records while it runs, behind one interface (as HOOMD's Analyzer and LAMMPS'
// Fix::end_of_step): when it is due, the sample, its state in a checkpoint, and what it writes
// into the run file. The driver (run/driver.cpp) calls every observer in the order they were
// made, after each step of the shear (of the run, without a cell), and never in between.
//
// Steps are counted from the start of the shear: begin() is step 0 (the first sample, before any
// step), due(k)/sample(k) follow step k >= 1. A resumed run calls neither begin() nor sample() for
// the steps before its checkpoint: restore_state() gives the observer what it had recorded.
#include <string>

#include "engine/state.hpp"
#include "engine/system.hpp"
#include "run/run_record.hpp"

namespace wetdem {

class Observer {
 public:
  virtual ~Observer() = default;

  // Step 0 of each phase the observer spans (the shear; a trace also the start of the run).
  virtual void begin(const System& sys) = 0;
  // Before step k: whether the engine must list that step's contact forces (the stress).
  virtual bool needs_contacts(long /*k*/) const { return false; }
  // After step k >= 1: whether sample() is due, and the sample.
  virtual bool due(long k) const = 0;
  virtual void sample(const System& sys, long k) = 0;
  // After the samples of step k: true when the run should end there (stop_when_stationary), and
  // then when (shear time) and why.
  virtual bool stop() const { return false; }
  virtual double stopped_at() const { return 0; }
  virtual std::string stop_reason() const { return {}; }

  // Whether the observer records during a cell's deposition too (then its state is part of a
  // deposition checkpoint as well); the others start at shear step 0.
  virtual bool spans_deposition() const { return false; }
  // Its entries in a checkpoint (names of its own, fixed: a checkpoint written by an earlier
  // build continues in a later one).
  virtual void save_state(StateArchive& ar) const = 0;
  virtual void restore_state(const StateArchive& ar) = 0;

  // Its groups of the run file, with the system as the run ended.
  virtual void write(RunRecord& record, const System& end) const = 0;
  // Files beside the run file that describe it, once it is in place (DIR/run.xdmf).
  virtual void write_beside(const std::string& /*out_dir*/) const {}
};

}  // namespace wetdem

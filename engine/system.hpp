#pragma once
// The DEM engine: particles, walls, the contact laws composed at compile time, the neighbour list
// and velocity-Verlet integration of translation and rotation under gravity.
#include <cstdint>
#include <functional>
#include <string>
#include <variant>
#include <vector>

#include "engine/box.hpp"
#include "engine/contact/batch.hpp"
#include "engine/contact/model.hpp"
#include "engine/contact_record.hpp"
#include "engine/material.hpp"
#include "engine/neighbor.hpp"
#include "engine/particles.hpp"
#include "engine/scene.hpp"
#include "engine/state.hpp"
#include "engine/vec3.hpp"

namespace wetdem {

struct Wall {
  Vec3 point, normal, velocity;
  std::vector<PairParams> params;  // indexed by particle material
  Vec3 bounds_min, bounds_max;     // acts on particle centres inside these bounds
  bool bounded = false;

  bool acts_on(const Vec3& x) const {
    return !bounded || (x.x >= bounds_min.x && x.x <= bounds_max.x && x.y >= bounds_min.y &&
                        x.y <= bounds_max.y && x.z >= bounds_min.z && x.z <= bounds_max.z);
  }
};

// The deepest contact relative to the smaller radius: two particles (wall = -1) or a particle and
// wall `wall` (id_j = -1). Pairs with a fixed particle (a glued grain) are not counted: a rough
// wall's grains move kinematically and can squeeze a trapped grain deeper than any free contact
// goes, which is the model, not a numerical failure (seen: 0.23 of the radius at t_c/100).
struct Overlap {
  double ratio = 0;
  std::int64_t id_i = -1, id_j = -1;
  int wall = -1;
};

struct Energy {
  double kinetic = 0;     // translational, free particles
  double rotational = 0;  // free particles
  double elastic = 0;     // Hertz (2/5) rho_H xi^{5/2}, pair and wall contacts
  double gravity = 0;     // -m g.x, free particles
  double total() const { return kinetic + rotational + elastic + gravity; }
};

class System {
 public:
  System(const Scene& scene, int threads = 1);

  void step();
  void run(long steps);

  double time() const { return time_; }
  double dt() const { return dt_; }
  long step_count() const { return steps_; }
  int threads() const { return threads_; }
  const Box& box() const { return box_; }
  const Particles& particles() const {
    sync();
    return p_;
  }
  // For changes from outside: a threaded run's domains are rebuilt from the particles at the
  // next step.
  Particles& particles() {
    sync();
    domains_live_ = false;
    return p_;
  }
  const PairTable& pair_table() const { return table_; }
  const std::vector<Wall>& walls() const { return walls_; }
  // The force the particles exert on each wall in the last force computation (contacts and
  // bridges; the glued grains of a rough wall are particles, their forces are in particles().f).
  const std::vector<Vec3>& wall_forces() const { return wall_force_; }
  const NeighborList& neighbors() const { return nlist_; }
  const std::vector<ContactHistory>& pair_history() const {
    sync();
    return hist_;
  }
  const std::vector<ContactHistory>& wall_history() const {  // [w * N + i]
    sync();
    return wall_hist_;
  }
  bool has_rolling() const;
  bool has_capillary() const;
  // Liquid bridges off (false) or back on (true, the state after construction): off, every pair's
  // and wall's gamma cos(theta) is 0, so no bridge forms and none pulls, while the rupture
  // distances, the neighbour reach and the force loop stay those of the scene (the trajectory of
  // the dry phase does not depend on where it is resumed). Back on, a bridge forms at each pair's
  // next touching step (PHYSICS.md §2). Turning them off removes the bridges in place.
  void set_bridges(bool on);
  bool bridges_on() const { return bridges_on_; }
  double reach() const { return reach_; }  // skin + largest rupture distance (bridges on or off)
  double skin() const { return skin_; }
  // Particle index of a scene id, -1 if absent. Indices change when particles are re-sorted.
  int index_of(std::int64_t id) const;
  bool sorts() const { return sort_; }

  // Phase changes between steps (a cell's deposition ends and shear starts).
  void set_dt(double dt) { dt_ = dt; }
  void reset_clock() { time_ = 0; steps_ = 0; }
  void set_wall_velocity(std::size_t wall, const Vec3& v) { walls_[wall].velocity = v; }
  void set_threads(int threads);
  // While on, each force computation lists every contact's force and branch (touching pairs,
  // bridges across a gap, walls) in contact_forces(), in a fixed order. Off between samples.
  void set_record_contacts(bool on) { record_ = on; }
  const std::vector<ContactRecord>& contact_forces() const { return records_; }
  // The scalar pair loop, one contact at a time: the reference the batched loop (the default,
  // engine/contact/batch.hpp) is tested against. Both give the same forces to round-off.
  void set_reference_kernel(bool on) { reference_kernel_ = on; }
  bool reference_kernel() const { return reference_kernel_; }

  Energy energy() const;
  Overlap largest_overlap() const;  // O(pairs)
  double kinetic_energy() const;  // translational + rotational, free particles
  std::size_t free_particles() const;
  Vec3 momentum() const;  // of the free particles
  std::size_t contacts() const;  // touching pairs, walls included
  std::size_t bridges() const;   // liquid bridges, walls included

  // Recomputes the forces at the current state (used at start; step() calls it itself).
  void compute_forces();

  // Checkpoint and restart (engine/system_state.cpp). save_state() stores under `prefix` everything
  // the continuation depends on: the particles in their current (possibly re-sorted) order, the
  // clock and time step, the walls' positions and velocities and last forces, the neighbour list
  // with the positions at its build, the pair and wall contact histories and the wall candidate
  // lists. What follows from the scene alone (pair table, contact model, walls' bounds, gravity)
  // comes from the constructing scene. A System constructed from the same Scene, given
  // restore_state(), continues bit for bit as the saved one, on any number of threads (threaded
  // steps sum each particle's forces in the one-thread order; only the wall-force sums over the
  // threads' domains and the order of the recorded contacts follow the thread count, to round-off).
  // saved_threads() tells the count the saved run used. restore_state() throws std::runtime_error,
  // leaving the system unchanged, when the checkpoint is incomplete or of another scene: particle
  // or wall count, particle ids, radii, masses, materials, fixedness, wall normals, skin or
  // interaction range differ. (Other scene changes, such as a surface tension, are not visible
  // here: the caller compares the scenes.) Recording of contact forces is the observers' business:
  // its flag is not part of the state.
  void save_state(StateArchive& ar, const std::string& prefix = "system/") const;
  void restore_state(const StateArchive& ar, const std::string& prefix = "system/");
  static int saved_threads(const StateArchive& ar, const std::string& prefix = "system/");

 private:
  // The forces at the current state on one thread, with gravity; with `kick` (a step), gravity
  // and the second half-kick (the velocity Verlet step's last part) are left pending
  // (p_kick_pending_) for the next step's first pass or sync().
  template <class Model>
  void force_loop(bool kick);
  // A step on more than one thread: each thread steps its own domain (below;
  // engine/system_domains.cpp).
  void step_domains();
  template <class Model>
  void force_loop_domains();
  void split_domains();
  void gather_domains();
  // A threaded run keeps its state in the domains between rebuilds; this brings p_, hist_,
  // active_ and wall_hist_ up to date before they are read. They are a cache of the domains'
  // state there, which is why a const accessor may fill them.
  // On one thread p_ itself may lack the last step's gravity and second half-kick (force_loop
  // leaves them to the next step's first pass); this applies them too.
  void sync() const {
    if (domains_live_ && !synced_) const_cast<System*>(this)->gather_domains();
    if (p_kick_pending_) const_cast<System*>(this)->finish_pending_kick();
  }
  void finish_pending_kick();
  void rebuild_neighbors();
  void sort_particles(std::vector<std::uint32_t>& order) const;
  void refresh_packed_positions();
  void drop_unreachable_pairs();
  void find_wall_candidates();
  void apply_order(const std::vector<std::uint32_t>& order);

  Particles p_;
  Box box_;
  PairTable table_;
  // set_bridges(false): the gamma cos(theta) of the table, then of each wall's params, to restore.
  std::vector<double> gamma_on_;
  bool bridges_on_ = true;
  std::vector<Wall> walls_;
  Vec3 gravity_;
  double dt_ = 0, time_ = 0;
  long steps_ = 0;
  int threads_ = 1;
  double skin_ = 0, reach_ = 0;
  bool sort_ = false;
  std::vector<int> index_of_id_;  // scene id - id_base_ -> index (ids are dense in practice)
  std::int64_t id_base_ = 0;
  AnyContactModel model_;

  NeighborList nlist_;
  std::vector<ContactHistory> hist_;       // parallel to nlist_.partner
  std::vector<std::uint8_t> active_;       // parallel to hist_: touching or bridged
  using Packed = PackedParticle;
  std::vector<Packed> pos_;  // positions and radii together, as the pair loop reads them
  std::vector<std::vector<std::uint32_t>> wall_candidates_;  // per wall, rebuilt with the list
  std::vector<ContactHistory> wall_hist_;  // [w * N + i]
  std::vector<Vec3> wall_force_;  // force of the particles on each wall
  bool record_ = false;
  bool reference_kernel_ = false;
  std::vector<ContactBatch> batch_;  // one, for the one-thread loop
  // A threaded run splits the particles into one domain per thread: rows [begin, end) of the
  // (sorted) order, with private copies of those particles, of the ghosts their pairs reach and
  // of the histories of those pairs, in the global order restricted to them (ghosts below begin,
  // the owned particles, ghosts from end). A pair whose particles belong to two domains is
  // evaluated by both, from identical copies of its inputs, so both keep identical histories;
  // each applies the force only to its own particle. During a step no thread touches another's
  // arrays: after the drift each writes its exported particles' state to `out`, and the others
  // copy their ghosts from there, so that no thread reads the cache lines another is writing.
  // Each owned particle's force is summed in the same order as on one thread, so the trajectories
  // do not depend on the thread count. Rebuilt from p_ at each neighbour-list rebuild.
  struct GhostSource {
    std::uint32_t local, domain, src;  // ghost's local index; its owner and its place in `out`
  };
  struct GhostState {
    Vec3 x, v, w;
  };
  struct alignas(64) Domain {
    std::size_t begin = 0, end = 0;  // owned particles: global indices [begin, end)
    std::size_t lo = 0;              // ghosts below begin; owned g is local lo + g - begin
    std::vector<std::uint32_t> global;  // local -> global index
    std::vector<GhostSource> ghosts;
    std::vector<std::uint32_t> exports;  // local indices of owned particles that are ghosts elsewhere
    std::vector<GhostState> out;         // their state after each drift
    Particles p;
    std::vector<Packed> pos;
    std::vector<std::uint32_t> offset, partner;  // local rows and partners; a pair's row is its
                                                 // smaller global index, as in nlist_
    std::vector<std::uint32_t> row;              // the local row of each slot
    std::vector<ContactHistory> hist;
    std::vector<std::uint8_t> active;
    std::vector<std::vector<std::uint32_t>> wall_candidates;  // local indices, owned only
    std::vector<ContactHistory> wall_hist;                    // [w * (end - begin) + l - lo]
    std::vector<Vec3> wf;
    std::vector<ContactRecord> records;
    ContactBatch batch;
  };
  std::vector<Domain> domains_;
  bool domains_live_ = false;  // the domains hold the state (threads_ > 1)
  bool synced_ = true;         // p_, hist_, active_, wall_hist_ equal the domains' state
  bool kick_pending_ = false;  // the domains' last forces still lack gravity and the half-kick
  double pending_h_ = 0;       // of that step: dt / 2 (also of p_kick_pending_)
  bool p_kick_pending_ = false;  // one thread: p_'s last forces lack gravity and the half-kick
  std::vector<ContactRecord> records_;
};

}  // namespace wetdem

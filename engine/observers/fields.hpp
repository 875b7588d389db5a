#pragma once
// Time-averaged coarse-grained fields on a (y, z) grid (PHYSICS.md §5): volume fraction φ and the
// mass-weighted velocity, averaged over the periodic x direction and over samples, plus the strain
// rate ε̇ = ½ √((∂_y v_x)² + (∂_z v_x)²) and the shear-band mask (paper eq. 8).
//
// Grid. Cell (j, k) is [y0 + j dy, y0 + (j+1) dy] x [z0 + k dz, z0 + (k+1) dz] x the whole periodic
// length lx in x; fields are stored row-major, index k * ny + j (row k = height, column j = y).
//
// Sampling. add_sample() deposits every MOBILE particle (fixed == 0) with its exact sphere–cell
// overlap volumes V_jk (deposit_sphere_yz, Strobl et al. 2016). Because each cell spans all of x,
// the x position is irrelevant and a sphere crossing the x boundary is counted once, whole. Parts
// of a sphere outside the grid are dropped: the grid has no periodic images in y or z, so the
// caller either keeps the grid strictly inside the packing or adds the images. Particles with
// r <= 0 or a non-finite y or z deposit nothing. Density from the mass: ρ = m / (4/3 π r³).
//
// Averages over the S samples so far:
//   φ_jk       = Σ_samples Σ_i V_ijk / (S lx dy dz)
//   v_jk[a]    = Σ_samples Σ_i ρ_i V_ijk v_i[a] / Σ_samples Σ_i ρ_i V_ijk     (momentum / mass)
// i.e. the time average of the momentum over the time average of the mass, so samples weigh by
// the mass they put in the cell. A cell with φ_jk < min_phi (default 0.01) gets v = NaN, never a
// silent 0. With S = 0 every φ and v is NaN.
#include <cstddef>
#include <cstdint>
#include <limits>
#include <vector>

#include "engine/particles.hpp"
#include "engine/scene.hpp"
#include "engine/state.hpp"

namespace wetdem {

struct FieldGrid {
  double y0 = 0, dy = 0;
  int ny = 0;
  double z0 = 0, dz = 0;
  int nz = 0;
  double lx = 0;  // periodic length in x [m]
};

// The grid of a scene's [output.fields]: cells of cell_dp mean diameters d_mean (the cell's d_p,
// or the mean diameter of the scene's particles) filling the domain in (y, z), at least one each
// way. `cells` is ny nz counted before the conversion to int: the reader refuses scenes with more
// than SceneLimits::max_grid_cells over all windows, and a domain without extent in y or z, so
// that `grid` of an accepted scene is valid (ny and nz are 0 here when the count does not fit).
struct SceneFieldGrid {
  FieldGrid grid;
  double d_mean = 0;
  double cells = 0;
};
SceneFieldGrid scene_field_grid(const Scene& scene);

class FieldAccumulator {
 public:
  // Throws std::invalid_argument unless dy, dz, lx > 0 and finite, y0, z0 finite, ny, nz >= 1 and
  // min_phi >= 0.
  explicit FieldAccumulator(const FieldGrid& g, double min_phi = 0.01);

  void add_sample(const Particles& p);
  std::size_t samples() const { return samples_; }
  const FieldGrid& grid() const { return g_; }
  double min_phi() const { return min_phi_; }

  std::vector<double> phi() const;
  // axis 0, 1, 2 = x, y, z; throws std::out_of_range otherwise.
  std::vector<double> velocity(int axis) const;
  // Per cell: the number of samples in which the cell held any particle volume (> 0).
  std::vector<double> mass_samples() const;

  void save_state(StateArchive& ar, const std::string& prefix) const;
  void restore_state(const StateArchive& ar, const std::string& prefix);  // same grid

 private:
  FieldGrid g_;
  double min_phi_;
  std::size_t samples_ = 0;
  std::vector<double> vol_, mass_, mom_[3];  // sums over samples of V, ρV, ρV v[a]
  std::vector<double> hits_;
  std::vector<double> scratch_, sample_vol_;  // one particle's overlaps; this sample's volumes
};

// ε̇ = ½ √((∂_y v_x)² + (∂_z v_x)²) from vx (index k * ny + j) by central differences, one-sided
// at the grid edges: exact for a linear field. NaN propagates: a cell that is NaN itself or whose
// stencil touches a NaN is NaN. A direction with a single cell (ny or nz == 1) has no derivative, so ε̇ is NaN
// everywhere. Throws std::invalid_argument if vx.size() != ny * nz or the grid is invalid.
std::vector<double> strain_rate(const std::vector<double>& vx, const FieldGrid& g);

// The band's bulk by geometry (issue 18), the cells the band scalars and the Bo_c fit use: 1 for
// the cells whose centre (y_c, z_c) lies
//     z_c >= floor_top + above_floor_dp d_mean         (clear of the glued floor layer),
//     z_c <= z_surf[j] - below_surface_dp d_mean       (clear of the free surface of its column j),
//     wall_lo + from_wall_dp d_mean <= y_c <= wall_hi - from_wall_dp d_mean
//                                                      (clear of the side walls' glued layers),
// (every bound inclusive, to rounding), 0 elsewhere and in a column whose z_surf is NaN (no
// surface known there). Never chosen by φ: a cell's φ is the outcome the fit explains, and a mask
// that drops dilated cells (bulk_cells below) removes the very cells that carry the slope.
// Why these margins: the cells of a glued layer hold its grains' gaps (the glued grains are not
// deposited: φ ≈ 0.3 in the floor row), and the partly filled cells under the surface have a low
// φ and a pressure p -> 0, so Bo_loc ∝ 1/p diverges there; one d_p clears the first, two d_p the
// second (a surface cell is partly filled over about one d_p, and its neighbour's stress still
// feels it). The issue names the floor and the surface; the side walls' glued layers are the
// floor's turned on end (the same φ ≈ 0.3 cells, where a band reaching the wall of a narrow cell
// would pick them up), so they get the floor's margin: a choice of ours (from_wall_dp = 0 drops
// it). The paper states no margin: it fits "shear-band cells" (its variant: every band cell, no
// mask; study/results.hpp BandSelection::all_band). Lengths in m; z_surf has one value per column
// (g.ny), e.g. from window_surface. Throws std::invalid_argument for a bad grid, z_surf.size() !=
// ny, d_mean not positive and finite or negative margins.
inline constexpr double kBulkAboveFloorDp = 1.0, kBulkBelowSurfaceDp = 2.0, kBulkFromWallDp = 1.0;
struct BulkGeometry {
  double d_mean = 0;     // m
  double floor_top = 0;  // m, the top of the glued floor layer (the floor itself without one)
  // m, the inner faces of the side walls' glued layers (the walls themselves without them);
  // -inf / +inf: no side walls.
  double wall_lo = -std::numeric_limits<double>::infinity();
  double wall_hi = std::numeric_limits<double>::infinity();
  double above_floor_dp = kBulkAboveFloorDp, below_surface_dp = kBulkBelowSurfaceDp,
         from_wall_dp = kBulkFromWallDp;
};
std::vector<std::uint8_t> geometric_bulk_cells(const FieldGrid& g, const BulkGeometry& b,
                                               const std::vector<double>& z_surf);

// The bulk geometry of a scene, with d_mean its mean diameter: for a [cell], the floor's and side
// walls' glued layers glued_layer_depth (engine/cell.hpp) inside the domain's floor and side walls
// (rough walls; flat ones: the walls themselves); without a [cell], the domain's bottom and no
// side walls.
BulkGeometry scene_bulk_geometry(const Scene& scene, double d_mean);

// The surface over a field window at the grid's column centres, for geometric_bulk_cells: each
// strip's z_surf (profiles: samples x strips, row-major, as /surface/z_surf) averaged over the
// samples with t in [t0, t1] (to rounding; NaN samples left out), or, when no sample lies inside,
// the last sample before t1; then linearly interpolated at each column centre y0 + (j + 1/2) dy
// between the two strips around it (a strip's own value on its centre, the end strip's beyond
// the first or last centre). A strip without a finite sample is NaN, and so is a column
// interpolated from it. All
// NaN without a sample at or before t1. The window average (not the profile at the window's
// end) because the fields themselves are window averages. Throws std::invalid_argument for a bad
// grid, fewer than 1 strip, strip_y not increasing or profiles.size() != samples x strips.
std::vector<double> window_surface(const std::vector<double>& strip_y,
                                   const std::vector<double>& profiles,
                                   const std::vector<double>& t, double t0, double t1,
                                   const FieldGrid& g);

// The old, φ-based bulk (kept as an option; the defaults use geometric_bulk_cells): 1 where φ of
// the cell and of the cells directly above and below it are all at least `fraction` of the median
// φ of the cells holding material (φ > 0); the grid's top and bottom rows are never bulk. It
// selects cells on the outcome (a dilated band cell below 0.75 x the median is dropped with its
// neighbours), which flattens the φ(Bo_loc) slope and biases Bo_c upward. Throws
// std::invalid_argument if phi.size() != ny * nz.
std::vector<std::uint8_t> bulk_cells(const std::vector<double>& phi, const FieldGrid& g,
                                     double fraction = 0.75);

// Shear-band mask (paper eq. 8): 1 for the cells of row k with ε̇(k, j) >= 0.8 max_j ε̇(k, j).
// NaN cells are never in the band and do not enter the max; a row whose max is NaN (all NaN) or
// not > 0 (no shear at that height) has no band. Throws std::invalid_argument if
// eps.size() != ny * nz.
std::vector<std::uint8_t> shear_band(const std::vector<double>& eps, const FieldGrid& g,
                                     double fraction = 0.8);

}  // namespace wetdem

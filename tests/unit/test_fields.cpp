// Coarse-grained fields (PHYSICS.md §5) against closed forms: the packing fraction of periodic
// simple-cubic lattices (aligned and shifted: volume conservation), linear velocity fields whose
// cell averages and strain rate are known exactly, the mass weighting over particles and over
// samples, empty and nearly empty cells, and the shear-band mask (paper eq. 8) on an erf profile
// against the band of its analytic derivative.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <limits>
#include <numbers>
#include <vector>

#include "engine/observers/fields.hpp"

using namespace wetdem;

namespace {

constexpr double a = 1e-3;         // lattice constant [m]
constexpr double R = 0.45 * a;     // sphere radius
constexpr double rho = 2000;       // density [kg/m^3]
const double phi_sc = 4 * std::numbers::pi * 0.45 * 0.45 * 0.45 / 3;  // SC packing, R = 0.45 a
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

std::size_t idx(const FieldGrid& g, int k, int j) {
  return static_cast<std::size_t>(k) * g.ny + j;
}

// Simple-cubic lattice: nx spheres per x-column at x = (i + 1/2) a, and y = sy + iy a,
// z = sz + iz a for iy in [iy0, iy1), iz in [iz0, iz1). Velocity from vel(centre).
template <class F>
Particles lattice(int nx, double sy, int iy0, int iy1, double sz, int iz0, int iz1, F vel,
                  double density = rho) {
  Particles p;
  for (int iz = iz0; iz < iz1; ++iz)
    for (int iy = iy0; iy < iy1; ++iy)
      for (int ix = 0; ix < nx; ++ix) {
        const Vec3 c{(ix + 0.5) * a, sy + iy * a, sz + iz * a};
        p.add(static_cast<std::int64_t>(p.size()), 0, R, density, c, vel(c), {}, false);
      }
  return p;
}

Vec3 at_rest(const Vec3&) { return {}; }

double max_abs_dev(const std::vector<double>& f, double ref) {
  double e = 0;
  for (double v : f) e = std::max(e, std::abs(v - ref));
  return e;
}

}  // namespace

// Source: SC lattice, one sphere of radius 0.45 a per a³ cell, lies wholly in its cell:
// φ = (4π/3) 0.45³ = 0.3817035... exactly. Tolerance 1e-12 absolute (φ ~ 0.4; the overlap volume
// is exact to a few ε R³, sphere_box.hpp).
TEST(Fields, AlignedSimpleCubicLattice) {
  const FieldGrid g{0, a, 6, 0, a, 5, 2 * a};  // lx = 2a: two spheres per x-column
  FieldAccumulator acc(g);
  acc.add_sample(lattice(2, 0.5 * a, 0, 6, 0.5 * a, 0, 5, at_rest));
  EXPECT_EQ(acc.samples(), 1u);
  const auto phi = acc.phi();
  ASSERT_EQ(phi.size(), 30u);
  const double err = max_abs_dev(phi, phi_sc);
  EXPECT_LT(err, 1e-12) << "max |phi - phi_sc| = " << err;
  std::printf("aligned SC: max |phi - phi_sc| = %.2e\n", err);
  for (double m : acc.mass_samples()) EXPECT_EQ(m, 1);
}

// Source: volume conservation. The lattice is shifted off the cells and extends two lattice
// constants beyond the grid (its periodic images), so the grid is strictly inside the packing.
// (1) Cells of size a x a each hold one period of the pattern: φ = φ_sc in EVERY cell.
// (2) Cells 0.7a x 1.3a cut spheres anywhere, so single cells differ, but the grid spans 7a x 13a,
// a whole number of periods: the mean φ over the grid is φ_sc. Tolerance 1e-12 absolute.
TEST(Fields, ShiftedLatticeConservesVolume) {
  const double sy = 0.3 * a, sz = 0.17 * a;
  const Particles p = lattice(1, sy, -2, 16, sz, -2, 16, at_rest);
  {
    const FieldGrid g{0.05 * a, a, 10, -0.2 * a, a, 10, a};
    FieldAccumulator acc(g);
    acc.add_sample(p);
    const double err = max_abs_dev(acc.phi(), phi_sc);
    EXPECT_LT(err, 1e-12) << "max |phi - phi_sc| (a x a cells) = " << err;
    std::printf("shifted SC, a x a cells: max |phi - phi_sc| = %.2e\n", err);
  }
  {
    const FieldGrid g{0.123 * a, 0.7 * a, 10, -0.31 * a, 1.3 * a, 10, a};
    FieldAccumulator acc(g);
    acc.add_sample(p);
    const auto phi = acc.phi();
    double mean = 0, lo = 1, hi = 0;
    for (double f : phi) mean += f, lo = std::min(lo, f), hi = std::max(hi, f);
    mean /= static_cast<double>(phi.size());
    EXPECT_NEAR(mean, phi_sc, 1e-12) << "mean phi error " << mean - phi_sc;
    EXPECT_GT(hi - lo, 1e-3);  // the cells really cut spheres differently
    std::printf("shifted SC, 0.7a x 1.3a cells: |mean phi - phi_sc| = %.2e (cells span %.3f..%.3f)\n",
                std::abs(mean - phi_sc), lo, hi);
  }
}

// Source: every sphere in a lattice periodic in z with period a moves with vx = G z_i. A cell
// [z_k, z_k + a] holds one period of the pattern, translated by a from the cell below, so its
// mass-weighted mean z is z_k + c with the same c in every cell: vx(k) = G (z_k + c), linear with
// step G dz; aligned cells (sphere centred in the cell) give c = a/2 exactly. Central and
// one-sided differences are exact for linear data, so ε̇ = ½ |∂_z vx| = G/2 in every cell.
// Tolerance 1e-10 relative (rounding of sums of ~10 terms).
TEST(Fields, LinearShearInZ) {
  const double G = 37.0;  // [1/s]
  const auto vel = [G](const Vec3& c) { return Vec3{G * c.z, 0, 0}; };
  // Aligned: vx = G z_centre exactly.
  {
    const FieldGrid g{0, a, 4, 0, a, 8, a};
    FieldAccumulator acc(g);
    acc.add_sample(lattice(1, 0.5 * a, 0, 4, 0.5 * a, 0, 8, vel));
    const auto vx = acc.velocity(0);
    for (int k = 0; k < g.nz; ++k)
      for (int j = 0; j < g.ny; ++j) {
        const double ref = G * (k + 0.5) * a;
        EXPECT_NEAR(vx[idx(g, k, j)], ref, 1e-10 * ref) << k << " " << j;
      }
  }
  // Shifted: spheres cross the cell faces.
  const FieldGrid g{0.1 * a, a, 5, 0.05 * a, a, 8, a};
  FieldAccumulator acc(g);
  acc.add_sample(lattice(1, 0.21 * a, -2, 8, 0.37 * a, -2, 11, vel));
  const auto vx = acc.velocity(0), vy = acc.velocity(1), vz = acc.velocity(2);
  double err_step = 0, err_eps = 0;
  for (int k = 0; k + 1 < g.nz; ++k)
    for (int j = 0; j < g.ny; ++j) {
      const double step = vx[idx(g, k + 1, j)] - vx[idx(g, k, j)];
      err_step = std::max(err_step, std::abs(step / (G * a) - 1));
    }
  const auto eps = strain_rate(vx, g);
  for (double e : eps) err_eps = std::max(err_eps, std::abs(e / (G / 2) - 1));
  EXPECT_LT(err_step, 1e-10) << "linearity, relative error of the step " << err_step;
  EXPECT_LT(err_eps, 1e-10) << "strain rate, relative error " << err_eps;
  for (std::size_t q = 0; q < vx.size(); ++q) {
    EXPECT_EQ(vy[q], 0);
    EXPECT_EQ(vz[q], 0);
  }
  std::printf("vx = G z: step rel. err %.2e, strain-rate rel. err %.2e\n", err_step, err_eps);
}

// Source: as LinearShearInZ with the roles of y and z exchanged: vx = G y_i, ε̇ = ½ |∂_y vx| = G/2.
// Tolerance 1e-10 relative.
TEST(Fields, LinearShearInY) {
  const double G = -12.5;
  const auto vel = [G](const Vec3& c) { return Vec3{G * c.y, 0, 0}; };
  const FieldGrid g{-0.4 * a, a, 9, 0.2 * a, a, 4, a};
  FieldAccumulator acc(g);
  acc.add_sample(lattice(1, 0.66 * a, -3, 12, 0.1 * a, -2, 7, vel));
  const auto vx = acc.velocity(0);
  double err_step = 0, err_eps = 0;
  for (int k = 0; k < g.nz; ++k)
    for (int j = 0; j + 1 < g.ny; ++j) {
      const double step = vx[idx(g, k, j + 1)] - vx[idx(g, k, j)];
      err_step = std::max(err_step, std::abs(step / (G * a) - 1));
    }
  for (double e : strain_rate(vx, g)) err_eps = std::max(err_eps, std::abs(e / (std::abs(G) / 2) - 1));
  EXPECT_LT(err_step, 1e-10) << err_step;
  EXPECT_LT(err_eps, 1e-10) << "strain rate, relative error " << err_eps;
  std::printf("vx = G y: step rel. err %.2e, strain-rate rel. err %.2e\n", err_step, err_eps);
}

// Source: definition of the time average (momentum sum / mass sum over samples). The same
// configuration sampled with two velocity fields weighs both equally: the average is their mean,
// and every cell was filled in both samples. Tolerance 1e-12 relative.
TEST(Fields, TwoSamplesAverageToTheirMean) {
  const FieldGrid g{0.1 * a, a, 4, 0.1 * a, a, 4, a};
  const auto v1 = [](const Vec3& c) { return Vec3{0.5 + 100 * c.z, -0.2, 0.1}; };
  const auto v2 = [](const Vec3& c) { return Vec3{-0.1 + 300 * c.z, 0.6, 0.1}; };
  FieldAccumulator acc(g), one(g), two(g);
  const Particles p1 = lattice(1, 0.3 * a, -2, 7, 0.4 * a, -2, 7, v1);
  const Particles p2 = lattice(1, 0.3 * a, -2, 7, 0.4 * a, -2, 7, v2);
  acc.add_sample(p1), acc.add_sample(p2), one.add_sample(p1), two.add_sample(p2);
  EXPECT_EQ(acc.samples(), 2u);
  for (int axis = 0; axis < 3; ++axis) {
    const auto m = acc.velocity(axis), a1 = one.velocity(axis), a2 = two.velocity(axis);
    for (std::size_t q = 0; q < m.size(); ++q) {
      const double ref = 0.5 * (a1[q] + a2[q]);
      EXPECT_NEAR(m[q], ref, 1e-12 * std::abs(ref) + 1e-300) << axis << " " << q;
    }
  }
  // y velocity: -0.2 and 0.6 everywhere, mean 0.2.
  for (double v : acc.velocity(1)) EXPECT_NEAR(v, 0.2, 1e-12);
  for (double f : acc.phi()) EXPECT_NEAR(f, phi_sc, 1e-12);
  for (double s : acc.mass_samples()) EXPECT_EQ(s, 2);
}

// Source: momentum / mass. Two equal spheres in one cell with densities 1000 and 3000 kg/m³ and
// vx = 1 and 0 give vx = 1000 / 4000 = 0.25 (a volume-weighted mean would give 0.5). A fixed
// particle in the same cell moving at 100 m/s counts for neither φ nor v. Over two samples, the
// second with a heavier particle at rest, the cell's mean is the pooled momentum / mass, not the
// mean of the two sample means. Tolerance 1e-12.
TEST(Fields, MassWeightingAndFixedParticles) {
  const FieldGrid g{0, 4 * a, 1, 0, 4 * a, 1, 2 * a};
  Particles p;
  p.add(0, 0, R, 1000, {0.5 * a, 2 * a, 2 * a}, {1, 0, 0}, {}, false);
  p.add(1, 0, R, 3000, {1.5 * a, 2 * a, 2 * a}, {0, 0, 0}, {}, false);
  p.add(2, 0, R, 3000, {1.0 * a, 1 * a, 1 * a}, {100, 0, 0}, {}, true);
  FieldAccumulator acc(g);
  acc.add_sample(p);
  const double V = 4 * std::numbers::pi * R * R * R / 3;
  EXPECT_NEAR(acc.velocity(0)[0], 0.25, 1e-12);
  EXPECT_NEAR(acc.phi()[0], 2 * V / (2 * a * 16 * a * a), 1e-12);
  // Second sample: one sphere of density 4000 at rest. Pooled: momentum 1000 V, mass 8000 V.
  Particles q;
  q.add(0, 0, R, 4000, {a, 2 * a, 2 * a}, {0, 0, 0}, {}, false);
  acc.add_sample(q);
  EXPECT_NEAR(acc.velocity(0)[0], 0.125, 1e-12);
}

// Source: definition. Cells no particle reaches have φ = 0 exactly, velocity NaN (not 0) and
// mass_samples 0; a cell with a sliver of a sphere (φ < min_phi = 0.01) is NaN too, while its
// mass_samples counts it; the strain rate next to a NaN cell is NaN. Before any sample, φ and v
// are NaN.
TEST(Fields, EmptyCellsAreNaN) {
  const FieldGrid g{0, a, 5, 0, a, 5, a};
  FieldAccumulator acc(g);
  for (double f : acc.phi()) EXPECT_TRUE(std::isnan(f));
  for (double v : acc.velocity(0)) EXPECT_TRUE(std::isnan(v));
  Particles p;
  // Sphere in cell (k=2, j=2), reaching 0.01 a into cell j = 3: a cap of height 0.01 a.
  p.add(0, 0, R, rho, {0.5 * a, 3 * a - R + 0.01 * a, 2.5 * a}, {2, 0, 0}, {}, false);
  acc.add_sample(p);
  const auto phi = acc.phi(), vx = acc.velocity(0), hits = acc.mass_samples();
  const auto eps = strain_rate(vx, g);
  for (int k = 0; k < 5; ++k)
    for (int j = 0; j < 5; ++j) {
      const std::size_t q = idx(g, k, j);
      if (k == 2 && j == 2) {
        EXPECT_GT(phi[q], 0.3);
        EXPECT_NEAR(vx[q], 2, 1e-12);
        EXPECT_EQ(hits[q], 1);
      } else if (k == 2 && j == 3) {
        EXPECT_GT(phi[q], 0);
        EXPECT_LT(phi[q], 0.01);
        EXPECT_TRUE(std::isnan(vx[q])) << "sliver cell must be NaN, got " << vx[q];
        EXPECT_EQ(hits[q], 1);
      } else {
        EXPECT_EQ(phi[q], 0) << k << " " << j;
        EXPECT_TRUE(std::isnan(vx[q])) << k << " " << j << " got " << vx[q];
        EXPECT_EQ(hits[q], 0);
      }
      EXPECT_TRUE(std::isnan(eps[q])) << k << " " << j;  // every stencil touches a NaN cell
    }
  EXPECT_THROW(acc.velocity(3), std::out_of_range);
  EXPECT_THROW(FieldAccumulator(FieldGrid{0, 0, 5, 0, a, 5, a}), std::invalid_argument);
}

// Source: NaN rules of strain_rate / shear_band (header). Row 0: [NaN, 1, 2, 1.7, NaN] -> band
// {2, 1.7} (1.7 >= 1.6 > 1); row 1 all NaN: no band; row 2 all zero: no shear, no band.
TEST(Fields, ShearBandNaNRules) {
  const FieldGrid g{0, 1, 5, 0, 1, 3, 1};
  const std::vector<double> eps{kNaN, 1, 2, 1.7, kNaN, kNaN, kNaN, kNaN, kNaN, kNaN, 0, 0, 0, 0, 0};
  const auto band = shear_band(eps, g);
  const std::vector<std::uint8_t> ref{0, 0, 1, 1, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0};
  EXPECT_EQ(band, ref);
  // A NaN in the stencil makes the strain rate NaN; elsewhere the linear profile gives 1/2.
  std::vector<double> vx{0, 1, 2, 3, 4, 0, 1, kNaN, 3, 4, 0, 1, 2, 3, 4};
  const auto e = strain_rate(vx, g);
  EXPECT_DOUBLE_EQ(e[0], 0.5);
  EXPECT_TRUE(std::isnan(e[1 * 5 + 7 - 5]));  // (k=1, j=2) itself
  EXPECT_TRUE(std::isnan(e[0 * 5 + 2]));      // (k=0, j=2): d/dz one-sided uses (1, 2)
  EXPECT_TRUE(std::isnan(e[1 * 5 + 1]));      // (k=1, j=1): d/dy central uses (1, 2)
  EXPECT_DOUBLE_EQ(e[1 * 5 + 0], 0.5);        // (k=1, j=0): stencil (1,0),(1,1),(0,0),(2,0)
}

// Source: paper eq. 8 on vx(y, z) = (V/2) erf((y - yc)/W(z)), W = W0 + W1 z, sampled at cell
// centres. Analytic ∂_y vx = V/(√π W) e^{-u²}, ∂_z vx = -V/√π e^{-u²} u W'/W, u = (y - yc)/W.
// Checks: (1) the mask is exactly {ε̇ >= 0.8 max_j ε̇} row by row (direct evaluation);
// (2) against the band of the analytic ε̇ at the cell centres, cells may differ only at the band
// edges (a cell whose y-neighbour has the other analytic mask value); (3) the band is contiguous
// and centred on yc (mirror-symmetric, as the grid is symmetric about yc); (4) it widens with W.
TEST(Fields, ShearBandOfErfProfile) {
  const double V = 0.16, W0 = 4, W1 = 0.3, yc = 30;
  const FieldGrid g{0, 1, 60, 0, 1, 20, 1};
  std::vector<double> vx(60 * 20), eps_a(vx.size());
  for (int k = 0; k < g.nz; ++k)
    for (int j = 0; j < g.ny; ++j) {
      const double y = j + 0.5, z = k + 0.5, W = W0 + W1 * z, u = (y - yc) / W;
      vx[idx(g, k, j)] = V / 2 * std::erf(u);
      const double gy = V / (std::sqrt(std::numbers::pi) * W) * std::exp(-u * u);
      const double gz = -V / std::sqrt(std::numbers::pi) * std::exp(-u * u) * u * W1 / W;
      eps_a[idx(g, k, j)] = 0.5 * std::sqrt(gy * gy + gz * gz);
    }
  const auto eps = strain_rate(vx, g);
  const auto band = shear_band(eps, g), band_a = shear_band(eps_a, g);
  int mismatches = 0;
  std::vector<int> width(g.nz, 0);
  for (int k = 0; k < g.nz; ++k) {
    double mx = 0;
    for (int j = 0; j < g.ny; ++j) mx = std::max(mx, eps[idx(g, k, j)]);
    int first = -1, last = -1;
    for (int j = 0; j < g.ny; ++j) {
      const std::size_t q = idx(g, k, j);
      EXPECT_EQ(band[q], eps[q] >= 0.8 * mx ? 1 : 0) << k << " " << j;
      EXPECT_EQ(band[q], band[idx(g, k, g.ny - 1 - j)]) << "not symmetric about yc: " << k;
      if (band[q] != band_a[q]) {
        ++mismatches;
        const bool edge = (j > 0 && band_a[q - 1] != band_a[q]) ||
                          (j + 1 < g.ny && band_a[q + 1] != band_a[q]);
        EXPECT_TRUE(edge) << "mismatch away from the band edge at " << k << " " << j;
      }
      if (band[q]) {
        if (first < 0) first = j;
        last = j;
      }
    }
    ASSERT_GE(first, 0) << "empty band in row " << k;
    for (int j = first; j <= last; ++j) EXPECT_EQ(band[idx(g, k, j)], 1) << "gap in row " << k;
    EXPECT_DOUBLE_EQ(0.5 * (first + last + 1), yc) << "band centre, row " << k;
    width[k] = last - first + 1;
  }
  EXPECT_GT(width[g.nz - 1], width[0]);
  std::printf("erf band: %d edge mismatches of %d cells; widths %d (bottom) .. %d (top)\n",
              mismatches, g.ny * g.nz, width[0], width[g.nz - 1]);
}

// bulk_cells: a bed of φ = 0.6 under a half-filled surface row and an empty top row; the bulk
// excludes the surface row, the row under it stays bulk only where the row above is dense, and
// the grid's top and bottom rows are never bulk (they have no neighbour on one side).
TEST(BulkCells, SurfaceFloorAndEdgesAreNotBulk) {
  wetdem::FieldGrid g;
  g.ny = 3, g.nz = 6, g.dy = g.dz = 1e-3, g.lx = 1e-2;
  std::vector<double> phi(18, 0.6);
  for (int j = 0; j < 3; ++j) phi[4 * 3 + j] = (j == 1 ? 0.6 : 0.2);  // row 4: a partial surface
  for (int j = 0; j < 3; ++j) phi[5 * 3 + j] = std::nan("");          // row 5: empty (NaN)
  const auto bulk = wetdem::bulk_cells(phi, g);
  for (int j = 0; j < 3; ++j) {
    EXPECT_EQ(bulk[0 * 3 + j], 0) << "bottom row";
    EXPECT_EQ(bulk[1 * 3 + j], 1);
    EXPECT_EQ(bulk[2 * 3 + j], 1);
    EXPECT_EQ(bulk[3 * 3 + j], j == 1 ? 1 : 0) << "under the partial surface";
    EXPECT_EQ(bulk[4 * 3 + j], 0) << "the surface row";
    EXPECT_EQ(bulk[5 * 3 + j], 0);
  }
  EXPECT_THROW(wetdem::bulk_cells(std::vector<double>(5, 0.6), g), std::invalid_argument);
}

// geometric_bulk_cells on a synthetic grid with a known floor and surface: 4 columns x 10 rows of
// 1 mm from z = 0, the glued floor's top at 1.24 mm, d_mean 1 mm, no side walls. A cell is bulk
// when its centre (k + 0.5) mm is >= 2.24 mm (rows k >= 2) and <= z_surf - 2 mm. Surfaces 8.0,
// 7.4, NaN, 5.5 mm: column 0 up to 6.0 mm (k <= 5), column 1 up to 5.4 (k <= 4), column 2 none (no
// surface known), column 3 up to 3.5 mm (k <= 3: the bound is inclusive, 3.5 <= 3.5).
TEST(GeometricBulk, KnownFloorAndSurface) {
  wetdem::FieldGrid g;
  g.ny = 4, g.nz = 10, g.dy = g.dz = 1e-3, g.lx = 1e-2;
  const std::vector<double> z_surf{8.0e-3, 7.4e-3, std::nan(""), 5.5e-3};
  wetdem::BulkGeometry geo;
  geo.d_mean = 1e-3;
  geo.floor_top = 1.24e-3;
  const auto bulk = wetdem::geometric_bulk_cells(g, geo, z_surf);
  const int top[4] = {5, 4, -1, 3};
  int n = 0;
  for (int k = 0; k < g.nz; ++k)
    for (int j = 0; j < g.ny; ++j) {
      EXPECT_EQ(bulk[k * 4 + j], k >= 2 && k <= top[j]) << "k " << k << " j " << j;
      n += bulk[k * 4 + j];
    }
  EXPECT_EQ(n, 4 + 3 + 0 + 2);
  // Other margins: 0 d_p above the floor admits row 1 (1.5 >= 1.24), 3 d_p under the surface
  // drops the top bulk row of each column.
  wetdem::BulkGeometry wide = geo;
  wide.above_floor_dp = 0, wide.below_surface_dp = 3;
  const auto w = wetdem::geometric_bulk_cells(g, wide, z_surf);
  EXPECT_EQ(w[1 * 4 + 0], 1);
  EXPECT_EQ(w[5 * 4 + 0], 0);
  EXPECT_EQ(w[4 * 4 + 0], 1);
  // Side walls' glued layers with inner faces at 0.2 and 3.6 mm: columns whose centre lies within
  // 1 d_p of them (0.5 < 1.2, 3.5 > 2.6) are not bulk; columns 1 and 2 (1.5, 2.5) may be.
  wetdem::BulkGeometry walls = geo;
  walls.wall_lo = 0.2e-3, walls.wall_hi = 3.6e-3;
  const auto v = wetdem::geometric_bulk_cells(g, walls, z_surf);
  for (int k = 0; k < g.nz; ++k) {
    EXPECT_EQ(v[k * 4 + 0], 0);
    EXPECT_EQ(v[k * 4 + 1], bulk[k * 4 + 1]);
    EXPECT_EQ(v[k * 4 + 3], 0);
  }
  // A flat floor (top at 0) and a grid offset in z: the centres move with z0.
  g.z0 = 0.25e-3;
  geo.floor_top = 0;
  const auto shifted = wetdem::geometric_bulk_cells(g, geo, z_surf);
  EXPECT_EQ(shifted[0 * 4 + 0], 0);  // 0.75 mm < 1 mm
  EXPECT_EQ(shifted[1 * 4 + 0], 1);  // 1.75 mm
  EXPECT_EQ(shifted[5 * 4 + 0], 1);  // 5.75 <= 6.0
  EXPECT_EQ(shifted[6 * 4 + 0], 0);
  EXPECT_THROW(wetdem::geometric_bulk_cells(g, geo, {1, 2}), std::invalid_argument);
  wetdem::BulkGeometry bad = geo;
  bad.d_mean = 0;
  EXPECT_THROW(wetdem::geometric_bulk_cells(g, bad, z_surf), std::invalid_argument);
  bad = geo;
  bad.above_floor_dp = -1;
  EXPECT_THROW(wetdem::geometric_bulk_cells(g, bad, z_surf), std::invalid_argument);
}

// window_surface: 3 strips at y = 1, 3, 5 mm; samples at t = 0, 1, 2, 3 s. Over [1, 2] the strips
// average 4, 6 and 10 mm (strip 2 has a NaN sample, left out); the 6 columns of 1 mm centred at
// 0.5 .. 5.5 mm interpolate linearly between strip centres and take the end strips' values
// beyond them.
TEST(WindowSurface, AverageOverTheWindowAndInterpolateAtColumns) {
  wetdem::FieldGrid g;
  g.ny = 6, g.nz = 2, g.dy = g.dz = 1e-3, g.lx = 1e-2;
  const std::vector<double> y{1e-3, 3e-3, 5e-3}, t{0, 1, 2, 3};
  const std::vector<double> prof{0,     0,     0,             // t = 0: outside
                                 3e-3,  5e-3,  10e-3,         // t = 1
                                 5e-3,  7e-3,  std::nan(""),  // t = 2
                                 99e-3, 99e-3, 99e-3};        // t = 3: outside
  const auto z = wetdem::window_surface(y, prof, t, 1, 2, g);
  const std::vector<double> expect{4e-3, 4.5e-3, 5.5e-3, 7e-3, 9e-3, 10e-3};
  ASSERT_EQ(z.size(), 6u);
  for (std::size_t j = 0; j < 6; ++j) EXPECT_NEAR(z[j], expect[j], 1e-15) << j;
  // A window between samples: the last sample before its end (t = 2 for [2.2, 2.8]), whose NaN
  // strip makes the columns beyond the middle strip NaN.
  const auto between = wetdem::window_surface(y, prof, t, 2.2, 2.8, g);
  EXPECT_NEAR(between[0], 5e-3, 1e-15);
  EXPECT_NEAR(between[2], 6.5e-3, 1e-15);
  EXPECT_TRUE(std::isnan(between[3]));
  EXPECT_TRUE(std::isnan(between[5]));
  // Before the first sample: nothing known.
  const auto early = wetdem::window_surface(y, prof, t, -2, -1, g);
  for (double v : early) EXPECT_TRUE(std::isnan(v));
  EXPECT_THROW(wetdem::window_surface(y, {1, 2}, t, 0, 1, g), std::invalid_argument);
  EXPECT_THROW(wetdem::window_surface({2e-3, 1e-3, 3e-3}, prof, t, 0, 1, g), std::invalid_argument);
}

// scene_bulk_geometry: a rough cell's glued layers are diameter_max deep on the floor and on both
// side walls (engine/cell.hpp glued_layer_depth), a flat cell's walls are the faces themselves,
// and a scene without a cell has its domain's bottom and no side walls.
TEST(GeometricBulk, GeometryOfAScene) {
  wetdem::Scene s;
  s.domain_min = {0, 0, 0};
  s.domain_max = {10e-3, 24e-3, 12e-3};
  s.cell = wetdem::CellSpec{};  // rough, diameter_max 1.24 mm
  wetdem::BulkGeometry b = wetdem::scene_bulk_geometry(s, 1.035e-3);
  EXPECT_EQ(b.d_mean, 1.035e-3);
  EXPECT_EQ(b.floor_top, 1.24e-3);
  EXPECT_EQ(b.wall_lo, 1.24e-3);
  EXPECT_EQ(b.wall_hi, 24e-3 - 1.24e-3);
  s.cell->rough_walls = false;
  b = wetdem::scene_bulk_geometry(s, 1.035e-3);
  EXPECT_EQ(b.floor_top, 0);
  EXPECT_EQ(b.wall_lo, 0);
  EXPECT_EQ(b.wall_hi, 24e-3);
  s.cell.reset();
  s.domain_min.z = -1e-3;
  b = wetdem::scene_bulk_geometry(s, 1e-3);
  EXPECT_EQ(b.floor_top, -1e-3);
  EXPECT_TRUE(std::isinf(b.wall_lo) && b.wall_lo < 0);
  EXPECT_TRUE(std::isinf(b.wall_hi) && b.wall_hi > 0);
}

#include "engine/contact/batch.hpp"

#include <cmath>

#include "engine/contact/model.hpp"

// This file is compiled with instruction scheduling before register allocation (CMakeLists.txt):
// each lane is a long chain of dependent square roots and divisions, and GCC, which leaves
// scheduling to the processor on x86, would emit the chains one after another; interleaved, the
// processor's window holds more independent work. Scheduling does not change results.

namespace wetdem {

namespace {

// One contact: the geometry, then the laws (model.hpp) in LaneArithmetic. Inlined into the
// `omp simd` loop: a call there, or a local vector whose address a call takes, would keep the
// loop from vectorising.
template <bool Rolling, bool Capillary, bool Uniform>
[[gnu::always_inline]] inline void lane(ContactBatch& b, const PairParams* tab, double dt, int l) {
  const PairParams& pp = Uniform ? tab[0] : tab[b.param[l]];
  const double ri = b.ri[l], rj = b.rj[l];
  const double dx = b.dx[l], dy = b.dy[l], dz = b.dz[l];
  // Geometry. 1/dist = dist / r2 and R* = R_i R_j / (R_i + R_j): the divisions run beside the
  // square root instead of after it.
  const double r2 = dx * dx + dy * dy + dz * dz;
  const double rsum = ri + rj;
  const double inv_r2 = 1.0 / r2;
  const double r_star = ri * rj / rsum;
  const double dist = std::sqrt(r2);
  const double s = dist * inv_r2;
  const double nx = s * dx, ny = s * dy, nz = s * dz;
  const double xi = rsum - dist;
  const double li = ri - 0.5 * xi, lj = rj - 0.5 * xi;
  const double wix = b.wix[l], wiy = b.wiy[l], wiz = b.wiz[l];
  const double wjx = b.wjx[l], wjy = b.wjy[l], wjz = b.wjz[l];
  const double ax = li * wix + lj * wjx, ay = li * wiy + lj * wjy, az = li * wiz + lj * wjz;
  // v_rel = (v_i - v_j) - (l_i w_i + l_j w_j) x n
  const double vrx = b.vx[l] - (ay * nz - az * ny);
  const double vry = b.vy[l] - (az * nx - ax * nz);
  const double vrz = b.vz[l] - (ax * ny - ay * nx);

  std::int64_t redo = 0;
  Vec3 ft{b.ftx[l], b.fty[l], b.ftz[l]}, xr;
  if constexpr (Rolling) xr = {b.xrx[l], b.xry[l], b.xrz[l]};
  const Contact c = touching_laws<ContactModel<Rolling, Capillary>, LaneArithmetic>(
      pp, ft, xr, Vec3{nx, ny, nz}, Vec3{vrx, vry, vrz}, Vec3{wix - wjx, wiy - wjy, wiz - wjz},
      xi, r_star, dt, redo);
  b.fx[l] = c.f.x;
  b.fy[l] = c.f.y;
  b.fz[l] = c.f.z;
  b.ftx_out[l] = ft.x;
  b.fty_out[l] = ft.y;
  b.ftz_out[l] = ft.z;
  if constexpr (Rolling) {
    b.xrx_out[l] = xr.x;
    b.xry_out[l] = xr.y;
    b.xrz_out[l] = xr.z;
  }
  const double rtx = c.rolling_torque.x, rty = c.rolling_torque.y, rtz = c.rolling_torque.z;
  const double cx = c.n_x_ft.x, cy = c.n_x_ft.y, cz = c.n_x_ft.z;
  b.tix[l] = rtx - ri * cx;
  b.tiy[l] = rty - ri * cy;
  b.tiz[l] = rtz - ri * cz;
  b.tjx[l] = rtx + rj * cx;
  b.tjy[l] = rty + rj * cy;
  b.tjz[l] = rtz + rj * cz;
  b.redo[l] = redo;
}

}  // namespace

template <bool Rolling, bool Capillary, bool Uniform>
void evaluate_batch(ContactBatch& b, const PairParams* tab, double dt) {
  const int n = b.n;
#pragma omp simd
  for (int l = 0; l < n; ++l) lane<Rolling, Capillary, Uniform>(b, tab, dt, l);
}

template void evaluate_batch<false, false, false>(ContactBatch&, const PairParams*, double);
template void evaluate_batch<false, false, true>(ContactBatch&, const PairParams*, double);
template void evaluate_batch<false, true, false>(ContactBatch&, const PairParams*, double);
template void evaluate_batch<false, true, true>(ContactBatch&, const PairParams*, double);
template void evaluate_batch<true, false, false>(ContactBatch&, const PairParams*, double);
template void evaluate_batch<true, false, true>(ContactBatch&, const PairParams*, double);
template void evaluate_batch<true, true, false>(ContactBatch&, const PairParams*, double);
template void evaluate_batch<true, true, true>(ContactBatch&, const PairParams*, double);

}  // namespace wetdem

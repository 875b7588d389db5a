#include "engine/contact/batch.hpp"

#include <cmath>

#include "engine/contact/willett.hpp"

// This file is compiled with instruction scheduling before register allocation (CMakeLists.txt):
// each lane is a long chain of dependent square roots and divisions, and GCC, which leaves
// scheduling to the processor on x86, would emit the chains one after another; interleaved, the
// processor's window holds more independent work. Scheduling does not change results.

namespace wetdem {

template <bool Rolling, bool Capillary, bool Uniform>
void evaluate_batch(ContactBatch& b, const PairParams* tab, double dt) {
  const int n = b.n;
#pragma omp simd
  for (int l = 0; l < n; ++l) {
    const PairParams& pp = Uniform ? tab[0] : tab[b.param[l]];
    const double e_star = pp.e_star, g_star = pp.g_star, a_n = pp.a_n, a_t = pp.a_t;
    const double mu_s = pp.mu_s;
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

    // Normal (HertzNormal::evaluate_at_radius).
    const double vn = vrx * nx + vry * ny + vrz * nz;
    const double vtx = vrx - vn * nx, vty = vry - vn * ny, vtz = vrz - vn * nz;
    const double a = std::sqrt(r_star * xi);
    const double fn_raw = (4.0 / 3.0) * e_star * a * (xi + 1.5 * a_n * -vn);
    const double fn = fn_raw > 0.0 ? fn_raw : 0.0;

    // Tangential (MindlinTangential::evaluate): rotate, load, damp, cap.
    std::int64_t redo = 0;
    double hx = b.ftx[l], hy = b.fty[l], hz = b.ftz[l];
    {
      const double m2 = hx * hx + hy * hy + hz * hz;
      const double inv_m2 = 1.0 / m2;  // before n is known
      const double p = hx * nx + hy * ny + hz * nz;
      const double p2 = p * p;
      const double q = p2 * inv_m2;
      const double sc = 1.0 + q * (0.5 + 0.375 * q);
      const double sx = (hx - p * nx) * sc, sy = (hy - p * ny) * sc, sz = (hz - p * nz) * sc;
      const bool zero = m2 == 0.0;
      redo |= !zero & !(p2 < 1e-6 * m2);
      hx = zero ? hx : sx;
      hy = zero ? hy : sy;
      hz = zero ? hz : sz;
    }
    const double kdt = 8.0 * g_star * a * dt;
    hx -= kdt * vtx;
    hy -= kdt * vty;
    hz -= kdt * vtz;
    const double eta = a_t * a;
    double ftx = hx - eta * vtx, fty = hy - eta * vty, ftz = hz - eta * vtz;
    {
      const double cap = mu_s * fn;
      const double f2 = ftx * ftx + fty * fty + ftz * ftz;
      const bool slide = f2 > cap * cap;
      const double sc = cap * (std::sqrt(f2) * (1.0 / f2));  // cap / |F|, root and division side by side
      const double sx = ftx * sc, sy = fty * sc, sz = ftz * sc;
      ftx = slide ? sx : ftx;
      fty = slide ? sy : fty;
      ftz = slide ? sz : ftz;
      hx = slide ? ftx : hx;
      hy = slide ? fty : hy;
      hz = slide ? ftz : hz;
    }
    b.ftx_out[l] = hx;
    b.fty_out[l] = hy;
    b.ftz_out[l] = hz;

    double fn_total = fn;
    if constexpr (Capillary) {
      const double pull = WillettBridge::f_max(2.0 * r_star, pp.gamma_cos_theta);
      const double pulled = fn_total - pull;
      const bool bridges = (pp.gamma_cos_theta > 0) & (pp.bridge_volume > 0);  // pp.bridges()
      fn_total = bridges ? pulled : fn_total;
    }
    b.fx[l] = fn_total * nx + ftx;
    b.fy[l] = fn_total * ny + fty;
    b.fz[l] = fn_total * nz + ftz;
    const double cx = ny * ftz - nz * fty, cy = nz * ftx - nx * ftz, cz = nx * fty - ny * ftx;

    double rtx = 0.0, rty = 0.0, rtz = 0.0;
    if constexpr (Rolling) {
      // Rolling (RollingFriction::evaluate), for the lanes with mu_r > 0.
      const double mu_r = pp.mu_r;
      const bool on = mu_r > 0;
      const double wrx = wix - wjx, wry = wiy - wjy, wrz = wiz - wjz;
      const double lever = -2.0 * r_star;
      const double urx = lever * (ny * wrz - nz * wry);
      const double ury = lever * (nz * wrx - nx * wrz);
      const double urz = lever * (nx * wry - ny * wrx);
      const double gx = b.xrx[l], gy = b.xry[l], gz = b.xrz[l];
      double ex = gx, ey = gy, ez = gz;
      {
        const double m2 = gx * gx + gy * gy + gz * gz;
        const double inv_m2 = 1.0 / m2;
        const double p = gx * nx + gy * ny + gz * nz;
        const double p2 = p * p;
        const double q = p2 * inv_m2;
        const double sc = 1.0 + q * (0.5 + 0.375 * q);
        const double sx = (ex - p * nx) * sc, sy = (ey - p * ny) * sc, sz = (ez - p * nz) * sc;
        const bool zero = m2 == 0.0;
        redo |= on & !zero & !(p2 < 1e-6 * m2);
        ex = zero ? ex : sx;
        ey = zero ? ey : sy;
        ez = zero ? ez : sz;
      }
      ex += dt * urx;
      ey += dt * ury;
      ez += dt * urz;
      const double k_r = 8.0 * g_star * a;
      const double ik = -1.0 / k_r;
      const double mk = -k_r;
      double frx = mk * ex - eta * urx, fry = mk * ey - eta * ury, frz = mk * ez - eta * urz;
      {
        const double cap = mu_r * fn;
        const double f2 = frx * frx + fry * fry + frz * frz;
        const bool slide = f2 > cap * cap;
        const double sc = cap * (std::sqrt(f2) * (1.0 / f2));
        const double sx = frx * sc, sy = fry * sc, sz = frz * sc;
        frx = slide ? sx : frx;
        fry = slide ? sy : fry;
        frz = slide ? sz : frz;
        const double rx = ik * (frx + eta * urx), ry = ik * (fry + eta * ury),
                     rz = ik * (frz + eta * urz);
        ex = slide ? rx : ex;
        ey = slide ? ry : ey;
        ez = slide ? rz : ez;
      }
      b.xrx_out[l] = on ? ex : gx;
      b.xry_out[l] = on ? ey : gy;
      b.xrz_out[l] = on ? ez : gz;
      const double arm = 2.0 * r_star;
      const double tx = arm * (ny * frz - nz * fry), ty = arm * (nz * frx - nx * frz),
                   tz = arm * (nx * fry - ny * frx);
      rtx = on ? tx : 0.0;
      rty = on ? ty : 0.0;
      rtz = on ? tz : 0.0;
    }
    b.tix[l] = rtx - ri * cx;
    b.tiy[l] = rty - ri * cy;
    b.tiz[l] = rtz - ri * cz;
    b.tjx[l] = rtx + rj * cx;
    b.tjy[l] = rty + rj * cy;
    b.tjz[l] = rtz + rj * cz;
    b.redo[l] = redo;
  }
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

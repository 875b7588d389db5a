#pragma once
// A seeded GSL Mersenne Twister for the tests' synthetic data (owned: freed with the handle).
#include <gsl/gsl_rng.h>

#include <memory>

namespace wetdem::test {

using Rng = std::unique_ptr<gsl_rng, decltype(&gsl_rng_free)>;
inline Rng make_rng(unsigned long seed) {
  Rng r(gsl_rng_alloc(gsl_rng_mt19937), &gsl_rng_free);
  gsl_rng_set(r.get(), seed);
  return r;
}

}  // namespace wetdem::test

#pragma once
// Work split inside an OpenMP parallel region.
#include <omp.h>

#include <cstddef>

namespace wetdem {

// Calls f(k) for this thread's share of k in [0, count): every (team size)-th k from the thread's
// number. Each k is done by one thread, and a region given fewer threads than it asked for
// (OMP_THREAD_LIMIT, dynamic adjustment) still covers them all.
template <class F>
void for_each_share(std::size_t count, F&& f) {
  for (auto k = static_cast<std::size_t>(omp_get_thread_num()); k < count;
       k += static_cast<std::size_t>(omp_get_num_threads()))
    f(k);
}

}  // namespace wetdem

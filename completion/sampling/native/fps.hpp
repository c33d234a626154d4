// Exact iterative farthest point sampling.
//
// The arithmetic is fixed so that every kernel (scalar, AVX2) and the numpy reference in the
// tests pick the same indices: squared distances in the input's precision, summed as
// (dx*dx + dy*dy) + dz*dz with no fused multiply-add, the running minimum distance per point,
// and the first index among equal maxima. A selected point's distance is set to -1, below any
// real distance, so a cloud of duplicates still yields distinct indices.
#pragma once

#include <cstdint>
#include <cstring>
#include <limits>
#include <vector>

#include "cloud.hpp"
#include "simd.hpp"

namespace occbench {

// Structure-of-arrays copy of a cloud, padded to a multiple of 8 lanes. Padding lanes carry
// distance -inf so that they are never the farthest point.
template <class T>
struct FpsState {
    std::vector<T> x, y, z, dist;
    int64_t n = 0;

    explicit FpsState(const Cloud<T>& c) : n(c.n) {
        const int64_t padded = (c.n + 7) / 8 * 8;
        x.assign(padded, T(0));
        y.assign(padded, T(0));
        z.assign(padded, T(0));
        dist.assign(padded, -std::numeric_limits<T>::infinity());
        for (int64_t i = 0; i < c.n; ++i) {
            x[i] = c.x(i);
            y[i] = c.y(i);
            z[i] = c.z(i);
            dist[i] = std::numeric_limits<T>::infinity();
        }
    }
};

// One FPS step: lower every distance by the distance to point `last` and return the farthest.
template <class T>
int64_t fps_step_scalar(FpsState<T>& s, int64_t last) {
    const T px = s.x[last], py = s.y[last], pz = s.z[last];
    s.dist[last] = T(-1);
    T best = -std::numeric_limits<T>::infinity();
    int64_t arg = 0;
    T* dist = s.dist.data();
    const T* xs = s.x.data();
    const T* ys = s.y.data();
    const T* zs = s.z.data();
    for (int64_t i = 0; i < s.n; ++i) {
        const T dx = xs[i] - px, dy = ys[i] - py, dz = zs[i] - pz;
        const T d = (dx * dx + dy * dy) + dz * dz;
        const T m = d < dist[i] ? d : dist[i];
        dist[i] = m;
        if (m > best) {
            best = m;
            arg = i;
        }
    }
    return arg;
}

#ifdef OCCBENCH_X86
// fps_step_scalar with a vector of lanes: each lane keeps its own farthest point (strictly
// greater, so its first), and the lanes are merged by value, then lowest index.
template <class T>
__attribute__((target("avx2"))) int64_t fps_step_avx2(FpsState<T>& s, int64_t last) {
    using A = Avx2<T>;
    s.dist[last] = T(-1);
    const typename A::V px = A::set1(s.x[last]), py = A::set1(s.y[last]), pz = A::set1(s.z[last]);
    typename A::V best = A::set1(-std::numeric_limits<T>::infinity());
    __m256i best_idx = _mm256_setzero_si256();
    __m256i idx = A::lane_indices();
    const int64_t padded = static_cast<int64_t>(s.dist.size());
    T* dist = s.dist.data();
    for (int64_t i = 0; i < padded; i += A::kLanes) {
        const typename A::V dx = A::sub(A::load(&s.x[i]), px);
        const typename A::V dy = A::sub(A::load(&s.y[i]), py);
        const typename A::V dz = A::sub(A::load(&s.z[i]), pz);
        const typename A::V d = A::add(A::add(A::mul(dx, dx), A::mul(dy, dy)), A::mul(dz, dz));
        const typename A::V m = A::min(d, A::load(dist + i));
        A::store(dist + i, m);
        const typename A::V gt = A::greater(m, best);
        best = A::blend(best, m, gt);
        best_idx = A::blend_index(best_idx, idx, gt);
        idx = A::next(idx);
    }
    alignas(32) T lane_best[A::kLanes];
    alignas(32) typename A::Index lane_idx[A::kLanes];
    std::memcpy(lane_best, &best, sizeof lane_best);
    std::memcpy(lane_idx, &best_idx, sizeof lane_idx);
    int64_t arg = lane_idx[0];
    T top = lane_best[0];
    for (int l = 1; l < A::kLanes; ++l) {
        if (lane_best[l] > top || (lane_best[l] == top && lane_idx[l] < arg)) {
            top = lane_best[l];
            arg = lane_idx[l];
        }
    }
    return arg;
}

#endif

// Which kernel runs: "avx2" where the CPU has it, else "scalar". Both give the same indices.
inline const char* fps_kernel_name() {
#ifdef OCCBENCH_X86
    if (cpu_has_avx2())
        return "avx2";
#endif
    return "scalar";
}

// k indices of `c` by exact FPS from `start`, written to `out` in selection order.
// The int32 lane indices of the float kernel cap n at 2^31 - 8, checked by the caller.
template <class T>
void ifps_into(const Cloud<T>& c, int64_t k, int64_t start, int64_t* out, bool force_scalar = false) {
    FpsState<T> s(c);
    out[0] = start;
#ifdef OCCBENCH_X86
    const bool simd = !force_scalar && cpu_has_avx2();
#else
    const bool simd = false;
    (void)force_scalar;
#endif
    for (int64_t t = 1; t < k; ++t) {
#ifdef OCCBENCH_X86
        out[t] = simd ? fps_step_avx2(s, out[t - 1]) : fps_step_scalar(s, out[t - 1]);
#else
        out[t] = fps_step_scalar(s, out[t - 1]);
#endif
    }
}

}  // namespace occbench

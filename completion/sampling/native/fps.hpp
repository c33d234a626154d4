// Exact iterative farthest point sampling.
//
// The arithmetic is fixed so that every kernel (scalar, AVX2) and the numpy reference in the
// tests pick the same indices: squared distances in the input's precision, summed as
// (dx*dx + dy*dy) + dz*dz with no fused multiply-add, the running minimum distance per point,
// and the first index among equal maxima. A selected point's distance is set to -1, below any
// real distance, so a cloud of duplicates still yields distinct indices.
#pragma once

#include <cstdint>
#include <limits>
#include <vector>

#include "cloud.hpp"

#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__))
#define OCCBENCH_X86 1
#include <immintrin.h>
#endif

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
__attribute__((target("avx2"))) inline int64_t fps_step_avx2(FpsState<float>& s, int64_t last) {
    s.dist[last] = -1.0f;
    const __m256 px = _mm256_set1_ps(s.x[last]), py = _mm256_set1_ps(s.y[last]),
                 pz = _mm256_set1_ps(s.z[last]);
    __m256 best = _mm256_set1_ps(-std::numeric_limits<float>::infinity());
    __m256i best_idx = _mm256_setzero_si256();
    __m256i idx = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
    const __m256i step = _mm256_set1_epi32(8);
    const int64_t padded = static_cast<int64_t>(s.dist.size());
    float* dist = s.dist.data();
    for (int64_t i = 0; i < padded; i += 8) {
        const __m256 dx = _mm256_sub_ps(_mm256_loadu_ps(&s.x[i]), px);
        const __m256 dy = _mm256_sub_ps(_mm256_loadu_ps(&s.y[i]), py);
        const __m256 dz = _mm256_sub_ps(_mm256_loadu_ps(&s.z[i]), pz);
        const __m256 d = _mm256_add_ps(_mm256_add_ps(_mm256_mul_ps(dx, dx), _mm256_mul_ps(dy, dy)),
                                       _mm256_mul_ps(dz, dz));
        const __m256 m = _mm256_min_ps(d, _mm256_loadu_ps(dist + i));
        _mm256_storeu_ps(dist + i, m);
        const __m256 gt = _mm256_cmp_ps(m, best, _CMP_GT_OQ);
        best = _mm256_blendv_ps(best, m, gt);
        best_idx = _mm256_blendv_epi8(best_idx, idx, _mm256_castps_si256(gt));
        idx = _mm256_add_epi32(idx, step);
    }
    alignas(32) float lane_best[8];
    alignas(32) int32_t lane_idx[8];
    _mm256_store_ps(lane_best, best);
    _mm256_store_si256(reinterpret_cast<__m256i*>(lane_idx), best_idx);
    int64_t arg = lane_idx[0];
    float top = lane_best[0];
    for (int l = 1; l < 8; ++l) {
        if (lane_best[l] > top || (lane_best[l] == top && lane_idx[l] < arg)) {
            top = lane_best[l];
            arg = lane_idx[l];
        }
    }
    return arg;
}

__attribute__((target("avx2"))) inline int64_t fps_step_avx2(FpsState<double>& s, int64_t last) {
    s.dist[last] = -1.0;
    const __m256d px = _mm256_set1_pd(s.x[last]), py = _mm256_set1_pd(s.y[last]),
                  pz = _mm256_set1_pd(s.z[last]);
    __m256d best = _mm256_set1_pd(-std::numeric_limits<double>::infinity());
    __m256i best_idx = _mm256_setzero_si256();
    __m256i idx = _mm256_setr_epi64x(0, 1, 2, 3);
    const __m256i step = _mm256_set1_epi64x(4);
    const int64_t padded = static_cast<int64_t>(s.dist.size());
    double* dist = s.dist.data();
    for (int64_t i = 0; i < padded; i += 4) {
        const __m256d dx = _mm256_sub_pd(_mm256_loadu_pd(&s.x[i]), px);
        const __m256d dy = _mm256_sub_pd(_mm256_loadu_pd(&s.y[i]), py);
        const __m256d dz = _mm256_sub_pd(_mm256_loadu_pd(&s.z[i]), pz);
        const __m256d d = _mm256_add_pd(_mm256_add_pd(_mm256_mul_pd(dx, dx), _mm256_mul_pd(dy, dy)),
                                        _mm256_mul_pd(dz, dz));
        const __m256d m = _mm256_min_pd(d, _mm256_loadu_pd(dist + i));
        _mm256_storeu_pd(dist + i, m);
        const __m256d gt = _mm256_cmp_pd(m, best, _CMP_GT_OQ);
        best = _mm256_blendv_pd(best, m, gt);
        best_idx = _mm256_blendv_epi8(best_idx, idx, _mm256_castpd_si256(gt));
        idx = _mm256_add_epi64(idx, step);
    }
    alignas(32) double lane_best[4];
    alignas(32) int64_t lane_idx[4];
    _mm256_store_pd(lane_best, best);
    _mm256_store_si256(reinterpret_cast<__m256i*>(lane_idx), best_idx);
    int64_t arg = lane_idx[0];
    double top = lane_best[0];
    for (int l = 1; l < 4; ++l) {
        if (lane_best[l] > top || (lane_best[l] == top && lane_idx[l] < arg)) {
            top = lane_best[l];
            arg = lane_idx[l];
        }
    }
    return arg;
}

inline bool cpu_has_avx2() {
    static const bool has = __builtin_cpu_supports("avx2");
    return has;
}
#endif

// Which kernel runs: "avx2" where the CPU has it, else "scalar". Both give the same indices.
inline const char* fps_kernel_name() {
#ifdef OCCBENCH_X86
    if (cpu_has_avx2()) return "avx2";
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

// The vector operations the native kernels share: AVX2 lanes of 8 floats or 4 doubles, and
// the CPU check that picks the AVX2 kernels at run time (every kernel has a scalar twin that
// gives the same result, for CPUs without AVX2 and for the tests).
#pragma once

#include <cstdint>

#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__))
#define OCCBENCH_X86 1
#include <immintrin.h>
#endif

namespace occbench {

#ifdef OCCBENCH_X86
#define OCCBENCH_AVX2 __attribute__((target("avx2"), always_inline))

// Lane operations for 8 floats or 4 doubles a vector; lane indices are int32 for floats and
// int64 for doubles. Arithmetic is plain multiply and add, never fused, so that every kernel
// rounds as the scalar code does.
template <class T>
struct Avx2;

template <>
struct Avx2<float> {
    using V = __m256;
    using Index = int32_t;
    static constexpr int kLanes = 8;
    OCCBENCH_AVX2 static V set1(float v) { return _mm256_set1_ps(v); }
    OCCBENCH_AVX2 static V zero() { return _mm256_setzero_ps(); }
    OCCBENCH_AVX2 static V load(const float* p) { return _mm256_loadu_ps(p); }
    OCCBENCH_AVX2 static void store(float* p, V v) { _mm256_storeu_ps(p, v); }
    OCCBENCH_AVX2 static V sub(V a, V b) { return _mm256_sub_ps(a, b); }
    OCCBENCH_AVX2 static V add(V a, V b) { return _mm256_add_ps(a, b); }
    OCCBENCH_AVX2 static V mul(V a, V b) { return _mm256_mul_ps(a, b); }
    OCCBENCH_AVX2 static V min(V a, V b) { return _mm256_min_ps(a, b); }
    OCCBENCH_AVX2 static V max(V a, V b) { return _mm256_max_ps(a, b); }
    OCCBENCH_AVX2 static V greater(V a, V b) { return _mm256_cmp_ps(a, b, _CMP_GT_OQ); }
    OCCBENCH_AVX2 static V less(V a, V b) { return _mm256_cmp_ps(a, b, _CMP_LT_OQ); }
    OCCBENCH_AVX2 static V equal(V a, V b) { return _mm256_cmp_ps(a, b, _CMP_EQ_OQ); }
    OCCBENCH_AVX2 static int mask_of(V v) { return _mm256_movemask_ps(v); }
    OCCBENCH_AVX2 static V blend(V a, V b, V mask) { return _mm256_blendv_ps(a, b, mask); }
    // The first `count` lanes (0 <= count <= 8) as a mask.
    OCCBENCH_AVX2 static __m256i first(int count) {
        return _mm256_cmpgt_epi32(_mm256_set1_epi32(count), _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7));
    }
    OCCBENCH_AVX2 static V load_first(const float* p, __m256i mask) { return _mm256_maskload_ps(p, mask); }
    OCCBENCH_AVX2 static void store_first(float* p, __m256i mask, V v) { _mm256_maskstore_ps(p, mask, v); }
    OCCBENCH_AVX2 static V select(__m256i mask, V a, V b) {
        return _mm256_blendv_ps(b, a, _mm256_castsi256_ps(mask));
    }
    OCCBENCH_AVX2 static float largest(V v) {
        V m = _mm256_max_ps(v, _mm256_permute2f128_ps(v, v, 1));
        m = _mm256_max_ps(m, _mm256_shuffle_ps(m, m, _MM_SHUFFLE(1, 0, 3, 2)));
        m = _mm256_max_ps(m, _mm256_shuffle_ps(m, m, _MM_SHUFFLE(2, 3, 0, 1)));
        return _mm256_cvtss_f32(m);
    }
    OCCBENCH_AVX2 static float smallest(V v) {
        V m = _mm256_min_ps(v, _mm256_permute2f128_ps(v, v, 1));
        m = _mm256_min_ps(m, _mm256_shuffle_ps(m, m, _MM_SHUFFLE(1, 0, 3, 2)));
        m = _mm256_min_ps(m, _mm256_shuffle_ps(m, m, _MM_SHUFFLE(2, 3, 0, 1)));
        return _mm256_cvtss_f32(m);
    }
    OCCBENCH_AVX2 static __m256i lane_indices() { return _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7); }
    OCCBENCH_AVX2 static __m256i next(__m256i i) { return _mm256_add_epi32(i, _mm256_set1_epi32(kLanes)); }
    OCCBENCH_AVX2 static __m256i blend_index(__m256i a, __m256i b, V mask) {
        return _mm256_blendv_epi8(a, b, _mm256_castps_si256(mask));
    }
};

template <>
struct Avx2<double> {
    using V = __m256d;
    using Index = int64_t;
    static constexpr int kLanes = 4;
    OCCBENCH_AVX2 static V set1(double v) { return _mm256_set1_pd(v); }
    OCCBENCH_AVX2 static V zero() { return _mm256_setzero_pd(); }
    OCCBENCH_AVX2 static V load(const double* p) { return _mm256_loadu_pd(p); }
    OCCBENCH_AVX2 static void store(double* p, V v) { _mm256_storeu_pd(p, v); }
    OCCBENCH_AVX2 static V sub(V a, V b) { return _mm256_sub_pd(a, b); }
    OCCBENCH_AVX2 static V add(V a, V b) { return _mm256_add_pd(a, b); }
    OCCBENCH_AVX2 static V mul(V a, V b) { return _mm256_mul_pd(a, b); }
    OCCBENCH_AVX2 static V min(V a, V b) { return _mm256_min_pd(a, b); }
    OCCBENCH_AVX2 static V max(V a, V b) { return _mm256_max_pd(a, b); }
    OCCBENCH_AVX2 static V greater(V a, V b) { return _mm256_cmp_pd(a, b, _CMP_GT_OQ); }
    OCCBENCH_AVX2 static V less(V a, V b) { return _mm256_cmp_pd(a, b, _CMP_LT_OQ); }
    OCCBENCH_AVX2 static V equal(V a, V b) { return _mm256_cmp_pd(a, b, _CMP_EQ_OQ); }
    OCCBENCH_AVX2 static int mask_of(V v) { return _mm256_movemask_pd(v); }
    OCCBENCH_AVX2 static V blend(V a, V b, V mask) { return _mm256_blendv_pd(a, b, mask); }
    // The first `count` lanes (0 <= count <= 4) as a mask.
    OCCBENCH_AVX2 static __m256i first(int count) {
        return _mm256_cmpgt_epi64(_mm256_set1_epi64x(count), _mm256_setr_epi64x(0, 1, 2, 3));
    }
    OCCBENCH_AVX2 static V load_first(const double* p, __m256i mask) { return _mm256_maskload_pd(p, mask); }
    OCCBENCH_AVX2 static void store_first(double* p, __m256i mask, V v) { _mm256_maskstore_pd(p, mask, v); }
    OCCBENCH_AVX2 static V select(__m256i mask, V a, V b) {
        return _mm256_blendv_pd(b, a, _mm256_castsi256_pd(mask));
    }
    OCCBENCH_AVX2 static double largest(V v) {
        V m = _mm256_max_pd(v, _mm256_permute2f128_pd(v, v, 1));
        m = _mm256_max_pd(m, _mm256_shuffle_pd(m, m, 0x5));
        return _mm256_cvtsd_f64(m);
    }
    OCCBENCH_AVX2 static __m256i lane_indices() { return _mm256_setr_epi64x(0, 1, 2, 3); }
    OCCBENCH_AVX2 static __m256i next(__m256i i) { return _mm256_add_epi64(i, _mm256_set1_epi64x(kLanes)); }
    OCCBENCH_AVX2 static __m256i blend_index(__m256i a, __m256i b, V mask) {
        return _mm256_blendv_epi8(a, b, _mm256_castpd_si256(mask));
    }
};

inline bool cpu_has_avx2() {
    static const bool has = __builtin_cpu_supports("avx2");
    return has;
}
#else
inline bool cpu_has_avx2() {
    return false;
}
#endif

}  // namespace occbench

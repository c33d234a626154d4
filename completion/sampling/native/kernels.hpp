// The distance kernels of the farthest point steps, each with a scalar twin that gives the
// same result (squared distances summed as (dx*dx + dy*dy) + dz*dz, never fused, in the
// input's precision), picked at run time by cpu_has_avx2().
#pragma once

#include <algorithm>
#include <cstdint>
#include <cstring>
#include <limits>
#include <type_traits>
#include <vector>

#include "cells.hpp"
#include "simd.hpp"

namespace occbench {

// The first position of the largest of key[0..n), n >= 1.
template <class T>
int32_t first_largest_scalar(const T* key, int32_t n) {
    int32_t arg = 0;
    for (int32_t i = 1; i < n; ++i)
        arg = key[i] > key[arg] ? i : arg;
    return arg;
}

#ifdef OCCBENCH_X86
// The largest by lanes, then the first lane equal to it.
template <class T>
__attribute__((target("avx2"))) int32_t first_largest_avx2(const T* key, int32_t n) {
    using A = Avx2<T>;
    constexpr int L = A::kLanes;
    const typename A::V none = A::set1(-std::numeric_limits<T>::infinity());
    typename A::V top = none;
    int32_t i = 0;
    for (; i + L <= n; i += L)
        top = A::max(top, A::load(key + i));
    if (i < n)
        top = A::max(top, A::select(A::first(n - i), A::load_first(key + i, A::first(n - i)), none));
    const T largest = A::largest(top);
    const typename A::V want = A::set1(largest);
    for (i = 0; i + L <= n; i += L) {
        const int hits = A::mask_of(A::equal(A::load(key + i), want));
        if (hits)
            return i + __builtin_ctz(hits);
    }
    for (; i < n; ++i)
        if (key[i] == largest)
            return i;
    return 0;  // unreachable: the largest is one of the keys
}
#endif

template <class T>
int32_t first_largest(const T* key, int32_t n, bool simd) {
#ifdef OCCBENCH_X86
    if (simd)
        return first_largest_avx2(key, n);
#endif
    (void)simd;
    return first_largest_scalar(key, n);
}

// The first position in [a, b) whose value is v (there is one).
template <class T>
int32_t first_equal_scalar(const T* values, int32_t a, T v) {
    while (values[a] != v)
        ++a;
    return a;
}

#ifdef OCCBENCH_X86
template <class T>
__attribute__((target("avx2"))) int32_t first_equal_avx2(const T* values, int32_t a, int32_t b, T v) {
    using A = Avx2<T>;
    constexpr int L = A::kLanes;
    const typename A::V want = A::set1(v);
    for (; a + L <= b; a += L) {
        const int hits = A::mask_of(A::equal(A::load(values + a), want));
        if (hits)
            return a + __builtin_ctz(hits);
    }
    return first_equal_scalar(values, a, v);
}
#endif

template <class T>
int32_t first_equal(const T* values, int32_t a, int32_t b, T v, bool simd) {
#ifdef OCCBENCH_X86
    if (simd)
        return first_equal_avx2(values, a, b, v);
#endif
    (void)simd;
    (void)b;
    return first_equal_scalar(values, a, v);
}

// Lowers dist[a..b) by the squared distances to the points (px, py, pz)[0..count) and
// returns the largest (-inf for none).
template <class T>
T lower_by_all_scalar(T* dist, const T* x, const T* y, const T* z, int32_t a, int32_t b, const T* px,
                      const T* py, const T* pz, int32_t count) {
    T top = -std::numeric_limits<T>::infinity();
    for (int32_t j = a; j < b; ++j) {
        T d = dist[j];
        for (int32_t q = 0; q < count; ++q) {
            const T dx = x[j] - px[q], dy = y[j] - py[q], dz = z[j] - pz[q];
            const T e = (dx * dx + dy * dy) + dz * dz;
            d = e < d ? e : d;
        }
        dist[j] = d;
        top = d > top ? d : top;
    }
    return top;
}

#ifdef OCCBENCH_X86
// Lanes are candidates, and each of the points is broadcast in turn: a bucket's whole vectors
// of candidates need no horizontal minimum per candidate; a last, partial vector (none where
// the candidates are padded to whole vectors, as the farthest steps' are) is done one
// candidate at a time.
template <class T>
__attribute__((target("avx2"))) T lower_by_all_avx2(T* dist, const T* x, const T* y, const T* z, int32_t a,
                                                    int32_t b, const T* px, const T* py, const T* pz,
                                                    int32_t count) {
    using A = Avx2<T>;
    constexpr int L = A::kLanes;
    typename A::V top = A::set1(-std::numeric_limits<T>::infinity());
    int32_t j = a;
    for (; j + L <= b; j += L) {
        const typename A::V cx = A::load(x + j), cy = A::load(y + j), cz = A::load(z + j);
        typename A::V d = A::load(dist + j);
        for (int32_t q = 0; q < count; ++q) {
            const typename A::V dx = A::sub(cx, A::set1(px[q]));
            const typename A::V dy = A::sub(cy, A::set1(py[q]));
            const typename A::V dz = A::sub(cz, A::set1(pz[q]));
            d = A::min(d, A::add(A::add(A::mul(dx, dx), A::mul(dy, dy)), A::mul(dz, dz)));
        }
        A::store(dist + j, d);
        top = A::max(top, d);
    }
    const T rest = lower_by_all_scalar(dist, x, y, z, j, b, px, py, pz, count);
    const T whole = A::largest(top);
    return rest > whole ? rest : whole;
}
#endif

template <class T>
T lower_by_all(T* dist, const T* x, const T* y, const T* z, int32_t a, int32_t b, const T* px, const T* py,
               const T* pz, int32_t count, bool simd) {
#ifdef OCCBENCH_X86
    if (simd)
        return lower_by_all_avx2(dist, x, y, z, a, b, px, py, pz, count);
#endif
    (void)simd;
    return lower_by_all_scalar(dist, x, y, z, a, b, px, py, pz, count);
}

// Lowers dist[a..b) by the squared distances to (px, py, pz) and returns the largest.
template <class T>
T lower_scalar(T* dist, const T* x, const T* y, const T* z, int32_t a, int32_t b, T px, T py, T pz) {
    return lower_by_all_scalar(dist, x, y, z, a, b, &px, &py, &pz, 1);
}

#ifdef OCCBENCH_X86
// lower_scalar by lanes; a last, partial vector (none for the farthest steps, whose buckets
// are padded to whole vectors) is loaded and stored under a mask.
template <class T>
__attribute__((target("avx2"))) T lower_avx2(T* dist, const T* x, const T* y, const T* z, int32_t a,
                                             int32_t b, T px, T py, T pz) {
    using A = Avx2<T>;
    constexpr int L = A::kLanes;
    const typename A::V vx = A::set1(px), vy = A::set1(py), vz = A::set1(pz);
    typename A::V top = A::set1(-std::numeric_limits<T>::infinity());
    int32_t j = a;
    for (; j + L <= b; j += L) {
        const typename A::V dx = A::sub(A::load(x + j), vx);
        const typename A::V dy = A::sub(A::load(y + j), vy);
        const typename A::V dz = A::sub(A::load(z + j), vz);
        const typename A::V d = A::add(A::add(A::mul(dx, dx), A::mul(dy, dy)), A::mul(dz, dz));
        const typename A::V m = A::min(d, A::load(dist + j));
        A::store(dist + j, m);
        top = A::max(top, m);
    }
    if (j < b) {
        const __m256i mask = A::first(b - j);
        const typename A::V dx = A::sub(A::load_first(x + j, mask), vx);
        const typename A::V dy = A::sub(A::load_first(y + j, mask), vy);
        const typename A::V dz = A::sub(A::load_first(z + j, mask), vz);
        const typename A::V d = A::add(A::add(A::mul(dx, dx), A::mul(dy, dy)), A::mul(dz, dz));
        const typename A::V m = A::min(d, A::load_first(dist + j, mask));
        A::store_first(dist + j, mask, m);
        top = A::max(top, A::select(mask, m, A::set1(-std::numeric_limits<T>::infinity())));
    }
    return A::largest(top);
}
#endif

template <class T>
T lower(T* dist, const T* x, const T* y, const T* z, int32_t a, int32_t b, T px, T py, T pz, bool simd) {
#ifdef OCCBENCH_X86
    if (simd && b - a >= 4)
        return lower_avx2(dist, x, y, z, a, b, px, py, pz);
#endif
    (void)simd;
    return lower_scalar(dist, x, y, z, a, b, px, py, pz);
}

#ifdef OCCBENCH_X86
// Per 8-bit mask, the lanes that are set, first: the permutation that packs them.
struct PackingTable {
    alignas(32) int32_t lanes[256][8];
    constexpr PackingTable() : lanes() {
        for (int mask = 0; mask < 256; ++mask) {
            int at = 0;
            for (int l = 0; l < 8; ++l)
                if (mask & (1 << l))
                    lanes[mask][at++] = l;
            for (; at < 8; ++at)
                lanes[mask][at] = 0;
        }
    }
};
inline constexpr PackingTable kPacking{};

__attribute__((target("avx2"))) inline __m256i packing(int mask) {
    return _mm256_load_si256(reinterpret_cast<const __m256i*>(kPacking.lanes[mask]));
}
#endif

// Writes to (nx, ny, nz) from place `at` on the points (px, py, pz)[from..to) whose squared
// distance to the box (lo xyz, hi xyz) is below `bound`, in order, and returns the end. The
// arrays must have room for 8 values past the last point written (every point is written and
// only the near ones move the end on: no branch, where a push_back per near point cost more
// than the distances it gathers for).
template <class T>
int32_t gather_near_scalar(const T* box, const T* px, const T* py, const T* pz, int32_t from, int32_t to,
                           T bound, int32_t at, T* nx, T* ny, T* nz) {
    for (int32_t j = from; j < to; ++j) {
        const T gx = std::max({box[0] - px[j], px[j] - box[3], T(0)});
        const T gy = std::max({box[1] - py[j], py[j] - box[4], T(0)});
        const T gz = std::max({box[2] - pz[j], pz[j] - box[5], T(0)});
        nx[at] = px[j];
        ny[at] = py[j];
        nz[at] = pz[j];
        at += (gx * gx + gy * gy) + gz * gz < bound;
    }
    return at;
}

#ifdef OCCBENCH_X86
// One vector of gather_near_avx2: of the 8 points from j, those of the lanes in `lanes` (a bit
// mask) nearer the box (lo, hi) than `limit`, packed to (nx, ny, nz) from `at`; returns the end.
__attribute__((target("avx2"))) inline int32_t gather_near_vector(const __m256 lo[3], const __m256 hi[3],
                                                                  __m256 limit, const float* px,
                                                                  const float* py, const float* pz, int32_t j,
                                                                  int lanes, int32_t at, float* nx, float* ny,
                                                                  float* nz) {
    using A = Avx2<float>;
    const __m256 p[3] = {A::load(px + j), A::load(py + j), A::load(pz + j)};
    __m256 gap[3];
    for (int a = 0; a < 3; ++a)
        gap[a] = A::max(A::max(A::sub(lo[a], p[a]), A::sub(p[a], hi[a])), A::zero());
    const __m256 d2 = A::add(A::add(A::mul(gap[0], gap[0]), A::mul(gap[1], gap[1])), A::mul(gap[2], gap[2]));
    const int mask = A::mask_of(A::less(d2, limit)) & lanes;
    const __m256i pack = packing(mask);
    A::store(nx + at, _mm256_permutevar8x32_ps(p[0], pack));
    A::store(ny + at, _mm256_permutevar8x32_ps(p[1], pack));
    A::store(nz + at, _mm256_permutevar8x32_ps(p[2], pack));
    return at + __builtin_popcount(static_cast<unsigned>(mask));
}

// Eight points at a time: the near lanes are packed to the front (PackingTable) and the whole
// vector is stored. The last vector too, its lanes past `to` masked off, so (px, py, pz) must be
// readable 8 values past `to`: a scalar tail's loop of 1-7 points mispredicted its exit about
// once a call, on a new cloud each call (1,200 mispredictions of a 10048-point car scan's two
// stages; 3-4% of their time, docs/history/sampler.md).
__attribute__((target("avx2"))) inline int32_t gather_near_avx2(const float* box, const float* px,
                                                                const float* py, const float* pz,
                                                                int32_t from, int32_t to, float bound,
                                                                int32_t at, float* nx, float* ny, float* nz) {
    using A = Avx2<float>;
    const __m256 limit = A::set1(bound);
    const __m256 lo[3] = {A::set1(box[0]), A::set1(box[1]), A::set1(box[2])};
    const __m256 hi[3] = {A::set1(box[3]), A::set1(box[4]), A::set1(box[5])};
    int32_t j = from;
    for (; j + 8 <= to; j += 8)
        at = gather_near_vector(lo, hi, limit, px, py, pz, j, 0xff, at, nx, ny, nz);
    if (j < to)
        at = gather_near_vector(lo, hi, limit, px, py, pz, j, (1 << (to - j)) - 1, at, nx, ny, nz);
    return at;
}
#endif

template <class T>
int32_t gather_near(const T* box, const T* px, const T* py, const T* pz, int32_t from, int32_t to, T bound,
                    int32_t at, T* nx, T* ny, T* nz, bool simd) {
#ifdef OCCBENCH_X86
    if constexpr (std::is_same_v<T, float>)
        if (simd)
            return gather_near_avx2(box, px, py, pz, from, to, bound, at, nx, ny, nz);
#endif
    (void)simd;
    return gather_near_scalar(box, px, py, pz, from, to, bound, at, nx, ny, nz);
}

// The indices j of [0, n) with u[j] >= floor, written in order to out[0..), whose end it
// returns. out must have room for 8 values past the last index written.
template <class T>
int32_t indices_at_least_scalar(const T* u, int32_t from, int32_t n, T floor, int32_t at, int32_t* out) {
    // Every index is written and only the ones that qualify move the end on: no branch.
    for (int32_t j = from; j < n; ++j) {
        out[at] = j;
        at += u[j] >= floor;
    }
    return at;
}

#ifdef OCCBENCH_X86
// Eight at a time: the qualifying lanes are packed to the front of a vector of indices and the
// whole vector is stored, the end moving on by their count.
__attribute__((target("avx2"))) inline int32_t indices_at_least_avx2(const float* u, int32_t n, float floor,
                                                                     int32_t* out) {
    const __m256 limit = _mm256_set1_ps(floor);
    const __m256i eight = _mm256_set1_epi32(8);
    __m256i index = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
    int32_t j = 0, at = 0;
    for (; j + 8 <= n; j += 8) {
        const int mask = _mm256_movemask_ps(_mm256_cmp_ps(_mm256_loadu_ps(u + j), limit, _CMP_GE_OQ));
        _mm256_storeu_si256(reinterpret_cast<__m256i*>(out + at),
                            _mm256_permutevar8x32_epi32(index, packing(mask)));
        at += __builtin_popcount(static_cast<unsigned>(mask));
        index = _mm256_add_epi32(index, eight);
    }
    return indices_at_least_scalar(u, j, n, floor, at, out);
}
#endif

template <class T>
int32_t indices_at_least(const T* u, int32_t n, T floor, int32_t* out, bool simd) {
#ifdef OCCBENCH_X86
    if constexpr (std::is_same_v<T, float>)
        if (simd)
            return indices_at_least_avx2(u, n, floor, out);
#endif
    (void)simd;
    return indices_at_least_scalar(u, 0, n, floor, 0, out);
}

#ifdef OCCBENCH_X86
// All three axes in one loop of whole vectors, the last one's lanes past `to` left out, so the
// arrays must be readable 8 values past `to`: three axes' loops with their scalar tails
// mispredicted their exits several times a bucket on a new cloud each call (docs/history/sampler.md).
__attribute__((target("avx2"))) inline void bounding_box_avx2(const float* x, const float* y, const float* z,
                                                              int32_t from, int32_t to, float out[6]) {
    using A = Avx2<float>;
    const float* axes[3] = {x, y, z};
    const __m256 far = A::set1(std::numeric_limits<float>::infinity()),
                 near = A::set1(-std::numeric_limits<float>::infinity());
    __m256 lo[3] = {far, far, far}, hi[3] = {near, near, near};
    for (int32_t j = from; j < to; j += 8) {
        const __m256i in = A::first(to - j < 8 ? to - j : 8);
        for (int a = 0; a < 3; ++a) {
            const __m256 v = A::load(axes[a] + j);
            lo[a] = A::min(lo[a], A::select(in, v, far));
            hi[a] = A::max(hi[a], A::select(in, v, near));
        }
    }
    for (int a = 0; a < 3; ++a) {
        out[a] = A::smallest(lo[a]);
        out[3 + a] = A::largest(hi[a]);
    }
}
#endif

// The bounding box (lo xyz, hi xyz) of the points [from, to); lo > hi when there are none.
template <class T>
void bounding_box(const T* x, const T* y, const T* z, int32_t from, int32_t to, T out[6], bool simd) {
#ifdef OCCBENCH_X86
    if constexpr (std::is_same_v<T, float>)
        if (simd)
            return bounding_box_avx2(x, y, z, from, to, out);
#endif
    (void)simd;
    const T* axes[3] = {x, y, z};
    for (int a = 0; a < 3; ++a) {
        T lo = std::numeric_limits<T>::infinity(), hi = -lo;
        T range[2];
        if (to > from && range_of(axes[a] + from, to - from, range[0], range[1])) {
            lo = range[0];
            hi = range[1];
        }
        out[a] = lo;
        out[3 + a] = hi;
    }
}

}  // namespace occbench

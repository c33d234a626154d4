// Cell (voxel) grids over a cloud: counting occupied cells, numbering them, and picking one
// representative point per cell.
//
// A grid is a cell size and an origin at the cloud's bounding-box minimum shifted down by a
// fraction of a cell per axis. Point p lies in cell floor((p - lo + shift * size) / size),
// evaluated in the input's precision the same way everywhere (Grid::coord, cell_keys).
// Occupied cells are numbered ("slots") in the order of their first point in the input, which
// is also the order of the sample. Grids of moderate size index cells in a dense array; larger
// ones use an open-addressing hash of packed cell coordinates. Both answer the same lookup,
// CellIndex::find.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <stdexcept>
#include <string>
#include <vector>

#include "cloud.hpp"
#include "scratch.hpp"
#include "simd.hpp"

#ifdef __SSE2__
#include <emmintrin.h>
#endif

namespace occbench {

// Some per-point loops vectorise far better with AVX2 (its integer min and multiply, its
// shuffles of interleaved coordinates) than with baseline SSE2, so where the compiler can,
// each is built twice and the CPU picks one at load time. The inlined template bodies take the ISA of the
// clone they are inlined into.
#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__) && !defined(__SANITIZE_ADDRESS__)
#define OCCBENCH_CLONES __attribute__((target_clones("avx2", "default")))
#else
#define OCCBENCH_CLONES
#endif
#define OCCBENCH_INLINE inline __attribute__((always_inline))

// Cell coordinates are packed into 21 bits each of a 64-bit hash key.
constexpr int64_t kMaxCellsPerAxis = int64_t(1) << 21;

// A checked cloud as structure-of-arrays coordinates relative to its bounding-box minimum (so
// every coordinate is >= 0), in the input's precision; the arrays belong to a Coordinates.
template <class T>
struct Points {
    const T* xs = nullptr;
    const T* ys = nullptr;
    const T* zs = nullptr;
    int64_t n = 0;
    Bounds bounds{};

    T x(int64_t i) const { return xs[i]; }
    T y(int64_t i) const { return ys[i]; }
    T z(int64_t i) const { return zs[i]; }
};

// The storage of a Points, reused across calls.
template <class T>
struct Coordinates {
    Scratch<T> x, y, z;

    Points<T> view(int64_t n, const Bounds& bounds) const {
        return {x.data(), y.data(), z.data(), n, bounds};
    }
    void resize(int64_t n) {
        x.resize(n);
        y.resize(n);
        z.resize(n);
    }
};

#ifdef __SSE2__
// The SSE2 operations of interleaved_range, for 4 floats or 2 doubles a vector.
template <class T>
struct Sse2;

template <>
struct Sse2<float> {
    using V = __m128;
    static constexpr int kLanes = 4;
    static V load(const float* p) { return _mm_loadu_ps(p); }
    static V min(V a, V b) { return _mm_min_ps(a, b); }
    static V max(V a, V b) { return _mm_max_ps(a, b); }
    static V non_finite(V bad, V x) {
        return _mm_or_ps(bad, _mm_cmpunord_ps(_mm_sub_ps(x, x), _mm_sub_ps(x, x)));
    }
    static bool none(V mask) { return _mm_movemask_ps(mask) == 0; }
    static V zero() { return _mm_setzero_ps(); }
};

template <>
struct Sse2<double> {
    using V = __m128d;
    static constexpr int kLanes = 2;
    static V load(const double* p) { return _mm_loadu_pd(p); }
    static V min(V a, V b) { return _mm_min_pd(a, b); }
    static V max(V a, V b) { return _mm_max_pd(a, b); }
    static V non_finite(V bad, V x) {
        return _mm_or_pd(bad, _mm_cmpunord_pd(_mm_sub_pd(x, x), _mm_sub_pd(x, x)));
    }
    static bool none(V mask) { return _mm_movemask_pd(mask) == 0; }
    static V zero() { return _mm_setzero_pd(); }
};
#endif

// Minimum and maximum of v[0..n), n >= 1 (finite values).
template <class T>
bool range_of(const T* v, int64_t n, T& lo, T& hi) {
    T l = v[0], h = v[0];
    int64_t i = 0;
#ifdef __SSE2__
    using S = Sse2<T>;
    constexpr int L = S::kLanes;
    if (n >= L) {
        typename S::V vl = S::load(v), vh = vl;
        for (i = L; i + L <= n; i += L) {
            const typename S::V x = S::load(v + i);
            vl = S::min(vl, x);
            vh = S::max(vh, x);
        }
        T a[L], b[L];
        std::memcpy(a, &vl, sizeof a);
        std::memcpy(b, &vh, sizeof b);
        for (int j = 0; j < L; ++j) {
            l = a[j] < l ? a[j] : l;
            h = b[j] > h ? b[j] : h;
        }
    }
#endif
    for (; i < n; ++i) {
        l = v[i] < l ? v[i] : l;
        h = v[i] > h ? v[i] : h;
    }
    lo = l;
    hi = h;
    return true;
}

// Per-axis minimum and maximum of n interleaved (x, y, z) points, read once; false if any
// value is NaN or inf (then lo and hi are meaningless). Three vectors hold a whole number of
// points, so each lane sees one axis throughout. SSE2 is part of x86-64: no CPU check.
template <class T>
bool interleaved_range(const T* xyz, int64_t n, T lo[3], T hi[3]) {
    for (int a = 0; a < 3; ++a)
        lo[a] = hi[a] = xyz[a];
    bool ok = true;
    int64_t i = 0;  // values done
    const int64_t values = 3 * n;
#ifdef __SSE2__
    using S = Sse2<T>;
    constexpr int L = S::kLanes;
    if (values >= 3 * L) {
        typename S::V vl[3], vh[3], bad = S::zero();
        for (int v = 0; v < 3; ++v)
            vl[v] = vh[v] = S::load(xyz + v * L);
        for (; i + 3 * L <= values; i += 3 * L) {
            for (int v = 0; v < 3; ++v) {
                const typename S::V x = S::load(xyz + i + v * L);
                vl[v] = S::min(vl[v], x);
                vh[v] = S::max(vh[v], x);
                bad = S::non_finite(bad, x);
            }
        }
        for (int v = 0; v < 3; ++v) {
            T a[L], b[L];
            std::memcpy(a, &vl[v], sizeof a);
            std::memcpy(b, &vh[v], sizeof b);
            for (int l = 0; l < L; ++l) {
                const int axis = (v * L + l) % 3;
                lo[axis] = a[l] < lo[axis] ? a[l] : lo[axis];
                hi[axis] = b[l] > hi[axis] ? b[l] : hi[axis];
            }
        }
        ok = S::none(bad);
    }
#endif
    for (; i < values; ++i) {
        const int axis = static_cast<int>(i % 3);
        const T v = xyz[i];
        lo[axis] = v < lo[axis] ? v : lo[axis];
        hi[axis] = v > hi[axis] ? v : hi[axis];
        ok &= (v - v) == T(0);
    }
    return ok;
}

// x, y, z[i] = xyz[3i .. 3i+2] - lo: n interleaved points as coordinates relative to lo. Built
// for AVX2, its shuffles take the points apart (checked_points on a 10048-point cloud: 6.3 us,
// 8.9 us with baseline SSE2's loop).
template <class T>
OCCBENCH_INLINE void relative_coordinates_body(const T* __restrict xyz, int64_t n, const T lo[3],
                                               T* __restrict x, T* __restrict y, T* __restrict z) {
    const T lx = lo[0], ly = lo[1], lz = lo[2];
    for (int64_t i = 0; i < n; ++i) {
        x[i] = xyz[3 * i] - lx;
        y[i] = xyz[3 * i + 1] - ly;
        z[i] = xyz[3 * i + 2] - lz;
    }
}
OCCBENCH_CLONES inline void relative_coordinates(const float* xyz, int64_t n, const float lo[3], float* x,
                                                 float* y, float* z) {
    relative_coordinates_body(xyz, n, lo, x, y, z);
}
OCCBENCH_CLONES inline void relative_coordinates(const double* xyz, int64_t n, const double lo[3], double* x,
                                                 double* y, double* z) {
    relative_coordinates_body(xyz, n, lo, x, y, z);
}

// Checks the cloud (finite, a span its precision can square) and writes it, relative to its
// minimum, to `storage`.
template <class T>
Points<T> checked_points(const Cloud<T>& c, const char* what, Coordinates<T>& storage) {
    Bounds bounds;
    T lo[3], hi[3];
    if (!interleaved_range(c.xyz, c.n, lo, hi))
        bounds_of_finite(c, what);  // throws, naming the first bad point
    for (int a = 0; a < 3; ++a) {
        bounds.lo[a] = static_cast<double>(lo[a]);
        bounds.hi[a] = static_cast<double>(hi[a]);
    }
    check_span<T>(bounds, what);
    for (int a = 0; a < 3; ++a) {
        // Coordinates relative to the minimum are computed in the input's precision; a spread
        // that overflows it would turn them into inf.
        const T spread = hi[a] - lo[a];
        if (!(spread - spread == T(0)))
            throw std::invalid_argument(std::string(what) + ": the cloud spans " +
                                        std::to_string(bounds.lo[a]) + " to " + std::to_string(bounds.hi[a]) +
                                        " along axis " + std::to_string(a) +
                                        ", a range that overflows its precision; rescale it");
    }
    storage.resize(c.n);
    relative_coordinates(c.xyz, c.n, lo, storage.x.data(), storage.y.data(), storage.z.data());
    return storage.view(c.n, bounds);
}

// Every stride-th point of p (stride >= 1), copied to `storage`, with p's bounds.
template <class T>
Points<T> subsample(const Points<T>& p, int64_t stride, Coordinates<T>& storage) {
    const int64_t n = (p.n + stride - 1) / stride;
    storage.resize(n);
    for (int64_t i = 0; i < n; ++i) {
        storage.x[i] = p.xs[i * stride];
        storage.y[i] = p.ys[i * stride];
        storage.z[i] = p.zs[i * stride];
    }
    return storage.view(n, p.bounds);
}

template <class T>
struct Grid {
    T size, inv;
    T shift[3];       // origin offset per axis, in the cloud's units (shift fraction * size)
    int32_t dims[3];  // cells per axis covering the cloud
    bool dense;
    int32_t stride_y, stride_z;  // dense: linear index steps (dense grids fit int32)

    // Cell of a relative coordinate (>= 0) along one axis, clamped onto the grid; branch-free
    // so that the loops calling it vectorise.
    int32_t coord(T v, int a) const {
        const int32_t i = static_cast<int32_t>((v + shift[a]) * inv);
        const int32_t top = i < dims[a] - 1 ? i : dims[a] - 1;
        return top > 0 ? top : 0;  // never off the grid, whatever the rounding
    }
    int32_t linear(int32_t ix, int32_t iy, int32_t iz) const { return ix + stride_y * iy + stride_z * iz; }
};

// The grid of cell edge `size` over bounds b, its origin shifted down by shift[a] cells.
// Dense when its cells number at most `dense_cap`.
template <class T>
Grid<T> make_grid(const Bounds& b, double size, const double shift[3], int64_t dense_cap, const char* what) {
    Grid<T> g;
    g.size = static_cast<T>(size);
    g.inv = static_cast<T>(1.0 / size);
    double cells = 1;
    for (int a = 0; a < 3; ++a) {
        const double offset = shift[a] > 0 ? shift[a] * size : 0.0;  // 0 * inf would be NaN
        g.shift[a] = static_cast<T>(offset);
        const double span = std::floor((b.extent(a) + offset) / size) + 1.0;
        if (!(span <= static_cast<double>(kMaxCellsPerAxis)))
            throw std::invalid_argument(std::string(what) + ": cell size " + std::to_string(size) +
                                        " is too small for the cloud's extent of " +
                                        std::to_string(b.extent(a)) + " along axis " + std::to_string(a) +
                                        " (more than 2^21 cells per axis)");
        g.dims[a] = static_cast<int32_t>(span);
        cells *= span;
    }
    g.dense = cells <= static_cast<double>(dense_cap);
    g.stride_y = g.dense ? g.dims[0] : 0;
    g.stride_z = g.dense ? g.stride_y * g.dims[1] : 0;
    return g;
}

// Dense grids may hold up to this many cells: enough for any grid of a few cells per point.
inline int64_t dense_cap_for(int64_t n) {
    return std::min<int64_t>(std::max<int64_t>(16 * n, int64_t(1) << 16), int64_t(1) << 22);
}

// Which slot each occupied cell has, for one grid at a time. Reused across calls, so that
// repeated sampling allocates nothing: dense stamps carry an epoch, so a new grid needs no
// clearing.
struct CellIndex {
    std::vector<uint32_t> stamp;
    std::vector<int32_t> dense_slot;
    uint32_t epoch = 0;
    std::vector<uint64_t> keys;
    std::vector<int32_t> hash_slot;
    uint64_t mask = 0;
    bool dense = true;

    static constexpr uint64_t kEmpty = ~uint64_t(0);

    template <class T>
    void reset(const Grid<T>& g, int64_t max_cells) {
        dense = g.dense;
        if (dense) {
            const int64_t cells = int64_t(g.stride_z) * g.dims[2];
            if (static_cast<int64_t>(stamp.size()) < cells) {
                stamp.assign(cells, 0);
                dense_slot.resize(cells);
                epoch = 0;
            }
            if (++epoch == 0) {  // wrapped: old stamps could look current
                std::fill(stamp.begin(), stamp.end(), 0);
                epoch = 1;
            }
        } else {
            uint64_t cap = 64;
            while (cap < static_cast<uint64_t>(2 * max_cells))
                cap <<= 1;
            keys.assign(cap, kEmpty);
            hash_slot.resize(cap);
            mask = cap - 1;
        }
    }

    static uint64_t pack(int64_t ix, int64_t iy, int64_t iz) {
        return static_cast<uint64_t>(ix) | (static_cast<uint64_t>(iy) << 21) |
               (static_cast<uint64_t>(iz) << 42);
    }
    static uint64_t hash(uint64_t key) { return (key * 0x9E3779B97F4A7C15ull) >> 17; }

    // The slot of cell (ix, iy, iz) of grid g (on the grid), inserting `fresh` if the cell is
    // new (then returns -1 - fresh).
    template <class T>
    int32_t find_or_insert(const Grid<T>& g, int32_t ix, int32_t iy, int32_t iz, int32_t fresh) {
        if (!dense)
            return hash_find_or_insert(pack(ix, iy, iz), fresh);
        const int32_t lin = g.linear(ix, iy, iz);
        if (stamp[lin] == epoch)
            return dense_slot[lin];
        stamp[lin] = epoch;
        dense_slot[lin] = fresh;
        return -1 - fresh;
    }

    // Hash mode: the slot of a cell, inserting `fresh` if it is new (then returns -1 - fresh).
    int32_t hash_find_or_insert(uint64_t key, int32_t fresh) {
        for (uint64_t h = hash(key);; ++h) {
            const uint64_t e = h & mask;
            if (keys[e] == key)
                return hash_slot[e];
            if (keys[e] == kEmpty) {
                keys[e] = key;
                hash_slot[e] = fresh;
                return -1 - fresh;
            }
        }
    }

    // The slot of cell (ix, iy, iz) of grid g (on the grid), or -1 when it is empty.
    template <class T>
    int32_t find(const Grid<T>& g, int32_t ix, int32_t iy, int32_t iz) const {
        if (dense) {
            const int32_t lin = g.linear(ix, iy, iz);
            return stamp[lin] == epoch ? dense_slot[lin] : -1;
        }
        const uint64_t key = pack(ix, iy, iz);
        for (uint64_t h = hash(key);; ++h) {
            const uint64_t e = h & mask;
            if (keys[e] == key)
                return hash_slot[e];
            if (keys[e] == kEmpty)
                return -1;
        }
    }
};

// Dense linear cell index of points [from, to), into lin[0, to - from).
template <class T>
OCCBENCH_INLINE void dense_cells_body(const Points<T>& p, const Grid<T>& g, int64_t from, int64_t to,
                                      int32_t* __restrict lin) {
    const T sx = g.shift[0], sy = g.shift[1], sz = g.shift[2], inv = g.inv;
    const int32_t mx = g.dims[0] - 1, my = g.dims[1] - 1, mz = g.dims[2] - 1;
    const int32_t sy_ = g.stride_y, sz_ = g.stride_z;
    const T* __restrict x = p.xs + from;
    const T* __restrict y = p.ys + from;
    const T* __restrict z = p.zs + from;
    for (int64_t i = 0, n = to - from; i < n; ++i) {
        int32_t ix = static_cast<int32_t>((x[i] + sx) * inv);
        int32_t iy = static_cast<int32_t>((y[i] + sy) * inv);
        int32_t iz = static_cast<int32_t>((z[i] + sz) * inv);
        ix = ix < mx ? ix : mx;
        iy = iy < my ? iy : my;
        iz = iz < mz ? iz : mz;
        ix = ix > 0 ? ix : 0;
        iy = iy > 0 ? iy : 0;
        iz = iz > 0 ? iz : 0;
        lin[i] = ix + sy_ * iy + sz_ * iz;
    }
}
OCCBENCH_CLONES inline void dense_cells(const Points<float>& p, const Grid<float>& g, int64_t from,
                                        int64_t to, int32_t* lin) {
    dense_cells_body(p, g, from, to, lin);
}
OCCBENCH_CLONES inline void dense_cells(const Points<double>& p, const Grid<double>& g, int64_t from,
                                        int64_t to, int32_t* lin) {
    dense_cells_body(p, g, from, to, lin);
}

// Points are taken in blocks this long, so that their cell indices stay in cache between the
// pass that computes them and the pass that uses them.
constexpr int64_t kBlock = 4096;

// Counts the occupied cells of grid g. Counting stops once more than stop_above cells are
// occupied (checked a block at a time) and returns an estimate of the full count,
// extrapolated from the share counted so far; otherwise the exact count. `lin` is scratch for the points'
// dense cell indices.
template <class T>
double count_cells(const Points<T>& p, const Grid<T>& g, int64_t stop_above, CellIndex& index) {
    const int64_t n = p.n;
    index.reset(g, std::min<int64_t>(n, stop_above + 1));
    int64_t count = 0;
    if (g.dense) {
        alignas(64) int32_t lin[kBlock];
        uint32_t* stamp = index.stamp.data();
        const uint32_t epoch = index.epoch;
        for (int64_t from = 0; from < n; from += kBlock) {
            const int64_t to = std::min(n, from + kBlock);
            dense_cells(p, g, from, to, lin);
            // Branch-free: which points open a cell follows no pattern a branch predictor
            // learns (about one point in ten, in runs of a ring's cells), and no stored value
            // depends on a load, so no point waits on another through memory.
            for (int64_t i = 0; i < to - from; ++i) {
                count += stamp[lin[i]] != epoch;
                stamp[lin[i]] = epoch;
            }
            if (count > stop_above)
                return double(count) * double(n) / double(to);
        }
        return double(count);
    }
    for (int64_t i = 0; i < n; ++i) {
        const uint64_t key = CellIndex::pack(g.coord(p.x(i), 0), g.coord(p.y(i), 1), g.coord(p.z(i), 2));
        if (index.hash_find_or_insert(key, 0) < 0 && ++count > stop_above)
            return double(count) * double(n) / double(i + 1);
    }
    return double(count);
}

// Occupied cells numbered in first-seen order ("slots").
struct Slots {
    Scratch<int32_t> of;              // per point: its cell's slot
    std::vector<int32_t> first;       // per slot: its first point
    std::vector<int32_t> cx, cy, cz;  // per slot: its cell's grid coordinates
    int64_t count() const { return static_cast<int64_t>(first.size()); }
};

// Numbers the occupied cells of grid g in first-seen order; the index then maps cells to
// slots. Returns how many there are.
template <class T>
double assign_slots(const Points<T>& p, const Grid<T>& g, CellIndex& index, Slots& out) {
    const int64_t n = p.n;
    index.reset(g, n);
    out.of.resize(n);
    out.first.clear();
    int32_t* slot_of = out.of.data();
    if (g.dense) {
        alignas(64) int32_t lin[kBlock];
        uint32_t* stamp = index.stamp.data();
        int32_t* slots = index.dense_slot.data();
        const uint32_t epoch = index.epoch;
        for (int64_t from = 0; from < n; from += kBlock) {
            const int64_t to = std::min(n, from + kBlock);
            dense_cells(p, g, from, to, lin);
            for (int64_t i = from; i < to; ++i) {
                const int32_t l = lin[i - from];
                // Rare (about one point in ten): no store on the common path. Two branch-free
                // forms were slower on a new cloud each call: the new slot stored through a
                // selected address (each point's slot then waits on the store before it), and a
                // backward pass marking each cell's first point before a forward one numbering
                // them (1.00-1.03x the time of the two stages).
                if (stamp[l] != epoch) {
                    stamp[l] = epoch;
                    slots[l] = static_cast<int32_t>(out.first.size());
                    out.first.push_back(static_cast<int32_t>(i));
                }
                slot_of[i] = slots[l];
            }
        }
    } else {
        for (int64_t i = 0; i < n; ++i) {
            const uint64_t key = CellIndex::pack(g.coord(p.x(i), 0), g.coord(p.y(i), 1), g.coord(p.z(i), 2));
            const int32_t fresh = static_cast<int32_t>(out.first.size());
            int32_t s = index.hash_find_or_insert(key, fresh);
            if (s < 0) {
                s = fresh;
                out.first.push_back(static_cast<int32_t>(i));
            }
            slot_of[i] = s;
        }
    }
    const int64_t cells = out.count();
    out.cx.resize(cells);
    out.cy.resize(cells);
    out.cz.resize(cells);
    for (int64_t s = 0; s < cells; ++s) {
        const int32_t i = out.first[s];
        out.cx[s] = g.coord(p.x(i), 0);
        out.cy[s] = g.coord(p.y(i), 1);
        out.cz[s] = g.coord(p.z(i), 2);
    }
    return double(cells);
}

// How a cell picks its representative.
enum class Representative {
    kCentre,    // the point nearest the cell's centre (the paper's cell sampling)
    kCentroid,  // the point nearest the mean of the cell's points (follows the surface)
};

// Scratch of representatives(), reused across calls: per slot, its target (the cell's centre
// or its points' mean), the nearest squared distance to it so far, and its point count.
template <class T>
struct RepresentativeScratch {
    Scratch<T> tx, ty, tz, best;
    Scratch<int32_t> count;
};

// Each slot's representative: the point nearest the cell's centre or its points' mean (summed
// in input order, in the input's precision), the lowest index among ties; its input index goes
// to rep, per slot. With `own`, also each point's squared distance to its cell's representative,
// by input index, -1 for the representatives themselves.
//
// Every pass reads the points in input order and keeps the current run's cell (a scan's points
// come in runs of one cell) in registers: the per-slot tables are written once a run, so the
// points of a run do not wait on each other through memory, and nothing of size n is written
// but `own`.
template <class T>
void representatives(const Points<T>& p, const Grid<T>& g, const Slots& slots, Representative how,
                     RepresentativeScratch<T>& r, std::vector<int32_t>& rep, Scratch<T>* own) {
    const int64_t n = p.n, cells = slots.count();
    const int32_t* slot_of = slots.of.data();
    const T* __restrict x = p.xs;
    const T* __restrict y = p.ys;
    const T* __restrict z = p.zs;
    r.tx.resize(cells);
    r.ty.resize(cells);
    r.tz.resize(cells);
    T* __restrict tx = r.tx.data();
    T* __restrict ty = r.ty.data();
    T* __restrict tz = r.tz.data();
    if (how == Representative::kCentre) {
        for (int64_t s = 0; s < cells; ++s) {
            tx[s] = (T(slots.cx[s]) + T(0.5)) * g.size - g.shift[0];
            ty[s] = (T(slots.cy[s]) + T(0.5)) * g.size - g.shift[1];
            tz[s] = (T(slots.cz[s]) + T(0.5)) * g.size - g.shift[2];
        }
    } else {
        r.count.resize(cells);
        int32_t* __restrict count = r.count.data();
        for (int64_t s = 0; s < cells; ++s) {
            tx[s] = ty[s] = tz[s] = T(0);
            count[s] = 0;
        }
        int32_t cur = slot_of[0], run = 0;
        T sx = 0, sy = 0, sz = 0;
        for (int64_t i = 0; i < n; ++i) {
            const int32_t s = slot_of[i];
            if (s != cur) {
                tx[cur] = sx;
                ty[cur] = sy;
                tz[cur] = sz;
                count[cur] += run;
                cur = s;
                sx = tx[s];
                sy = ty[s];
                sz = tz[s];
                run = 0;
            }
            sx += x[i];
            sy += y[i];
            sz += z[i];
            ++run;
        }
        tx[cur] = sx;
        ty[cur] = sy;
        tz[cur] = sz;
        count[cur] += run;
        for (int64_t s = 0; s < cells; ++s) {
            const T inv = T(1) / T(count[s]);
            tx[s] *= inv;
            ty[s] *= inv;
            tz[s] *= inv;
        }
    }
    r.best.resize(cells);
    T* __restrict best = r.best.data();
    rep.resize(cells);
    int32_t* __restrict arg = rep.data();
    for (int64_t s = 0; s < cells; ++s) {
        best[s] = std::numeric_limits<T>::infinity();
        arg[s] = slots.first[s];
    }
    {
        int32_t cur = slot_of[0], at = arg[cur];
        T near = best[cur], cx = tx[cur], cy = ty[cur], cz = tz[cur];
        for (int64_t i = 0; i < n; ++i) {
            const int32_t s = slot_of[i];
            if (s != cur) {
                best[cur] = near;
                arg[cur] = at;
                cur = s;
                near = best[s];
                at = arg[s];
                cx = tx[s];
                cy = ty[s];
                cz = tz[s];
            }
            const T dx = x[i] - cx, dy = y[i] - cy, dz = z[i] - cz;
            const T d = (dx * dx + dy * dy) + dz * dz;
            const bool nearer = d < near;  // strict: the lowest index among ties
            at = nearer ? static_cast<int32_t>(i) : at;
            near = nearer ? d : near;
        }
        best[cur] = near;
        arg[cur] = at;
    }
    if (!own)
        return;
    // The representatives' coordinates replace the targets.
    for (int64_t s = 0; s < cells; ++s) {
        tx[s] = x[arg[s]];
        ty[s] = y[arg[s]];
        tz[s] = z[arg[s]];
    }
    own->resize(n);
    T* __restrict u = own->data();
    for (int64_t i = 0; i < n; ++i) {
        const int32_t s = slot_of[i];
        const T dx = x[i] - tx[s], dy = y[i] - ty[s], dz = z[i] - tz[s];
        u[i] = (dx * dx + dy * dy) + dz * dz;
    }
    for (int64_t s = 0; s < cells; ++s)
        u[arg[s]] = T(-1);
}

}  // namespace occbench

// Cell (voxel) grids over a cloud: counting occupied cells, grouping points by cell, and
// picking one representative point per cell.
//
// A grid is a cell size and an origin at the cloud's bounding-box minimum shifted down by a
// fraction of a cell per axis. Point p lies in cell floor((p - lo + shift * size) / size),
// evaluated in the input's precision the same way everywhere (Grid::coord, dense_cells).
// Occupied cells are numbered ("slots") in the order of their first point in the input, which
// is also the order of the sample. Grids of moderate size index cells in a dense array with a border of
// two empty cells (so neighbour lookups need no bounds checks); larger ones use an
// open-addressing hash of packed cell coordinates.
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

#ifdef __SSE2__
#include <emmintrin.h>
#endif

namespace occbench {

// Cell coordinates are packed into 21 bits each of a 64-bit hash key.
constexpr int64_t kMaxCellsPerAxis = int64_t(1) << 21;
constexpr int64_t kBorder = 2;  // empty cells around a dense grid

// The cloud as structure-of-arrays coordinates relative to its bounding-box minimum (so every
// coordinate is >= 0), in the input's precision.
template <class T>
struct Relative {
    std::vector<T> x, y, z;
    Bounds bounds{};
    int64_t n = 0;
};

#ifdef __SSE2__
// The SSE2 operations of range_of, for 4 floats or 2 doubles a vector.
template <class T>
struct Sse2;

template <>
struct Sse2<float> {
    using V = __m128;
    static constexpr int kLanes = 4;
    static V set1(float v) { return _mm_set1_ps(v); }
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
    static V set1(double v) { return _mm_set1_pd(v); }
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

// Minimum and maximum of v[0..n), n >= 1; false if any value is NaN or inf (then lo and hi
// are meaningless). SSE2 is part of x86-64, so the vector path needs no CPU check.
template <class T>
bool range_of(const T* v, int64_t n, T& lo, T& hi) {
    int64_t i = 0;
    T l = v[0], h = v[0];
    bool ok = true;
#ifdef __SSE2__
    using S = Sse2<T>;
    typename S::V vl = S::set1(v[0]), vh = vl, bad = S::zero();
    for (; i + S::kLanes <= n; i += S::kLanes) {
        const typename S::V x = S::load(v + i);
        vl = S::min(vl, x);
        vh = S::max(vh, x);
        bad = S::non_finite(bad, x);
    }
    T a[S::kLanes], b[S::kLanes];
    std::memcpy(a, &vl, sizeof a);
    std::memcpy(b, &vh, sizeof b);
    for (int j = 0; j < S::kLanes; ++j) {
        l = a[j] < l ? a[j] : l;
        h = b[j] > h ? b[j] : h;
    }
    ok = S::none(bad);
#endif
    for (; i < n; ++i) {
        l = v[i] < l ? v[i] : l;
        h = v[i] > h ? v[i] : h;
        ok &= (v[i] - v[i]) == T(0);
    }
    lo = l;
    hi = h;
    return ok;
}

template <class T>
void make_relative(const Cloud<T>& c, const char* what, Relative<T>& r) {
    const int64_t n = c.n;
    r.n = n;
    r.x.resize(n);
    r.y.resize(n);
    r.z.resize(n);
    T* axes[3] = {r.x.data(), r.y.data(), r.z.data()};
    for (int64_t i = 0; i < n; ++i) {
        axes[0][i] = c.x(i);
        axes[1][i] = c.y(i);
        axes[2][i] = c.z(i);
    }
    bool finite = true;
    for (int a = 0; a < 3; ++a) {
        T lo, hi;
        finite &= range_of(axes[a], n, lo, hi);
        r.bounds.lo[a] = static_cast<double>(lo);
        r.bounds.hi[a] = static_cast<double>(hi);
    }
    if (!finite)
        bounds_of_finite(c, what);  // throws, naming the first bad point
    check_span<T>(r.bounds, what);
    for (int a = 0; a < 3; ++a) {
        // Coordinates relative to the minimum are computed in the input's precision; a spread
        // that overflows it would turn them into inf.
        const T spread = static_cast<T>(r.bounds.hi[a]) - static_cast<T>(r.bounds.lo[a]);
        if (!(spread - spread == T(0)))
            throw std::invalid_argument(std::string(what) + ": the cloud spans " +
                                        std::to_string(r.bounds.lo[a]) + " to " +
                                        std::to_string(r.bounds.hi[a]) + " along axis " + std::to_string(a) +
                                        ", a range that overflows its precision; rescale it");
    }
    for (int a = 0; a < 3; ++a) {
        T* v = axes[a];
        const T lo = static_cast<T>(r.bounds.lo[a]);
        for (int64_t i = 0; i < n; ++i)
            v[i] -= lo;
    }
}

template <class T>
struct Grid {
    T size, inv;
    T shift[3];       // origin offset per axis, in the cloud's units (shift fraction * size)
    int32_t dims[3];  // cells per axis covering the cloud
    bool dense;
    int32_t stride_y, stride_z;  // dense: linear index steps, border included (dense grids fit int32)

    // Cell of a relative coordinate (>= 0) along one axis, clamped onto the grid; branch-free
    // so that the loops calling it vectorise.
    int32_t coord(T v, int a) const {
        const int32_t i = static_cast<int32_t>((v + shift[a]) * inv);
        const int32_t top = i < dims[a] - 1 ? i : dims[a] - 1;
        return top > 0 ? top : 0;  // never off the grid, whatever the rounding
    }
    int32_t linear(int32_t ix, int32_t iy, int32_t iz) const {
        return (ix + int32_t(kBorder)) + stride_y * (iy + int32_t(kBorder)) +
               stride_z * (iz + int32_t(kBorder));
    }
};

// The grid of cell edge `size` over bounds b, its origin shifted down by shift[a] cells.
// Dense when its cells (border included) number at most `dense_cap`.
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
        cells *= span + 2 * kBorder;
    }
    g.dense = cells <= static_cast<double>(dense_cap);
    g.stride_y = g.dense ? g.dims[0] + 2 * int32_t(kBorder) : 0;
    g.stride_z = g.dense ? g.stride_y * (g.dims[1] + 2 * int32_t(kBorder)) : 0;
    return g;
}

// Which slot each occupied cell has, for one grid at a time. Per-thread and reused across
// calls, so that repeated sampling allocates nothing: dense stamps carry an epoch, so a new
// grid needs no clearing.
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
            const int64_t cells = int64_t(g.stride_z) * (g.dims[2] + 2 * kBorder);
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

    // Dense mode: the slot at a linear index (border included), or -1 when it is empty.
    int32_t dense_find(int32_t lin) const { return stamp[lin] == epoch ? dense_slot[lin] : -1; }

    // The slot of cell (ix, iy, iz) of grid g, or -1 when it is empty. In dense mode the
    // cell may lie up to kBorder cells off the grid.
    template <class T>
    int32_t find(const Grid<T>& g, int64_t ix, int64_t iy, int64_t iz) const {
        if (dense) {
            return dense_find(g.linear(int32_t(ix), int32_t(iy), int32_t(iz)));
        }
        if (ix < 0 || iy < 0 || iz < 0 || ix >= g.dims[0] || iy >= g.dims[1] || iz >= g.dims[2])
            return -1;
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

inline CellIndex& thread_cell_index() {
    thread_local CellIndex index;
    return index;
}

// Scratch of a counting pass.
struct CellPass {
    std::vector<int32_t> lin;  // per point: dense linear cell index (dense grids)
};

// The per-point loops below vectorise far better with AVX2's integer min and multiply than
// with baseline SSE2, so where the compiler can, each is built twice and the CPU picks one at
// load time. The inlined template bodies take the ISA of the clone they are inlined into.
#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__) && !defined(__SANITIZE_ADDRESS__)
#define OCCBENCH_CLONES __attribute__((target_clones("avx2", "default")))
#else
#define OCCBENCH_CLONES
#endif
#define OCCBENCH_INLINE inline __attribute__((always_inline))

// Dense linear cell index of every point.
template <class T>
OCCBENCH_INLINE void dense_cells_body(const Relative<T>& r, const Grid<T>& g, int32_t* __restrict lin) {
    const T sx = g.shift[0], sy = g.shift[1], sz = g.shift[2], inv = g.inv;
    const int32_t mx = g.dims[0] - 1, my = g.dims[1] - 1, mz = g.dims[2] - 1;
    const int32_t sy_ = g.stride_y, sz_ = g.stride_z;
    const int32_t base = int32_t(kBorder) * (1 + sy_ + sz_);
    const T* __restrict x = r.x.data();
    const T* __restrict y = r.y.data();
    const T* __restrict z = r.z.data();
    for (int64_t i = 0, n = r.n; i < n; ++i) {
        int32_t ix = static_cast<int32_t>((x[i] + sx) * inv);
        int32_t iy = static_cast<int32_t>((y[i] + sy) * inv);
        int32_t iz = static_cast<int32_t>((z[i] + sz) * inv);
        ix = ix < mx ? ix : mx;
        iy = iy < my ? iy : my;
        iz = iz < mz ? iz : mz;
        ix = ix > 0 ? ix : 0;
        iy = iy > 0 ? iy : 0;
        iz = iz > 0 ? iz : 0;
        lin[i] = base + ix + sy_ * iy + sz_ * iz;
    }
}
OCCBENCH_CLONES inline void dense_cells(const Relative<float>& r, const Grid<float>& g, int32_t* lin) {
    dense_cells_body(r, g, lin);
}
OCCBENCH_CLONES inline void dense_cells(const Relative<double>& r, const Grid<double>& g, int32_t* lin) {
    dense_cells_body(r, g, lin);
}

// Counts the occupied cells of grid g. Counting stops once more than stop_above cells are
// occupied and returns an estimate of the full count, extrapolated from the share counted so
// far; otherwise the exact count. Leaves the points' dense cell indices in pass.lin.
template <class T>
double count_cells(const Relative<T>& r, const Grid<T>& g, int64_t stop_above, CellIndex& index,
                   CellPass& pass) {
    const int64_t n = r.n;
    index.reset(g, std::min<int64_t>(n, stop_above + 1));
    int64_t count = 0;
    if (g.dense) {
        pass.lin.resize(n);
        dense_cells(r, g, pass.lin.data());
        const int32_t* lin = pass.lin.data();
        uint32_t* stamp = index.stamp.data();
        const uint32_t epoch = index.epoch;
        // Stamps are written only for new cells (about one point in ten): an unconditional
        // write would chain every point to the previous one through memory.
        for (int64_t i = 0; i < n; ++i) {
            if (stamp[lin[i]] != epoch) {
                stamp[lin[i]] = epoch;
                if (++count > stop_above)
                    return double(count) * double(n) / double(i + 1);
            }
        }
        return double(count);
    }
    for (int64_t i = 0; i < n; ++i) {
        const uint64_t key = CellIndex::pack(g.coord(r.x[i], 0), g.coord(r.y[i], 1), g.coord(r.z[i], 2));
        if (index.hash_find_or_insert(key, 0) < 0 && ++count > stop_above)
            return double(count) * double(n) / double(i + 1);
    }
    return double(count);
}

// Occupied cells numbered in first-seen order ("slots"), with the points grouped by cell.
template <class T>
struct CellLayout {
    std::vector<int32_t> slot_of;        // per point: its cell's slot
    std::vector<int32_t> start;          // per slot: first position in `order`; start[cells] = n
    std::vector<int32_t> order;          // point indices grouped by slot, ascending within a slot
    std::vector<T> x, y, z;              // relative coordinates in `order`'s order
    std::vector<int32_t> stream_pos[4];  // scratch of group_by_cell
    int64_t cells() const { return static_cast<int64_t>(start.size()) - 1; }
};

// Numbers the occupied cells of grid g in first-seen order and groups the points by cell. The
// thread's index then maps cells to slots. Uses pass.lin from count_cells on g.
//
// The histogram and the scatter run as four interleaved streams over the quarters of the
// cloud, each with its own counters: consecutive points of a scan share cells, and a single
// stream would chain every update to the previous one through memory.
template <class T>
void group_by_cell(const Relative<T>& r, const Grid<T>& g, CellIndex& index, const CellPass& pass,
                   CellLayout<T>& out) {
    const int64_t n = r.n;
    index.reset(g, n);
    out.slot_of.resize(n);
    int32_t* slot_of = out.slot_of.data();
    int32_t count = 0;
    if (g.dense) {
        const int32_t* lin = pass.lin.data();
        uint32_t* stamp = index.stamp.data();
        int32_t* slots = index.dense_slot.data();
        const uint32_t epoch = index.epoch;
        for (int64_t i = 0; i < n; ++i) {
            const int32_t l = lin[i];
            if (stamp[l] != epoch) {  // rare: no store on the common path (see count_cells)
                stamp[l] = epoch;
                slots[l] = count++;
            }
            slot_of[i] = slots[l];
        }
    } else {
        for (int64_t i = 0; i < n; ++i) {
            const uint64_t key = CellIndex::pack(g.coord(r.x[i], 0), g.coord(r.y[i], 1), g.coord(r.z[i], 2));
            int32_t s = index.hash_find_or_insert(key, count);
            if (s < 0) {
                s = -1 - s;
                ++count;
            }
            slot_of[i] = s;
        }
    }
    constexpr int kStreams = 4;
    const int64_t bounds[kStreams + 1] = {0, n / 4, n / 2, 3 * n / 4, n};
    std::vector<int32_t>* pos = out.stream_pos;
    for (int k = 0; k < kStreams; ++k)
        pos[k].assign(count, 0);
    const int64_t quarter = n / 4;
    for (int64_t i = 0; i < quarter; ++i)
        for (int k = 0; k < kStreams; ++k)
            ++pos[k][slot_of[bounds[k] + i]];
    for (int k = 0; k < kStreams; ++k)
        for (int64_t i = bounds[k] + quarter; i < bounds[k + 1]; ++i)
            ++pos[k][slot_of[i]];
    out.start.resize(count + 1);
    int32_t at = 0;
    for (int32_t s = 0; s < count; ++s) {  // counts -> each stream's first position in the slot
        out.start[s] = at;
        for (int k = 0; k < kStreams; ++k) {
            const int32_t c = pos[k][s];
            pos[k][s] = at;
            at += c;
        }
    }
    out.start[count] = at;
    out.order.resize(n);
    int32_t* order = out.order.data();
    for (int64_t i = 0; i < quarter; ++i)
        for (int k = 0; k < kStreams; ++k) {
            const int64_t j = bounds[k] + i;
            order[pos[k][slot_of[j]]++] = static_cast<int32_t>(j);
        }
    for (int k = 0; k < kStreams; ++k)
        for (int64_t j = bounds[k] + quarter; j < bounds[k + 1]; ++j)
            order[pos[k][slot_of[j]]++] = static_cast<int32_t>(j);
    out.x.resize(n);
    out.y.resize(n);
    out.z.resize(n);
    for (int64_t j = 0; j < n; ++j) {
        out.x[j] = r.x[order[j]];
        out.y[j] = r.y[order[j]];
        out.z[j] = r.z[order[j]];
    }
}

// How a cell picks its representative.
enum class Representative {
    kCentre,    // the point nearest the cell's centre (the paper's cell sampling)
    kCentroid,  // the point nearest the mean of the cell's points (follows the surface)
};

// Per slot, the position in layout order of its representative (lowest index among ties).
template <class T>
void representatives(const CellLayout<T>& L, const Grid<T>& g, Representative how,
                     std::vector<int32_t>& rep) {
    const int64_t cells = L.cells();
    rep.resize(cells);
    for (int64_t s = 0; s < cells; ++s) {
        const int32_t a = L.start[s], b = L.start[s + 1];
        T cx, cy, cz;
        if (how == Representative::kCentre) {
            cx = (T(g.coord(L.x[a], 0)) + T(0.5)) * g.size - g.shift[0];
            cy = (T(g.coord(L.y[a], 1)) + T(0.5)) * g.size - g.shift[1];
            cz = (T(g.coord(L.z[a], 2)) + T(0.5)) * g.size - g.shift[2];
        } else {
            T sx = 0, sy = 0, sz = 0;
            for (int32_t j = a; j < b; ++j) {
                sx += L.x[j];
                sy += L.y[j];
                sz += L.z[j];
            }
            const T inv = T(1) / T(b - a);
            cx = sx * inv;
            cy = sy * inv;
            cz = sz * inv;
        }
        int32_t best = a;
        T best_d = std::numeric_limits<T>::infinity();
        for (int32_t j = a; j < b; ++j) {  // ascending index within the slot: strict < keeps the lowest
            const T dx = L.x[j] - cx, dy = L.y[j] - cy, dz = L.z[j] - cz;
            const T d = (dx * dx + dy * dy) + dz * dz;
            if (d < best_d) {
                best_d = d;
                best = j;
            }
        }
        rep[s] = best;
    }
}

// Dense grids may hold up to this many cells: enough for any grid of a few cells per point.
inline int64_t dense_cap_for(int64_t n) {
    return std::min<int64_t>(std::max<int64_t>(16 * n, int64_t(1) << 16), int64_t(1) << 22);
}

}  // namespace occbench

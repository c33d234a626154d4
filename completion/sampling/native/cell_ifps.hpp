// Cell sampling at a given size, and Cell-IFPS: cell sampling with a cell size chosen so that
// most of the sample comes from cells, completed to exactly k points by farthest point steps.
//
// Cell size. Occupied cells scale roughly as size^-D (D = 2 on a surface, 1 along the rings
// of a sparse scan, 3 in a volume). The first size is sqrt(A / target), A the bounding box's
// half surface; each further size solves that power law through the last two counts (D
// clamped to [1, 2.5] and trusted only between counts more than 10% apart, since counts jitter
// with the grid's phase), or bisects geometrically the bracket of sizes known to give too many
// and too few cells when the power law leaves it. The search stops at the first count inside
// [fill * k - k/8, fill * k], or after 6 passes keeping the largest count not above fill * k.
// Counting stops early past 2k cells and extrapolates. A large cloud is searched on every
// s-th point only (about kSearchPoints of them): a subsample misses a few sparse cells, so it
// aims a little lower, and the one pass that groups the whole cloud gives the exact count (a
// count above fill * k, rare, grows the cells and groups again).
//
// Correction. The k - count missing points are added by exact farthest point steps: each
// added point is the one farthest from everything chosen so far (the representatives and the
// points added before it), as IFPS continued from the cell sample would choose. A point's
// distance to its own cell's representative bounds its distance to the chosen set from above.
// A tournament tree orders the cells by the largest distance of their points; a cell's
// distances are made exact (lowered by the representatives of the cells near enough to
// matter) only when it reaches the top, and each added point lowers at once the points of the
// cells near enough to matter: every distance is at most the top's, so only cells within that
// distance of the added point can change. Because the count never overshoots k, no point is
// ever removed.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <stdexcept>
#include <vector>

#include "cells.hpp"
#include "cloud.hpp"
#include "simd.hpp"

namespace occbench {

struct CellIfpsInfo {
    double cell_size = 0;  // the chosen cell size, in the cloud's units
    int64_t cells = 0;     // points taken by cell sampling
    int64_t added = 0;     // points added by farthest point steps
    int passes = 0;        // passes over points that counted or grouped cells
};

constexpr int kMaxSearchPasses = 6;
constexpr int64_t kSearchPoints = 8192;  // clouds above twice this are searched on a subsample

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

// Lowers dist[a..b) by the squared distances to (px, py, pz) and returns the largest.
template <class T>
T lower_scalar(T* dist, const T* x, const T* y, const T* z, int32_t a, int32_t b, T px, T py, T pz) {
    T top = -std::numeric_limits<T>::infinity();
    for (int32_t j = a; j < b; ++j) {
        const T dx = x[j] - px, dy = y[j] - py, dz = z[j] - pz;
        const T d = (dx * dx + dy * dy) + dz * dz;
        const T m = d < dist[j] ? d : dist[j];
        dist[j] = m;
        top = m > top ? m : top;
    }
    return top;
}

#ifdef OCCBENCH_X86
// lower_scalar by lanes; the last, partial vector is loaded and stored under a mask.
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

// Lowers dist[a..b) by the squared distances to the points (px, py, pz)[0..count), count a
// multiple of the lane width (padded with points at the largest coordinate, whose squared
// distance is inf). Returns the largest distance.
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
template <class T>
__attribute__((target("avx2"))) T lower_by_all_avx2(T* dist, const T* x, const T* y, const T* z, int32_t a,
                                                    int32_t b, const T* px, const T* py, const T* pz,
                                                    int32_t count) {
    using A = Avx2<T>;
    constexpr int L = A::kLanes;
    T top = -std::numeric_limits<T>::infinity();
    for (int32_t j = a; j < b; ++j) {
        const typename A::V cx = A::set1(x[j]), cy = A::set1(y[j]), cz = A::set1(z[j]);
        typename A::V d = A::set1(dist[j]);
        for (int32_t q = 0; q < count; q += L) {
            const typename A::V dx = A::sub(cx, A::load(px + q));
            const typename A::V dy = A::sub(cy, A::load(py + q));
            const typename A::V dz = A::sub(cz, A::load(pz + q));
            d = A::min(d, A::add(A::add(A::mul(dx, dx), A::mul(dy, dy)), A::mul(dz, dz)));
        }
        // the smallest lane: the largest of the negated lanes
        const T nearest = -A::largest(A::sub(A::zero(), d));
        dist[j] = nearest;
        top = nearest > top ? nearest : top;
    }
    return top;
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

// Appends to (nx, ny, nz) the points (px, py, pz)[from..to) whose squared distance to the box
// (lo xyz, hi xyz) is below `bound`.
template <class T>
void gather_near_scalar(const T* box, const T* px, const T* py, const T* pz, int32_t from, int32_t to,
                        T bound, std::vector<T>& nx, std::vector<T>& ny, std::vector<T>& nz) {
    for (int32_t j = from; j < to; ++j) {
        const T gx = std::max({box[0] - px[j], px[j] - box[3], T(0)});
        const T gy = std::max({box[1] - py[j], py[j] - box[4], T(0)});
        const T gz = std::max({box[2] - pz[j], pz[j] - box[5], T(0)});
        if ((gx * gx + gy * gy) + gz * gz < bound) {
            nx.push_back(px[j]);
            ny.push_back(py[j]);
            nz.push_back(pz[j]);
        }
    }
}

#ifdef OCCBENCH_X86
template <class T>
__attribute__((target("avx2"))) void gather_near_avx2(const T* box, const T* px, const T* py, const T* pz,
                                                      int32_t from, int32_t to, T bound, std::vector<T>& nx,
                                                      std::vector<T>& ny, std::vector<T>& nz) {
    using A = Avx2<T>;
    constexpr int L = A::kLanes;
    const typename A::V zero = A::zero(), limit = A::set1(bound);
    const typename A::V lo[3] = {A::set1(box[0]), A::set1(box[1]), A::set1(box[2])};
    const typename A::V hi[3] = {A::set1(box[3]), A::set1(box[4]), A::set1(box[5])};
    int32_t j = from;
    for (; j + L <= to; j += L) {
        const typename A::V p[3] = {A::load(px + j), A::load(py + j), A::load(pz + j)};
        typename A::V gap[3];
        for (int a = 0; a < 3; ++a)
            gap[a] = A::max(A::max(A::sub(lo[a], p[a]), A::sub(p[a], hi[a])), zero);
        const typename A::V d2 =
            A::add(A::add(A::mul(gap[0], gap[0]), A::mul(gap[1], gap[1])), A::mul(gap[2], gap[2]));
        for (int hits = A::mask_of(A::less(d2, limit)); hits; hits &= hits - 1) {
            const int l = __builtin_ctz(hits);
            nx.push_back(px[j + l]);
            ny.push_back(py[j + l]);
            nz.push_back(pz[j + l]);
        }
    }
    gather_near_scalar(box, px, py, pz, j, to, bound, nx, ny, nz);
}
#endif

template <class T>
void gather_near(const T* box, const T* px, const T* py, const T* pz, int32_t from, int32_t to, T bound,
                 std::vector<T>& nx, std::vector<T>& ny, std::vector<T>& nz, bool simd) {
#ifdef OCCBENCH_X86
    if (simd && to - from >= Avx2<T>::kLanes)
        return gather_near_avx2(box, px, py, pz, from, to, bound, nx, ny, nz);
#endif
    (void)simd;
    gather_near_scalar(box, px, py, pz, from, to, bound, nx, ny, nz);
}

// The bounding box (lo xyz, hi xyz) of the points [from, to); lo > hi when there are none.
template <class T>
void bounding_box(const T* x, const T* y, const T* z, int32_t from, int32_t to, T out[6]) {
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

// The farthest point steps work on buckets of f x f x f cells (f a power of two chosen so
// that a bucket holds a few dozen candidates, for loops long enough to vectorise). They hold
// the points the steps may still choose ("candidates": those whose distance to their own
// cell's representative is at least a floor, since every other point is nearer the chosen
// set than that) and the representatives, each grouped by bucket.
template <class T>
struct Buckets {
    int32_t factor = 1;                  // cells per bucket edge
    Grid<T> grid{};                      // the buckets as a grid (its coordinates: cell coordinates / factor)
    CellIndex index;                     // bucket coordinates -> bucket
    std::vector<int32_t> of_slot;        // per slot: its bucket
    std::vector<int32_t> bx, by, bz;     // per bucket: its coordinates
    std::vector<int32_t> start;          // per bucket: first candidate; start[buckets] = the candidates
    std::vector<int32_t> index_of;       // per candidate: its input index
    std::vector<T> x, y, z;              // per candidate: relative coordinates
    std::vector<T> dist;                 // per candidate: squared distance to the chosen set, an upper
                                         // bound until its bucket is exact; -1 marks a chosen point
    std::vector<int32_t> rep_start;      // per bucket: first representative; rep_start[buckets] = cells
    std::vector<T> rx, ry, rz;           // per representative, by bucket: relative coordinates
    std::vector<T> box;                  // per bucket: its candidates' bounding box, then its
                                         // representatives' (12 values: lo xyz, hi xyz, twice)
    std::vector<int32_t> chosen;         // scratch: the candidates' input indices
    std::vector<int32_t> chosen_bucket;  // scratch: their buckets
    std::vector<T> chosen_dist;          // scratch: their own distances
    std::vector<int32_t> cursor;         // scratch of the grouping
    int32_t count() const { return static_cast<int32_t>(bx.size()); }
};

// Scratch of the farthest point steps, reused across calls.
template <class T>
struct FarthestScratch {
    std::vector<T> rx, ry, rz;  // per slot: its representative's coordinates
    Buckets<T> buckets;
    std::vector<T> key;                     // per bucket: the largest dist of its candidates (-1: none)
    std::vector<T> near_x, near_y, near_z;  // the representatives near one bucket
};

// Everything one thread's sampling reuses from call to call, so that it allocates nothing.
template <class T>
struct Workspace {
    Coordinates<T> points;  // the cloud, relative to its minimum
    Coordinates<T> search;  // the subsample the cell size search counts on
    CellIndex index;
    Slots slots;
    RepresentativeScratch<T> representatives;
    std::vector<int32_t> rep;  // per slot: its representative's input index
    FarthestScratch<T> farthest;
};

// In a shared library every use of a thread_local costs a lookup: callers take the reference
// once.
template <class T>
Workspace<T>& thread_workspace() {
    thread_local Workspace<T> w;
    return w;
}

// Cell sample of cloud c at a fixed cell size: input indices of the representatives, by slot.
template <class T>
std::vector<int64_t> cell_sample(const Cloud<T>& c, double size, Representative how) {
    Workspace<T>& w = thread_workspace<T>();
    const Points<T> p = checked_points(c, "cell_sample", w.points);
    const double no_shift[3] = {0, 0, 0};
    const Grid<T> g = make_grid<T>(p.bounds, size, no_shift, dense_cap_for(c.n), "cell_sample");
    assign_slots(p, g, w.index, w.slots, std::numeric_limits<int64_t>::max(), &w.representatives.sums);
    representatives(p, g, w.slots, how, w.representatives, true, w.rep);
    return std::vector<int64_t>(w.rep.begin(), w.rep.end());
}

// A size that surely gives a single cell on an unshifted grid (coordinates are clamped onto
// the grid).
inline double single_cell_size(const Bounds& b) {
    const double ext = b.max_extent();
    return ext > 0 ? std::nextafter(ext, INFINITY) : 1.0;
}

// Searches a cell size whose count on r lies in [accept, target]: the first such size, else
// the one of the largest count not above target, else a single cell. `dim` returns the last
// estimate of the count's power law.
//
// With `assign`, each pass also assigns r's points to slots (in w.slots), and `assigned` says
// whether they hold the returned size's assignment.
template <class T>
double search_size(const Points<T>& r, int64_t k, int64_t target, int64_t accept, const double shift[3],
                   Workspace<T>& w, CellIfpsInfo& info, double& dim, bool assign, bool& assigned) {
    assigned = false;
    const Bounds& b = r.bounds;
    const double ext = b.max_extent();
    const int64_t cap = dense_cap_for(r.n);
    const double single = single_cell_size(b);
    double best_size = single, best_count = 1;
    dim = 2.0;
    if (!(ext > 0))
        return best_size;
    const double min_size = ext / static_cast<double>(kMaxCellsPerAxis - 4);
    // The half surface of the bounding box, in units of ext^2 so it cannot overflow.
    const double ex = b.extent(0) / ext, ey = b.extent(1) / ext, ez = b.extent(2) / ext;
    const double area = ex * ey + ey * ez + ex * ez;
    double size = ext * (area > 0 ? std::sqrt(area / double(target)) : 1.0 / double(target));
    size = std::max(size, min_size);
    const double aim = 0.5 * (double(accept) + double(target));
    double too_small = 0.0, too_large = INFINITY;  // sizes known to give > and <= target cells
    double prev_size = 0, prev_count = 0;
    for (int p = 0; p < kMaxSearchPasses; ++p) {
        const Grid<T> g = make_grid<T>(b, size, shift, cap, "cell_ifps");
        const double count =
            assign ? assign_slots(r, g, w.index, w.slots, 2 * k) : count_cells(r, g, 2 * k, w.index);
        ++info.passes;
        if (count <= double(target)) {
            if (count > best_count) {
                best_count = count;
                best_size = size;
            }
            too_large = std::min(too_large, size);
            if (count >= double(accept)) {
                assigned = assign;
                return size;
            }
        } else {
            too_small = std::max(too_small, size);
        }
        if (p > 0 && std::abs(std::log(prev_count / count)) > 0.1 && prev_size != size) {
            const double d = std::log(prev_count / count) / std::log(size / prev_size);
            if (std::isfinite(d))
                dim = std::clamp(d, 1.0, 2.5);
        }
        double next = size * std::pow(count / aim, 1.0 / dim);
        if (too_small > 0 && std::isfinite(too_large) && !(next > too_small && next < too_large))
            next = std::sqrt(too_small * too_large);
        next = std::clamp(next, min_size, single);
        if (!std::isfinite(next) || next == size)
            break;
        prev_size = size;
        prev_count = count;
        size = next;
    }
    return best_size;
}

// Assigns the points to the cells of the chosen size, whose count is at most target (and at
// least accept where the search found one). Returns that grid; `summed` says whether the cells'
// sums were made on the way.
template <class T>
Grid<T> assign_at_chosen_size(const Points<T>& r, Workspace<T>& w, int64_t k, int64_t target, int64_t accept,
                              const double shift[3], CellIfpsInfo& info, bool& summed) {
    const double single = single_cell_size(r.bounds);
    const bool sub = r.n > 2 * kSearchPoints;
    const Points<T> searched = sub ? subsample(r, r.n / kSearchPoints, w.search) : r;
    // A subsample misses a few sparse cells, so its count aims a little lower.
    const int64_t top = sub ? std::max<int64_t>(accept, target - std::max<int64_t>(1, k / 32)) : target;
    double dim = 2.0;
    bool assigned = false;
    double size = search_size(searched, k, top, accept, shift, w, info, dim, !sub, assigned);
    const double no_shift[3] = {0, 0, 0};
    assigned = assigned && size < single;
    for (int attempt = 0;; ++attempt) {
        // The single cell holds everything only on an unshifted grid.
        const Grid<T> g =
            make_grid<T>(r.bounds, size, size >= single ? no_shift : shift, dense_cap_for(r.n), "cell_ifps");
        // The last assignment, of the whole cloud, also sums the cells for their centroids.
        summed = !assigned;
        if (!assigned) {
            assign_slots(r, g, w.index, w.slots, std::numeric_limits<int64_t>::max(),
                         &w.representatives.sums);
            ++info.passes;
        }
        assigned = false;
        const int64_t cells = w.slots.count();
        if (cells <= target) {
            info.cell_size = size;
            return g;
        }
        // Only a subsample's search gets here: grow the cells by the power law, then give up
        // on cells altogether (one cell always fits).
        const double grown =
            size * std::max(1.02, std::pow(double(cells) / (0.5 * double(accept + target)), 1.0 / dim));
        size = attempt < 2 && grown < single ? grown : single;
    }
}

// Squared distance of point i to its own cell's representative.
template <class T>
T own_distance(const Points<T>& r, const Slots& slots, const FarthestScratch<T>& f, int64_t i) {
    const int32_t s = slots.of[i];
    const T dx = r.x(i) - f.rx[s], dy = r.y(i) - f.ry[s], dz = r.z(i) - f.rz[s];
    return (dx * dx + dy * dy) + dz * dz;
}

// The candidates' floor for m farthest point steps. Steps stop where the largest distance
// falls below the floor (and are then run again from a lower one). Each step lowers its
// neighbours, so the m-th step's distance lies well below the m-th largest distance; the
// points above it grow with the points per cell, about as m * sqrt(n / cells), taken here
// twice over. A histogram of the own distances (of every fourth point of a large
// cloud), in units of the squared cell diagonal, places it.
template <class T>
T candidate_floor(const Points<T>& r, const Slots& slots, const std::vector<int32_t>& rep,
                  const FarthestScratch<T>& f, int64_t m, T size, double& expected) {
    const int64_t n = r.n, cells = slots.count();
    const double wanted = 2.0 * double(m) * std::sqrt(double(n) / double(std::max<int64_t>(cells, 1)));
    expected = double(n - cells);
    if (wanted >= 0.5 * double(n))
        return T(0);
    // A large cloud is read in blocks of 64 points, one block in four, so that three quarters
    // of the memory stays untouched.
    const int64_t block = 64, every = n >= 8192 ? 4 : 1;
    constexpr int kBins = 128;
    int64_t histogram[kBins] = {};
    const T per_bin = T(kBins) / (T(3) * size * size);
    for (int64_t from = 0; from < n; from += block * every)
        for (int64_t i = from; i < std::min(n, from + block); ++i) {
            const int b = static_cast<int>(own_distance(r, slots, f, i) * per_bin);
            histogram[b < kBins ? b : kBins - 1] += rep[slots.of[i]] != i;
        }
    int64_t above = 0;
    for (int b = kBins - 1; b > 0; --b) {
        above += histogram[b] * every;
        if (double(above) >= wanted) {
            expected = double(above);
            return T(b) / per_bin;
        }
    }
    return T(0);
}

// Fills the buckets: representatives and the points at or above `floor` that are not
// representatives, each in input order within its bucket.
template <class T>
void fill_buckets(const Points<T>& r, const Grid<T>& g, const Slots& slots, const std::vector<int32_t>& rep,
                  const FarthestScratch<T>& f, T floor, double expected, Buckets<T>& b) {
    const int64_t n = r.n, cells = slots.count();
    const int32_t* slot_of = slots.of.data();
    // A bucket should hold a few dozen candidates.
    const double per_cell = expected / double(std::max<int64_t>(cells, 1));
    b.factor = 1;
    while (b.factor < 8 && per_cell * b.factor * b.factor < 24.0)
        b.factor *= 2;
    b.grid = g;
    b.grid.size = g.size * T(b.factor);
    b.grid.inv = T(1) / b.grid.size;
    double total = 1;
    for (int a = 0; a < 3; ++a) {
        b.grid.dims[a] = (g.dims[a] + b.factor - 1) / b.factor;
        total *= b.grid.dims[a];
    }
    b.grid.dense = total <= double(dense_cap_for(cells));
    b.grid.stride_y = b.grid.dense ? b.grid.dims[0] : 0;
    b.grid.stride_z = b.grid.dense ? b.grid.stride_y * b.grid.dims[1] : 0;
    b.index.reset(b.grid, cells);
    b.of_slot.resize(cells);
    b.bx.clear();
    b.by.clear();
    b.bz.clear();
    for (int64_t s = 0; s < cells; ++s) {
        const int32_t ix = slots.cx[s] / b.factor, iy = slots.cy[s] / b.factor, iz = slots.cz[s] / b.factor;
        int32_t id = b.index.find_or_insert(b.grid, ix, iy, iz, b.count());
        if (id < 0) {
            id = -1 - id;
            b.bx.push_back(ix);
            b.by.push_back(iy);
            b.bz.push_back(iz);
        }
        b.of_slot[s] = id;
    }
    const int32_t buckets = b.count();
    // Representatives by bucket.
    b.rep_start.assign(buckets + 1, 0);
    for (int64_t s = 0; s < cells; ++s)
        ++b.rep_start[b.of_slot[s] + 1];
    for (int32_t k = 0; k < buckets; ++k)
        b.rep_start[k + 1] += b.rep_start[k];
    b.cursor.assign(b.rep_start.begin(), b.rep_start.end() - 1);
    b.rx.resize(cells);
    b.ry.resize(cells);
    b.rz.resize(cells);
    for (int64_t s = 0; s < cells; ++s) {
        const int32_t p = b.cursor[b.of_slot[s]]++;
        b.rx[p] = f.rx[s];
        b.ry[p] = f.ry[s];
        b.rz[p] = f.rz[s];
    }
    // The candidates, their buckets and own distances, compacted without a branch, and
    // counted by bucket.
    b.chosen.resize(n);
    b.chosen_bucket.resize(n);
    b.chosen_dist.resize(n);
    b.start.assign(buckets + 1, 0);
    int32_t* picked = b.chosen.data();
    int32_t* picked_bucket = b.chosen_bucket.data();
    T* picked_dist = b.chosen_dist.data();
    int64_t candidates = 0;
    {
        const T *rx = f.rx.data(), *ry = f.ry.data(), *rz = f.rz.data();
        const int32_t* reps = rep.data();
        const int32_t* bucket_of = b.of_slot.data();
        for (int64_t i = 0; i < n; ++i) {
            const int32_t s = slot_of[i];
            const T dx = r.x(i) - rx[s], dy = r.y(i) - ry[s], dz = r.z(i) - rz[s];
            const T u = (dx * dx + dy * dy) + dz * dz;
            picked[candidates] = static_cast<int32_t>(i);
            picked_bucket[candidates] = bucket_of[s];
            picked_dist[candidates] = u;
            candidates += (u >= floor) & (reps[s] != i);
        }
    }
    int32_t* start = b.start.data();
    for (int64_t c = 0; c < candidates; ++c)
        ++start[picked_bucket[c] + 1];
    for (int32_t k = 0; k < buckets; ++k)
        start[k + 1] += start[k];
    b.cursor.assign(b.start.begin(), b.start.end() - 1);
    b.index_of.resize(candidates);
    b.x.resize(candidates);
    b.y.resize(candidates);
    b.z.resize(candidates);
    b.dist.resize(candidates);
    int32_t* cursor = b.cursor.data();
    for (int64_t c = 0; c < candidates; ++c) {
        const int32_t i = picked[c];
        const int32_t p = cursor[picked_bucket[c]]++;
        b.index_of[p] = i;
        b.x[p] = r.x(i);
        b.y[p] = r.y(i);
        b.z[p] = r.z(i);
        b.dist[p] = picked_dist[c];
    }
    // Bounding boxes: a point's distance to a box never exceeds its distance, as computed, to
    // any point in the box (rounding is monotonic), so boxes prune without error.
    b.box.resize(12 * size_t(buckets));
    for (int32_t k = 0; k < buckets; ++k) {
        bounding_box(b.x.data(), b.y.data(), b.z.data(), b.start[k], b.start[k + 1], &b.box[12 * k]);
        bounding_box(b.rx.data(), b.ry.data(), b.rz.data(), b.rep_start[k], b.rep_start[k + 1],
                     &b.box[12 * k + 6]);
    }
}

// Squared distance between boxes (lo xyz, hi xyz); a point is a box of no extent.
template <class T>
T box_gap(const T* a, const T* b) {
    T d2 = 0;
    for (int i = 0; i < 3; ++i) {
        const T gap = std::max({a[i] - b[3 + i], b[i] - a[3 + i], T(0)});
        d2 += gap * gap;
    }
    return d2;
}

// Adds `m` points to the cell sample by exact farthest point steps, writing their input
// indices to out[0..m). `rep` holds each slot's representative's input index.
template <class T>
void add_farthest(const Points<T>& r, const Grid<T>& g, const Slots& slots, const std::vector<int32_t>& rep,
                  int64_t m, FarthestScratch<T>& f, int64_t* out) {
    const int32_t cells = static_cast<int32_t>(slots.count());
    const bool simd = cpu_has_avx2();
    f.rx.resize(cells);
    f.ry.resize(cells);
    f.rz.resize(cells);
    for (int32_t s = 0; s < cells; ++s) {
        f.rx[s] = r.x(rep[s]);
        f.ry[s] = r.y(rep[s]);
        f.rz[s] = r.z(rep[s]);
    }
    // Searches reach `pad` further, against the rounding of a point's cell coordinate.
    const T pad = g.size * T(1e-3) +
                  T(8) * std::numeric_limits<T>::epsilon() * (static_cast<T>(r.bounds.max_extent()) + g.size);
    Buckets<T>& b = f.buckets;
    // A floor set too high shows as the largest distance falling below it: then it falls
    // to a quarter, and after three tries to nothing.
    double expected = 0;
    T floor = candidate_floor(r, slots, rep, f, m, g.size, expected);
    for (int attempt = 1;; ++attempt, floor = attempt < 4 ? floor / T(4) : T(0)) {
        fill_buckets(r, g, slots, rep, f, floor, expected, b);
        const int32_t buckets = b.count(), factor = b.factor;
        const int32_t* start = b.start.data();
        const T *x = b.x.data(), *y = b.y.data(), *z = b.z.data();
        T* dist = b.dist.data();
        const T* box = b.box.data();
        // Calls visit(t) for every bucket t that meets the box [lo, hi].
        auto for_buckets_in = [&](const T lo[3], const T hi[3], auto&& visit) {
            int32_t from[3], to[3];
            for (int a = 0; a < 3; ++a) {
                from[a] = g.coord(lo[a] > T(0) ? lo[a] : T(0), a) / factor;
                to[a] = g.coord(hi[a] > T(0) ? hi[a] : T(0), a) / factor;
            }
            for (int32_t iz = from[2]; iz <= to[2]; ++iz)
                for (int32_t iy = from[1]; iy <= to[1]; ++iy)
                    for (int32_t ix = from[0]; ix <= to[0]; ++ix) {
                        const int32_t t = b.index.find(b.grid, ix, iy, iz);
                        if (t >= 0)
                            visit(t);
                    }
        };
        f.key.resize(buckets);
        T* key = f.key.data();
        auto set_key = [&](int32_t t, T k) { key[t] = k; };
        // Makes every candidate's distance exact: the representatives near enough to beat a
        // bucket's bounds are gathered, and each candidate is lowered by all of them at once.
        constexpr int32_t lanes = 32 / sizeof(T);
        const T far = std::numeric_limits<T>::max();
        for (int32_t t = 0; t < buckets; ++t) {
            if (start[t] == start[t + 1]) {
                key[t] = T(-1);
                continue;
            }
            const T* mine = box + 12 * t;  // its candidates' box
            T bound = T(-1);
            for (int32_t j = start[t]; j < start[t + 1]; ++j)
                bound = dist[j] > bound ? dist[j] : bound;
            const T reach = std::sqrt(bound) + pad;
            const T lo[3] = {mine[0] - reach, mine[1] - reach, mine[2] - reach};
            const T hi[3] = {mine[3] + reach, mine[4] + reach, mine[5] + reach};
            f.near_x.clear();
            f.near_y.clear();
            f.near_z.clear();
            for_buckets_in(lo, hi, [&](int32_t q) {
                if (!(box_gap(mine, box + 12 * q + 6) < bound))
                    return;  // all of q's representatives are too far
                gather_near(mine, b.rx.data(), b.ry.data(), b.rz.data(), b.rep_start[q], b.rep_start[q + 1],
                            bound, f.near_x, f.near_y, f.near_z, simd);
            });
            while (f.near_x.size() % lanes) {
                f.near_x.push_back(far);
                f.near_y.push_back(far);
                f.near_z.push_back(far);
            }
            key[t] = lower_by_all(dist, x, y, z, start[t], start[t + 1], f.near_x.data(), f.near_y.data(),
                                  f.near_z.data(), static_cast<int32_t>(f.near_x.size()), simd);
        }
        // Lowers every bucket's distances by the added point p, whose distance k was the
        // largest of all: no distance exceeds k, so only buckets within sqrt(k) of p can change.
        auto lower_around = [&](int32_t home, const T p[6], T k) {
            const T reach = std::sqrt(k) + pad;
            const T lo[3] = {p[0] - reach, p[1] - reach, p[2] - reach};
            const T hi[3] = {p[0] + reach, p[1] + reach, p[2] + reach};
            for_buckets_in(lo, hi, [&](int32_t t) {
                if (t == home || box_gap(box + 12 * t, p) < key[t])
                    set_key(t, lower(dist, x, y, z, start[t], start[t + 1], p[0], p[1], p[2], simd));
            });
        };
        int64_t added = 0;
        while (added < m) {
            const int32_t t = first_largest(key, buckets, simd);
            const T k = key[t];
            if (!(k >= floor) || !(k >= T(0)))
                break;  // below the floor a point left out may be farther
            const int32_t p = first_equal(dist, start[t], start[t + 1], k, simd);
            out[added++] = b.index_of[p];
            dist[p] = T(-1);
            const T at[6] = {x[p], y[p], z[p], x[p], y[p], z[p]};
            lower_around(t, at, k);
        }
        if (added == m)
            return;
        if (floor == T(0))
            throw std::logic_error("cell_ifps: no point left to add");
    }
}

// Cell-IFPS of one cloud into out[0..k): the representatives by slot, then the added points.
// `fill` is the share of k that cells should provide.
template <class T>
CellIfpsInfo cell_ifps_into(const Cloud<T>& c, int64_t k, double fill, Representative how,
                            const double shift[3], int64_t* out) {
    Workspace<T>& w = thread_workspace<T>();
    const Points<T> p = checked_points(c, "cell_ifps", w.points);
    CellIfpsInfo info;
    const int64_t target = std::clamp<int64_t>(static_cast<int64_t>(std::floor(fill * double(k))), 1, k);
    const int64_t accept = std::max<int64_t>(1, target - std::max<int64_t>(1, k / 8));
    bool summed = false;
    const Grid<T> g = assign_at_chosen_size(p, w, k, target, accept, shift, info, summed);
    representatives(p, g, w.slots, how, w.representatives, summed, w.rep);
    info.cells = w.slots.count();
    if (info.cells > k)
        throw std::logic_error("cell_ifps: the chosen grid has more than k cells");
    for (int64_t s = 0; s < info.cells; ++s)
        out[s] = w.rep[s];
    info.added = k - info.cells;
    if (info.added > 0)
        add_farthest(p, g, w.slots, w.rep, info.added, w.farthest, out + info.cells);
    return info;
}

}  // namespace occbench

// Exact farthest point steps continuing a cell sample: the correction of Cell-IFPS.
//
// Each added point is the one farthest from everything chosen so far (the representatives and
// the points added before it), as IFPS continued from the cell sample would choose. A point's
// distance to its own cell's representative bounds its distance to the chosen set from above,
// so only points whose bound reaches a floor can be chosen while the largest distance stays
// above it ("candidates"; the floor is set from a histogram of the bounds and lowered when
// the steps fall below it, keeping the steps taken: they were exact). The candidates'
// distances are made exact once, against the representatives near enough to beat their
// bounds; each added point then lowers the candidates within its own distance, the largest of
// all, so that only nearby buckets change.
// Because Cell-IFPS's count never overshoots k, no point is ever removed.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <stdexcept>
#include <vector>

#include "cells.hpp"
#include "kernels.hpp"
#include "simd.hpp"

namespace occbench {

// The farthest point steps work on buckets of f x f x f cells (f a power of two chosen so
// that a bucket holds a few dozen candidates, for loops long enough to vectorise). They hold
// the points the steps may still choose ("candidates": those whose distance to their own
// cell's representative is at least a floor, since every other point is nearer the chosen
// set than that) and the representatives, each grouped by bucket.
// Each bucket's candidates are padded to a multiple of this (the vector width of float AVX2).
constexpr int32_t kPad = 8;

template <class T>
struct Buckets {
    int32_t factor = 1;               // cells per bucket edge, a power of two
    int factor_bits = 0;              // its log2: cell coordinates (>= 0) >> factor_bits give the bucket's
                                      // (a division costs tens of cycles, on every step's search)
    Grid<T> grid{};                   // the buckets as a grid
    CellIndex index;                  // bucket coordinates -> bucket
    std::vector<int32_t> of_slot;     // per slot: its bucket
    std::vector<int32_t> bx, by, bz;  // per bucket: its coordinates
    std::vector<int32_t> cell_start;  // per bucket: first of its slots in `cells`
    std::vector<int32_t> cells;       // the slots, by bucket
    std::vector<int32_t> start;       // per bucket: first candidate; start[buckets] = the candidates
    std::vector<int32_t> filled;      // per bucket: the end of its real candidates (then padding, to
                                      // the next start)
    Scratch<int32_t> index_of;        // per candidate: its input index
    Scratch<T> x, y, z;               // per candidate: relative coordinates
    Scratch<T> dist;                  // per candidate: squared distance to the chosen set, an upper
                                      // bound until its bucket is exact; -1 marks a chosen point
    std::vector<int32_t> rep_start;   // per bucket: first representative; rep_start[buckets] = cells
    std::vector<T> rx, ry, rz;        // per representative, by bucket: relative coordinates (then 8
                                      // unused: gather_near and bounding_box read whole vectors)
    std::vector<T> box;               // per bucket: its candidates' bounding box, then its
                                      // representatives' (12 values: lo xyz, hi xyz, twice)
    std::vector<int32_t> cursor;      // scratch of the grouping
    int32_t count() const { return static_cast<int32_t>(bx.size()); }
};

// Scratch of the farthest point steps, reused across calls.
template <class T>
struct FarthestScratch {
    std::vector<T> rx, ry, rz;  // per slot: its representative's coordinates
    Buckets<T> buckets;
    std::vector<T> key;                     // per bucket: the largest dist of its candidates (-1: none)
    std::vector<T> near_x, near_y, near_z;  // the representatives near one bucket
    std::vector<uint8_t> taken;             // per point: added by an earlier try (zero between calls)
    Scratch<int32_t> pick;                  // the candidates' input indices, in input order
    std::vector<int32_t> cell_count;        // per slot: its candidates, then a cursor
};

// The candidates' floor for m farthest point steps. Steps stop where the largest distance
// falls below the floor (and go on from a lower one). Each step lowers its neighbours, so the
// m-th step's distance lies well below the m-th largest distance; the points above it grow
// with the points per cell, about as m * sqrt(n / cells), taken here kFloorMargin times over
// and doubled at each further try. A histogram of the own distances (of every fourth point of
// a large cloud), in units of the squared cell diagonal, places it.
//
// The margin trades candidates against tries: on 80 car scans and box surfaces of 2048 to
// 100000 points sampled to 1024, the points the steps needed were 0.8 to 2.1 (median 1.04)
// times the estimate. A further try keeps the steps already taken but reads every point again,
// which at 100000 points costs more than the candidates a low margin saves; 1.5 (a second try
// for 2 of the 80) was faster than 2 and than 1.25 on those clouds, small and large.
constexpr double kFloorMargin = 1.5;

// The histogram behind the floors: how many non-representative points have an own distance
// in each bin.
struct FloorHistogram {
    static constexpr int kBins = 128;
    int64_t count[kBins] = {};
    double per_bin = 0;  // bins per unit of squared distance
    int64_t points = 0;  // non-representative points in all
};

// The histogram of own distances (`own`, by input index; -1 for a representative) of n points,
// in cells of edge `size`.
template <class T>
FloorHistogram own_distance_histogram(const T* own, int64_t n, int64_t cells, T size) {
    FloorHistogram h;
    h.points = n - cells;
    // A large cloud is read in blocks of 64 points, one block in four.
    const int64_t block = 64, every = n >= 8192 ? 4 : 1;
    // In double: the square of a tiny cell (a float cloud 1e-30 wide) underflows in T, and
    // 0 * inf is NaN, which no int cast may see (it gave a negative bin: a write before the
    // histogram, found by the fuzz test).
    h.per_bin = double(FloorHistogram::kBins) / (3.0 * double(size) * double(size));
    for (int64_t from = 0; from < n; from += block * every)
        for (int64_t j = from; j < std::min(n, from + block); ++j) {
            const double v = double(own[j]) * h.per_bin;
            const int b = !(v > 0)                            ? 0
                          : v < double(FloorHistogram::kBins) ? static_cast<int>(v)
                                                              : FloorHistogram::kBins - 1;
            h.count[b] += (own[j] >= T(0)) * every;
        }
    return h;
}

// The floor above which about `wanted` points lie (0: all of them).
template <class T>
T candidate_floor(const FloorHistogram& h, double wanted) {
    if (wanted >= 0.5 * double(h.points))
        return T(0);
    int64_t above = 0;
    for (int b = FloorHistogram::kBins - 1; b > 0; --b) {
        above += h.count[b];
        if (double(above) >= wanted)
            return static_cast<T>(double(b) / h.per_bin);
    }
    return T(0);
}

// The candidates a first try expects for m steps on n points in `cells` cells (see
// kFloorMargin), and whether its floor can leave points out (else every point is a candidate).
inline double first_wanted(int64_t m, int64_t n, int64_t cells) {
    return kFloorMargin * double(m) * std::sqrt(double(n) / double(std::max<int64_t>(cells, 1)));
}
inline bool floor_can_leave_out(double wanted, int64_t n, int64_t cells) {
    return wanted < 0.5 * double(n - cells);
}

// Lays out the buckets for m farthest point steps on the n points of `slots`' cells: their
// grid, each slot's bucket, and the slots by bucket (b.cells, in slot order within a bucket).
// Later tries keep it.
template <class T>
void plan_buckets(const Grid<T>& g, const Slots& slots, int64_t n, int64_t m, Buckets<T>& b) {
    const int64_t cells = slots.count();
    const double wanted = first_wanted(m, n, cells);
    const double expected = floor_can_leave_out(wanted, n, cells) ? wanted : double(n - cells);
    // A bucket should hold a few dozen candidates.
    const double per_cell = expected / double(std::max<int64_t>(cells, 1));
    b.factor = 1;
    b.factor_bits = 0;
    while (b.factor < 8 && per_cell * b.factor * b.factor < 24.0) {
        b.factor *= 2;
        ++b.factor_bits;
    }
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
    const int bits = b.factor_bits;
    for (int64_t s = 0; s < cells; ++s) {
        const int32_t ix = slots.cx[s] >> bits, iy = slots.cy[s] >> bits, iz = slots.cz[s] >> bits;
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
    b.cell_start.assign(buckets + 1, 0);
    for (int64_t s = 0; s < cells; ++s)
        ++b.cell_start[b.of_slot[s] + 1];
    for (int32_t t = 0; t < buckets; ++t)
        b.cell_start[t + 1] += b.cell_start[t];
    b.cursor.assign(b.cell_start.begin(), b.cell_start.end() - 1);
    b.cells.resize(cells);
    for (int64_t s = 0; s < cells; ++s)
        b.cells[b.cursor[b.of_slot[s]]++] = static_cast<int32_t>(s);
}

// Fills the planned buckets: the chosen points (representatives, then `kept`: points an
// earlier try added) and the other points whose own distance (`own`, by input index) is at or
// above `floor`, grouped by bucket and, within a bucket, by cell (b.cells' order), each cell's
// in input order.
template <class T>
void fill_buckets(const Points<T>& r, const Slots& slots, const Scratch<T>& own, const int64_t* kept,
                  int64_t kept_count, FarthestScratch<T>& f, T floor, bool simd, Buckets<T>& b) {
    const int64_t n = r.n, cells = slots.count();
    const int32_t buckets = b.count();
    // The chosen points by bucket: its representatives, then its kept points (a kept point's
    // bucket is its cell's).
    const int32_t* slot_of = slots.of.data();
    const int32_t* bucket_of = b.of_slot.data();
    b.rep_start.assign(buckets + 1, 0);
    for (int32_t t = 0; t < buckets; ++t)
        b.rep_start[t + 1] = b.cell_start[t + 1] - b.cell_start[t];
    for (int64_t j = 0; j < kept_count; ++j)
        ++b.rep_start[bucket_of[slot_of[kept[j]]] + 1];
    for (int32_t t = 0; t < buckets; ++t)
        b.rep_start[t + 1] += b.rep_start[t];
    // 8 more: gather_near and bounding_box read a bucket's last vector whole
    b.rx.resize(cells + kept_count + 8);
    b.ry.resize(cells + kept_count + 8);
    b.rz.resize(cells + kept_count + 8);
    b.cursor.resize(buckets);
    for (int32_t t = 0; t < buckets; ++t) {
        int32_t at = b.rep_start[t];
        for (int32_t c = b.cell_start[t]; c < b.cell_start[t + 1]; ++c, ++at) {
            const int32_t s = b.cells[c];
            b.rx[at] = f.rx[s];
            b.ry[at] = f.ry[s];
            b.rz[at] = f.rz[s];
        }
        b.cursor[t] = at;
    }
    for (int64_t j = 0; j < kept_count; ++j) {
        const int64_t i = kept[j];
        const int32_t at = b.cursor[bucket_of[slot_of[i]]]++;
        b.rx[at] = r.x(i);
        b.ry[at] = r.y(i);
        b.rz[at] = r.z(i);
    }
    // The candidates: their indices in input order, less the kept points (chosen, no longer
    // candidates), then counted and placed by bucket. Each bucket's range is padded to whole
    // vectors (kPad) with entries that can never be chosen (distance -1, as a chosen point, far
    // away): the kernels then need no masked tail, which costs tens of cycles on some CPUs, or
    // scalar one.
    f.pick.resize(n + 8);
    int32_t* pick = f.pick.data();
    int32_t found = indices_at_least(own.data(), static_cast<int32_t>(n), floor, pick, simd);
    if (kept_count > 0) {
        f.taken.resize(n, 0);
        for (int64_t j = 0; j < kept_count; ++j)
            f.taken[kept[j]] = 1;
        int32_t left = 0;
        for (int32_t c = 0; c < found; ++c) {
            pick[left] = pick[c];
            left += !f.taken[pick[c]];
        }
        found = left;
        for (int64_t j = 0; j < kept_count; ++j)
            f.taken[kept[j]] = 0;
    }
    // Placed by cell, the cells in b.cells' order (so by bucket), each cell's points in input
    // order: the places a counting sort of every point by cell gave them before, so that ties
    // between equal distances (first_largest, first_equal) break as they did.
    f.cell_count.assign(cells, 0);
    int32_t* per_cell = f.cell_count.data();
    for (int32_t c = 0; c < found; ++c)
        ++per_cell[slot_of[pick[c]]];
    b.start.resize(buckets + 1);
    b.filled.resize(buckets);
    int32_t at = 0;
    for (int32_t t = 0; t < buckets; ++t) {
        b.start[t] = at;
        for (int32_t c = b.cell_start[t]; c < b.cell_start[t + 1]; ++c) {
            const int32_t s = b.cells[c];
            const int32_t here = per_cell[s];
            per_cell[s] = at;  // the cell's cursor from here on
            at += here;
        }
        b.filled[t] = at;
        at = (at + kPad - 1) / kPad * kPad;
    }
    b.start[buckets] = at;
    b.index_of.resize(at);
    b.x.resize(at);
    b.y.resize(at);
    b.z.resize(at);
    b.dist.resize(at);
    const T* __restrict u = own.data();
    for (int32_t c = 0; c < found; ++c) {
        const int32_t i = pick[c];
        const int32_t place = per_cell[slot_of[i]]++;
        b.index_of[place] = i;
        b.x[place] = r.x(i);
        b.y[place] = r.y(i);
        b.z[place] = r.z(i);
        b.dist[place] = u[i];
    }
    const T far = std::numeric_limits<T>::max();
    for (int32_t t = 0; t < buckets; ++t)
        for (int32_t c = b.filled[t]; c < b.start[t + 1]; ++c) {
            b.index_of[c] = -1;
            b.x[c] = b.y[c] = b.z[c] = far;
            b.dist[c] = T(-1);
        }
    // Bounding boxes, of the real candidates: a point's distance to a box never exceeds its
    // distance, as computed, to any point in the box (rounding is monotonic), so boxes prune
    // without error. (The candidates' last vector reads into the padding, the representatives'
    // into the 8 values past them.)
    b.box.resize(12 * size_t(buckets));
    for (int32_t k = 0; k < buckets; ++k) {
        bounding_box(b.x.data(), b.y.data(), b.z.data(), b.start[k], b.filled[k], &b.box[12 * k], simd);
        bounding_box(b.rx.data(), b.ry.data(), b.rz.data(), b.rep_start[k], b.rep_start[k + 1],
                     &b.box[12 * k + 6], simd);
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

// Calls visit(t) for every bucket t that meets the box [lo, hi] (relative coordinates).
template <class T, class Visit>
void for_buckets_in(const Buckets<T>& b, const Grid<T>& g, const T lo[3], const T hi[3], Visit&& visit) {
    int32_t from[3], to[3];
    for (int a = 0; a < 3; ++a) {
        from[a] = g.coord(lo[a] > T(0) ? lo[a] : T(0), a) >> b.factor_bits;
        to[a] = g.coord(hi[a] > T(0) ? hi[a] : T(0), a) >> b.factor_bits;
    }
    for (int32_t iz = from[2]; iz <= to[2]; ++iz)
        for (int32_t iy = from[1]; iy <= to[1]; ++iy)
            for (int32_t ix = from[0]; ix <= to[0]; ++ix) {
                const int32_t t = b.index.find(b.grid, ix, iy, iz);
                if (t >= 0)
                    visit(t);
            }
}

// Makes every candidate's distance exact and sets each bucket's key (its largest distance,
// -1 for none): the representatives near enough to beat a bucket's bounds are gathered, and
// each candidate is lowered by all of them at once. `pad` widens searches against rounding.
template <class T>
void exact_distances(Buckets<T>& b, const Grid<T>& g, FarthestScratch<T>& f, T pad, bool simd) {
    const int32_t buckets = b.count();
    const int32_t* start = b.start.data();
    const T* box = b.box.data();
    T* dist = b.dist.data();
    // padded to whole vectors with keys no bucket has, for first_largest
    f.key.assign((buckets + kPad - 1) / kPad * kPad, -std::numeric_limits<T>::infinity());
    // room for every representative, and the vector stores' 8 past the last
    const size_t room = b.rx.size() + 8;
    f.near_x.resize(room);
    f.near_y.resize(room);
    f.near_z.resize(room);
    for (int32_t t = 0; t < buckets; ++t) {
        if (start[t] == start[t + 1]) {
            f.key[t] = T(-1);
            continue;
        }
        const T* mine = box + 12 * t;  // its candidates' box
        T bound = T(-1);
        for (int32_t j = start[t]; j < start[t + 1]; ++j)
            bound = dist[j] > bound ? dist[j] : bound;
        const T reach = std::sqrt(bound) + pad;
        const T lo[3] = {mine[0] - reach, mine[1] - reach, mine[2] - reach};
        const T hi[3] = {mine[3] + reach, mine[4] + reach, mine[5] + reach};
        int32_t near = 0;
        for_buckets_in(b, g, lo, hi, [&](int32_t q) {
            if (!(box_gap(mine, box + 12 * q + 6) < bound))
                return;  // all of q's representatives are too far
            near =
                gather_near(mine, b.rx.data(), b.ry.data(), b.rz.data(), b.rep_start[q], b.rep_start[q + 1],
                            bound, near, f.near_x.data(), f.near_y.data(), f.near_z.data(), simd);
        });
        f.key[t] = lower_by_all(dist, b.x.data(), b.y.data(), b.z.data(), start[t], start[t + 1],
                                f.near_x.data(), f.near_y.data(), f.near_z.data(), near, simd);
    }
}

// Adds up to m candidates by farthest point steps, writing their input indices to out, while
// the largest distance stays at or above `floor` (below it a point left out may be farther).
// Returns how many it added.
template <class T>
int64_t farthest_steps(Buckets<T>& b, const Grid<T>& g, FarthestScratch<T>& f, T pad, T floor, int64_t m,
                       int64_t* out, bool simd) {
    const int32_t keys = static_cast<int32_t>(f.key.size());  // the buckets', then padding
    const int32_t* start = b.start.data();
    const T *x = b.x.data(), *y = b.y.data(), *z = b.z.data();
    const T* box = b.box.data();
    T* dist = b.dist.data();
    T* key = f.key.data();
    int64_t added = 0;
    while (added < m) {
        const int32_t home = first_largest(key, keys, simd);
        const T k = key[home];
        if (!(k >= floor) || !(k >= T(0)))
            break;
        const int32_t p = first_equal(dist, start[home], start[home + 1], k, simd);
        out[added++] = b.index_of[p];
        dist[p] = T(-1);
        // No distance exceeds k, so only buckets within sqrt(k) of p can change.
        const T at[6] = {x[p], y[p], z[p], x[p], y[p], z[p]};
        const T reach = std::sqrt(k) + pad;
        const T lo[3] = {at[0] - reach, at[1] - reach, at[2] - reach};
        const T hi[3] = {at[0] + reach, at[1] + reach, at[2] + reach};
        for_buckets_in(b, g, lo, hi, [&](int32_t t) {
            if (t == home || box_gap(box + 12 * t, at) < key[t])
                key[t] = lower(dist, x, y, z, start[t], start[t + 1], at[0], at[1], at[2], simd);
        });
    }
    return added;
}

// Adds `m` points to the cell sample by exact farthest point steps, writing their input
// indices to out[0..m). f.buckets holds the plan_buckets layout, `rep` each slot's
// representative (an input index) and `own` each point's squared distance to its
// representative (by input index, -1 for the representatives). Returns the tries it took
// (candidate floors).
template <class T>
int add_farthest(const Points<T>& r, const Grid<T>& g, const Slots& slots, const std::vector<int32_t>& rep,
                 const Scratch<T>& own, int64_t m, FarthestScratch<T>& f, int64_t* out) {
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
    // A floor set too high shows as the largest distance falling below it: then it falls to
    // where twice as many points lie above it, and after four tries to nothing. The steps a
    // try took were exact (every point left out was nearer than the floor), so the next try
    // keeps them and adds the rest.
    double wanted = first_wanted(m, r.n, cells);
    // The histogram costs a pass over the points: it is made only where a floor can leave
    // points out (a small cloud's steps usually take every point as a candidate).
    FloorHistogram histogram;
    histogram.points = r.n - cells;
    bool counted = false;
    int64_t added = 0;
    T floor = std::numeric_limits<T>::infinity();
    for (int attempt = 1;; ++attempt, wanted *= 2) {
        if (!counted && attempt < 5 && floor_can_leave_out(wanted, r.n, cells)) {
            histogram = own_distance_histogram(own.data(), r.n, cells, g.size);
            counted = true;
        }
        // each try's floor lies below the last (the histogram's bins are coarse)
        floor = attempt < 5 ? std::min(candidate_floor<T>(histogram, wanted), floor / T(2)) : T(0);
        fill_buckets(r, slots, own, out, added, f, floor, simd, f.buckets);
        exact_distances(f.buckets, g, f, pad, simd);
        added += farthest_steps(f.buckets, g, f, pad, floor, m - added, out + added, simd);
        if (added == m)
            return attempt;
        if (floor == T(0))
            throw std::logic_error("cell_ifps: no point left to add");
    }
}

}  // namespace occbench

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
    std::vector<uint8_t> taken;             // per point: added by an earlier try (zero between calls)
};

// Squared distance of point i to its own cell's representative.
template <class T>
T own_distance(const Points<T>& r, const Slots& slots, const FarthestScratch<T>& f, int64_t i) {
    const int32_t s = slots.of[i];
    const T dx = r.x(i) - f.rx[s], dy = r.y(i) - f.ry[s], dz = r.z(i) - f.rz[s];
    return (dx * dx + dy * dy) + dz * dz;
}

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

template <class T>
FloorHistogram own_distance_histogram(const Points<T>& r, const Slots& slots, const std::vector<int32_t>& rep,
                                      const FarthestScratch<T>& f, T size) {
    FloorHistogram h;
    const int64_t n = r.n;
    h.points = n - slots.count();
    // A large cloud is read in blocks of 64 points, one block in four, so that three quarters
    // of the memory stays untouched.
    const int64_t block = 64, every = n >= 8192 ? 4 : 1;
    // In double: the square of a tiny cell (a float cloud 1e-30 wide) underflows in T, and
    // 0 * inf is NaN, which no int cast may see (it gave a negative bin: a write before the
    // histogram, found by the fuzz test).
    h.per_bin = double(FloorHistogram::kBins) / (3.0 * double(size) * double(size));
    for (int64_t from = 0; from < n; from += block * every)
        for (int64_t i = from; i < std::min(n, from + block); ++i) {
            const double v = double(own_distance(r, slots, f, i)) * h.per_bin;
            const int b = !(v > 0)                            ? 0
                          : v < double(FloorHistogram::kBins) ? static_cast<int>(v)
                                                              : FloorHistogram::kBins - 1;
            h.count[b] += (rep[slots.of[i]] != i) * every;
        }
    return h;
}

// The floor above which about `wanted` points lie (0: all of them), and in `expected` how
// many do.
template <class T>
T candidate_floor(const FloorHistogram& h, double wanted, double& expected) {
    expected = double(h.points);
    if (wanted >= 0.5 * double(h.points))
        return T(0);
    int64_t above = 0;
    for (int b = FloorHistogram::kBins - 1; b > 0; --b) {
        above += h.count[b];
        if (double(above) >= wanted) {
            expected = double(above);
            return static_cast<T>(double(b) / h.per_bin);
        }
    }
    return T(0);
}

// Fills the buckets: the chosen points (representatives, then `kept`: points an earlier try
// added) and the other points at or above `floor`, each in input order within its bucket.
template <class T>
void fill_buckets(const Points<T>& r, const Grid<T>& g, const Slots& slots, const std::vector<int32_t>& rep,
                  const int64_t* kept, int64_t kept_count, FarthestScratch<T>& f, T floor, double expected,
                  Buckets<T>& b) {
    const int64_t n = r.n, cells = slots.count();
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
    // The chosen points by bucket (a kept point's bucket is its cell's).
    const int32_t* slot_of = slots.of.data();
    b.rep_start.assign(buckets + 1, 0);
    for (int64_t s = 0; s < cells; ++s)
        ++b.rep_start[b.of_slot[s] + 1];
    for (int64_t j = 0; j < kept_count; ++j)
        ++b.rep_start[b.of_slot[slot_of[kept[j]]] + 1];
    for (int32_t k = 0; k < buckets; ++k)
        b.rep_start[k + 1] += b.rep_start[k];
    b.cursor.assign(b.rep_start.begin(), b.rep_start.end() - 1);
    b.rx.resize(cells + kept_count);
    b.ry.resize(cells + kept_count);
    b.rz.resize(cells + kept_count);
    for (int64_t s = 0; s < cells; ++s) {
        const int32_t p = b.cursor[b.of_slot[s]]++;
        b.rx[p] = f.rx[s];
        b.ry[p] = f.ry[s];
        b.rz[p] = f.rz[s];
    }
    for (int64_t j = 0; j < kept_count; ++j) {
        const int64_t i = kept[j];
        const int32_t p = b.cursor[b.of_slot[slot_of[i]]]++;
        b.rx[p] = r.x(i);
        b.ry[p] = r.y(i);
        b.rz[p] = r.z(i);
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
    if (kept_count > 0) {  // a later try: the kept points are chosen, no longer candidates
        f.taken.resize(n, 0);
        for (int64_t j = 0; j < kept_count; ++j)
            f.taken[kept[j]] = 1;
        int64_t left = 0;
        for (int64_t c = 0; c < candidates; ++c) {
            picked[left] = picked[c];
            picked_bucket[left] = picked_bucket[c];
            picked_dist[left] = picked_dist[c];
            left += !f.taken[picked[c]];
        }
        candidates = left;
        for (int64_t j = 0; j < kept_count; ++j)
            f.taken[kept[j]] = 0;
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

// Calls visit(t) for every bucket t that meets the box [lo, hi] (relative coordinates).
template <class T, class Visit>
void for_buckets_in(const Buckets<T>& b, const Grid<T>& g, const T lo[3], const T hi[3], Visit&& visit) {
    int32_t from[3], to[3];
    for (int a = 0; a < 3; ++a) {
        from[a] = g.coord(lo[a] > T(0) ? lo[a] : T(0), a) / b.factor;
        to[a] = g.coord(hi[a] > T(0) ? hi[a] : T(0), a) / b.factor;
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
    f.key.resize(buckets);
    constexpr int32_t lanes = 32 / sizeof(T);
    const T far = std::numeric_limits<T>::max();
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
        f.near_x.clear();
        f.near_y.clear();
        f.near_z.clear();
        for_buckets_in(b, g, lo, hi, [&](int32_t q) {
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
        f.key[t] =
            lower_by_all(dist, b.x.data(), b.y.data(), b.z.data(), start[t], start[t + 1], f.near_x.data(),
                         f.near_y.data(), f.near_z.data(), static_cast<int32_t>(f.near_x.size()), simd);
    }
}

// Adds up to m candidates by farthest point steps, writing their input indices to out, while
// the largest distance stays at or above `floor` (below it a point left out may be farther).
// Returns how many it added.
template <class T>
int64_t farthest_steps(Buckets<T>& b, const Grid<T>& g, FarthestScratch<T>& f, T pad, T floor, int64_t m,
                       int64_t* out, bool simd) {
    const int32_t buckets = b.count();
    const int32_t* start = b.start.data();
    const T *x = b.x.data(), *y = b.y.data(), *z = b.z.data();
    const T* box = b.box.data();
    T* dist = b.dist.data();
    T* key = f.key.data();
    int64_t added = 0;
    while (added < m) {
        const int32_t home = first_largest(key, buckets, simd);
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
// indices to out[0..m). `rep` holds each slot's representative's input index. Returns the
// tries it took (candidate floors).
template <class T>
int add_farthest(const Points<T>& r, const Grid<T>& g, const Slots& slots, const std::vector<int32_t>& rep,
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
    // A floor set too high shows as the largest distance falling below it: then it falls to
    // where twice as many points lie above it, and after four tries to nothing. The steps a
    // try took were exact (every point left out was nearer than the floor), so the next try
    // keeps them and adds the rest.
    double wanted = kFloorMargin * double(m) * std::sqrt(double(r.n) / double(std::max(cells, 1)));
    // The histogram costs a pass over the points: it is made only where a floor can leave
    // points out (a small cloud's steps usually take every point as a candidate).
    FloorHistogram histogram;
    histogram.points = r.n - cells;
    bool counted = false;
    int64_t added = 0;
    T floor = std::numeric_limits<T>::infinity();
    for (int attempt = 1;; ++attempt, wanted *= 2) {
        if (!counted && attempt < 5 && wanted < 0.5 * double(histogram.points)) {
            histogram = own_distance_histogram(r, slots, rep, f, g.size);
            counted = true;
        }
        double expected = 0;
        // each try's floor lies below the last (the histogram's bins are coarse)
        floor = attempt < 5 ? std::min(candidate_floor<T>(histogram, wanted, expected), floor / T(2)) : T(0);
        fill_buckets(r, g, slots, rep, out, added, f, floor, expected, f.buckets);
        exact_distances(f.buckets, g, f, pad, simd);
        added += farthest_steps(f.buckets, g, f, pad, floor, m - added, out + added, simd);
        if (added == m)
            return attempt;
        if (floor == T(0))
            throw std::logic_error("cell_ifps: no point left to add");
    }
}

}  // namespace occbench

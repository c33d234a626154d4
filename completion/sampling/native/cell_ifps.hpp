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
// count above fill * k grows the cells by a widening step and groups again: on ring scans the
// subsample can count a third too few).
//
// Representatives. Once the cells are chosen, passes in input order find each cell's
// representative and every point's distance to it (cells.hpp: representatives), writing
// nothing of the cloud's size but those distances; the farthest steps' buckets then take only
// the points far enough from their representative to be chosen.
//
// Correction. The k - count missing points are added by exact farthest point steps
// (farthest_steps.hpp). Because the count never overshoots k, no point is ever removed.
#pragma once

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <stdexcept>
#include <string>
#include <vector>

#include "cells.hpp"
#include "cloud.hpp"
#include "farthest_steps.hpp"

namespace occbench {

// The phases of one Cell-IFPS call, in order, whose wall times CellIfpsInfo keeps: reading the
// cloud into relative coordinates, the cell size search, numbering the cells at the chosen
// size (with the sizes a large cloud's subsample search grows to), the representatives (and
// each point's distance to its own), the farthest point steps.
constexpr int kPhases = 5;

struct CellIfpsInfo {
    double cell_size = 0;  // the chosen cell size, in the cloud's units
    int64_t cells = 0;     // points taken by cell sampling
    int64_t added = 0;     // points added by farthest point steps
    int passes = 0;        // passes over points that counted or grouped cells
    int tries = 0;         // candidate floors the farthest point steps needed (0: none added)
    // Nanoseconds spent in each phase (kPhases): a few clock reads a call, so that where the
    // time goes can be measured on the build users run
    double phase_ns[kPhases] = {};
};

using PhaseClock = std::chrono::steady_clock;

inline double nanoseconds(PhaseClock::time_point from, PhaseClock::time_point to) {
    return std::chrono::duration<double, std::nano>(to - from).count();
}

constexpr int kMaxSearchPasses = 6;
constexpr int kMaxGrowths = 6;           // full-cloud passes that grow a subsample's size before one cell
constexpr int64_t kSearchPoints = 8192;  // clouds above twice this are searched on a subsample

// Everything one thread's sampling reuses from call to call, so that it allocates nothing.
template <class T>
struct Workspace {
    Coordinates<T> points;  // the cloud, relative to its minimum
    Coordinates<T> search;  // the subsample the cell size search counts on
    CellIndex index;
    Slots slots;
    RepresentativeScratch<T> reps;
    std::vector<int32_t> rep;  // per slot: its representative's input index
    Scratch<T> own;            // by input index: squared distance to the cell's representative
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
    assign_slots(p, g, w.index, w.slots);
    representatives<T>(p, g, w.slots, how, w.reps, w.rep, nullptr);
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
// The passes only count: a counting pass is branch-free and a few times cheaper than one that
// also numbers the cells, which a new cloud's unpredictable new-cell tests make slow (with the
// numbering done on every pass, as before, the two stages took 1.10x the time).
template <class T>
double search_size(const Points<T>& r, int64_t k, int64_t target, int64_t accept, const double shift[3],
                   Workspace<T>& w, CellIfpsInfo& info, double& dim) {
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
        const double count = count_cells(r, g, 2 * k, w.index);
        ++info.passes;
        if (count <= double(target)) {
            if (count > best_count) {
                best_count = count;
                best_size = size;
            }
            too_large = std::min(too_large, size);
            if (count >= double(accept))
                return size;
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
// least accept where the search found one). Returns that grid.
template <class T>
Grid<T> assign_at_chosen_size(const Points<T>& r, Workspace<T>& w, int64_t k, int64_t target, int64_t accept,
                              const double shift[3], CellIfpsInfo& info) {
    const double single = single_cell_size(r.bounds);
    const bool sub = r.n > 2 * kSearchPoints;
    const Points<T> searched = sub ? subsample(r, r.n / kSearchPoints, w.search) : r;
    // A subsample misses a few sparse cells, so its count aims a little lower.
    const int64_t top = sub ? std::max<int64_t>(accept, target - std::max<int64_t>(1, k / 32)) : target;
    double dim = 2.0;
    const auto start = PhaseClock::now();
    double size = search_size(searched, k, top, accept, shift, w, info, dim);
    const auto searched_at = PhaseClock::now();
    info.phase_ns[1] = nanoseconds(start, searched_at);
    const double no_shift[3] = {0, 0, 0};
    for (int attempt = 0;; ++attempt) {
        // The single cell holds everything only on an unshifted grid.
        const Grid<T> g =
            make_grid<T>(r.bounds, size, size >= single ? no_shift : shift, dense_cap_for(r.n), "cell_ifps");
        assign_slots(r, g, w.index, w.slots);
        ++info.passes;
        const int64_t cells = w.slots.count();
        if (cells <= target) {
            info.cell_size = size;
            info.phase_ns[2] = nanoseconds(searched_at, PhaseClock::now());
            return g;
        }
        // Only a subsample's search gets here: grow the cells by the power law, at least by
        // a step that widens with each attempt (a ring-structured scan's count jitters with
        // the size by more than the power law's step: 800, 830, 783 cells at sizes 5% and 8%
        // apart, where the subsample counted 691), then give up on cells altogether (one
        // cell always fits, but leaves k - 1 farthest point steps, 15 times slower).
        const double step = 1.02 + 0.04 * attempt;
        const double grown =
            size * std::max(step, std::pow(double(cells) / (0.5 * double(accept + target)), 1.0 / dim));
        size = attempt < kMaxGrowths && grown < single ? grown : single;
    }
}

// Cell-IFPS of one cloud into out[0..k): the representatives by slot, then the added points.
// `fill` is the share of k that cells should provide.
template <class T>
CellIfpsInfo cell_ifps_into(const Cloud<T>& c, int64_t k, double fill, Representative how,
                            const double shift[3], int64_t* out) {
    Workspace<T>& w = thread_workspace<T>();
    const auto start = PhaseClock::now();
    const Points<T> p = checked_points(c, "cell_ifps", w.points);
    CellIfpsInfo info;
    info.phase_ns[0] = nanoseconds(start, PhaseClock::now());
    const int64_t target = std::clamp<int64_t>(static_cast<int64_t>(std::floor(fill * double(k))), 1, k);
    const int64_t accept = std::max<int64_t>(1, target - std::max<int64_t>(1, k / 8));
    const Grid<T> g = assign_at_chosen_size(p, w, k, target, accept, shift, info);
    info.cells = w.slots.count();
    if (info.cells > k)
        throw std::logic_error("cell_ifps: the chosen grid has more than k cells");
    info.added = k - info.cells;
    // The own distances bound the farthest point steps; without steps they are not needed.
    const auto numbered = PhaseClock::now();
    representatives(p, g, w.slots, how, w.reps, w.rep, info.added > 0 ? &w.own : nullptr);
    for (int64_t s = 0; s < info.cells; ++s)
        out[s] = w.rep[s];
    const auto represented = PhaseClock::now();
    info.phase_ns[3] = nanoseconds(numbered, represented);
    if (info.added > 0) {
        plan_buckets(g, w.slots, p.n, info.added, w.farthest.buckets);
        info.tries = add_farthest(p, g, w.slots, w.rep, w.own, info.added, w.farthest, out + info.cells);
    }
    info.phase_ns[4] = nanoseconds(represented, PhaseClock::now());
    return info;
}

// Cell-IFPS in stages, each sampling the one before (PF-Net's n -> 1024 -> 512): ks[s] indices
// into c itself for each stage s into out[s], stage s on shifts[s]. The previous stage's points
// are gathered here, on the thread that sampled them, while they are still in its cache.
template <class T>
void cell_ifps_stages_into(const Cloud<T>& c, const std::vector<int64_t>& ks, double fill, Representative how,
                           const double (*shifts)[3], std::vector<int64_t>* out, CellIfpsInfo* infos) {
    thread_local std::vector<T> gathered;
    thread_local std::vector<int64_t> local;
    Cloud<T> from = c;
    for (size_t s = 0; s < ks.size(); ++s) {
        if (s > 0 && ks[s] > from.n)
            throw std::invalid_argument("cell_ifps: stage " + std::to_string(s) +
                                        " takes k=" + std::to_string(ks[s]) + " of the stage before's " +
                                        std::to_string(from.n) + " points");
        require_count(ks[s], from.n, "cell_ifps");
        out[s].resize(ks[s]);
        if (s == 0) {
            infos[s] = cell_ifps_into(from, ks[s], fill, how, shifts[s], out[s].data());
        } else {
            local.resize(ks[s]);
            infos[s] = cell_ifps_into(from, ks[s], fill, how, shifts[s], local.data());
            for (int64_t j = 0; j < ks[s]; ++j)
                out[s][j] = out[s - 1][local[j]];
        }
        if (s + 1 < ks.size()) {
            gathered.resize(3 * out[s].size());
            for (size_t j = 0; j < out[s].size(); ++j)
                std::memcpy(&gathered[3 * j], c.xyz + 3 * out[s][j], 3 * sizeof(T));
            from = Cloud<T>{gathered.data(), static_cast<int64_t>(out[s].size())};
        }
    }
}

}  // namespace occbench

// Cell sampling at a given size, and Cell-IFPS: cell sampling with a cell size chosen so that
// most of the sample comes from cells, completed to exactly k points by farthest point steps.
//
// Cell size. Occupied cells scale roughly as size^-D (D = 2 on a surface, 1 along the rings
// of a sparse scan, 3 in a volume). The first size is sqrt(A / target), A the bounding box's
// half surface; each further size solves that power law through the last two counts (D
// clamped to [1, 2.5] and trusted only between counts more than 10% apart, since counts jitter
// with the grid's phase), or bisects geometrically the bracket of sizes known to give too many
// and too few cells when the power law leaves it. The search stops at the first count inside
// [fill * k - k/16, fill * k] (k/8 from the third pass on), or after 6 passes keeping the
// largest count not above fill * k. Counting stops early past 2k cells and extrapolates.
//
// Correction. The k - count missing points are added by exact farthest point steps: each
// added point is the one farthest from everything chosen so far (the representatives and the
// points added before it), as IFPS continued from the cell sample would choose. A point's
// distance to its own cell's representative bounds its distance to the chosen set from above,
// so the steps run lazily over cells: a heap orders the cells by the largest distance bound of
// their points, and a cell's points get exact distances (against the representatives of the
// neighbouring cells and the added points) only when it reaches the top. Because the count
// never overshoots k, no point is ever removed.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <stdexcept>
#include <vector>

#include "cells.hpp"
#include "cloud.hpp"

namespace occbench {

struct CellIfpsInfo {
    double cell_size = 0;  // the chosen cell size, in the cloud's units
    int64_t cells = 0;     // points taken by cell sampling
    int64_t added = 0;     // points added by farthest point steps
    int passes = 0;        // counting passes of the cell size search
};

constexpr int kMaxSearchPasses = 6;

// Cell sample of `r` at a fixed cell size: input indices of the representatives, by slot.
template <class T>
std::vector<int64_t> cell_sample(const Relative<T>& r, double size, Representative how, const char* what) {
    const double no_shift[3] = {0, 0, 0};
    const Grid<T> g = make_grid<T>(r.bounds, size, no_shift, dense_cap_for(r.n), what);
    CellPass pass;
    CellLayout<T> layout;
    count_cells(r, g, r.n, thread_cell_index(), pass);
    group_by_cell(r, g, thread_cell_index(), pass, layout);
    std::vector<int32_t> rep;
    representatives(layout, g, how, rep);
    std::vector<int64_t> out(rep.size());
    for (size_t s = 0; s < rep.size(); ++s)
        out[s] = layout.order[rep[s]];
    return out;
}

// Searches the cell size whose count lands just under target. Returns the grid and
// leaves its cell assignment in `pass` (dense grids) for group_by_cell.
template <class T>
Grid<T> choose_grid(const Relative<T>& r, int64_t k, int64_t target, const double shift[3], CellPass& pass,
                    CellIfpsInfo& info) {
    const Bounds& b = r.bounds;
    const double ext = b.max_extent();
    const int64_t cap = dense_cap_for(r.n);
    CellIndex& index = thread_cell_index();
    const double no_shift[3] = {0, 0, 0};
    // Fallback: a size that surely gives a single cell (coordinates are clamped onto the
    // grid), used if no pass finds a better one.
    double best_size = ext > 0 ? std::nextafter(ext, INFINITY) : 1.0;
    const double best_size_limit = best_size;
    const double* best_shift = no_shift;
    double best_count = 1;

    if (ext > 0) {
        const double min_size = ext / static_cast<double>(kMaxCellsPerAxis - 4);
        // The half surface of the bounding box, in units of ext^2 so it cannot overflow.
        const double ex = b.extent(0) / ext, ey = b.extent(1) / ext, ez = b.extent(2) / ext;
        const double area = ex * ey + ey * ez + ex * ez;
        double size = ext * (area > 0 ? std::sqrt(area / double(target)) : 1.0 / double(target));
        size = std::max(size, min_size);
        // Counts of sparse scans jump with the cell size (rings alias with the grid), so the
        // band of accepted counts widens from k/16 to k/8 below the target after two passes.
        auto accept_from = [&](int pass) {
            return double(std::max<int64_t>(1, target - std::max<int64_t>(1, k / (pass < 2 ? 16 : 8))));
        };
        const double aim = 0.5 * (accept_from(0) + double(target));
        double too_small = 0.0, too_large = INFINITY;  // sizes known to give > and <= target cells
        double prev_size = 0, prev_count = 0, dim = 2.0;
        for (int p = 0; p < kMaxSearchPasses; ++p) {
            const Grid<T> g = make_grid<T>(b, size, shift, cap, "cell_ifps");
            const double count = count_cells(r, g, 2 * k, index, pass);
            info.passes = p + 1;
            if (count <= double(target)) {
                if (count > best_count) {
                    best_count = count;
                    best_size = size;
                    best_shift = shift;
                }
                too_large = std::min(too_large, size);
                if (count >= accept_from(p)) {
                    info.cell_size = size;
                    return g;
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
            next = std::clamp(next, min_size, best_size_limit);
            if (!std::isfinite(next) || next == size)
                break;
            prev_size = size;
            prev_count = count;
            size = next;
        }
    }
    info.cell_size = best_size;
    const Grid<T> g = make_grid<T>(b, best_size, best_shift, cap, "cell_ifps");
    count_cells(r, g, r.n, index, pass);
    return g;
}

// Restores a max-heap (std::make_heap order) whose first element's key has fallen.
template <class Entry>
void sift_down_top(std::vector<Entry>& heap) {
    const size_t n = heap.size();
    if (n < 2)
        return;
    Entry moving = heap[0];
    size_t at = 0;
    for (;;) {
        size_t child = 2 * at + 1;
        if (child >= n)
            break;
        if (child + 1 < n && heap[child] < heap[child + 1])
            ++child;
        if (!(moving < heap[child]))
            break;
        heap[at] = heap[child];
        at = child;
    }
    heap[at] = moving;
}

// Adds `m` points to the cell sample by exact farthest point steps, writing their input
// indices to out[0..m). `rep` holds each slot's representative as a layout position.
template <class T>
void add_farthest(const CellLayout<T>& L, const Grid<T>& g, const CellIndex& index,
                  const std::vector<int32_t>& rep, int64_t m, int64_t* out) {
    const int64_t n = static_cast<int64_t>(L.order.size());
    const int64_t cells = L.cells();
    // Per layout position: an upper bound of the squared distance to the chosen set, exact
    // once its cell has been evaluated; -1 marks a chosen point.
    // Thread-local scratch, bound to references once: in a shared library every direct use
    // of a thread_local costs a TLS lookup, which hot loops must not pay.
    thread_local std::vector<T> dist_tls;
    std::vector<T>& dist = dist_tls;
    dist.resize(n);
    for (int64_t s = 0; s < cells; ++s) {
        const int32_t r0 = rep[s];
        const T rx = L.x[r0], ry = L.y[r0], rz = L.z[r0];
        for (int32_t j = L.start[s]; j < L.start[s + 1]; ++j) {
            const T dx = L.x[j] - rx, dy = L.y[j] - ry, dz = L.z[j] - rz;
            dist[j] = (dx * dx + dy * dy) + dz * dz;
        }
        dist[r0] = T(-1);
    }
    std::vector<int32_t> added, added_slot;  // layout positions of the added points, and their cells
    added.reserve(m);
    added_slot.reserve(m);
    // Added points by cell, as linked lists, and every cell's grid coordinates.
    thread_local std::vector<int32_t> tls[5];
    std::vector<int32_t>&added_head = tls[0], &added_next = tls[1], &cell_x = tls[2], &cell_y = tls[3],
    &cell_z = tls[4];
    added_head.assign(cells, -1);
    added_next.resize(m);
    cell_x.resize(cells);
    cell_y.resize(cells);
    cell_z.resize(cells);
    for (int64_t s = 0; s < cells; ++s) {
        const int32_t a = L.start[s];
        cell_x[s] = g.coord(L.x[a], 0);
        cell_y[s] = g.coord(L.y[a], 1);
        cell_z[s] = g.coord(L.z[a], 2);
    }

    auto lower_by_point = [&](int64_t s, int32_t q) {
        const T px = L.x[q], py = L.y[q], pz = L.z[q];
        for (int32_t j = L.start[s]; j < L.start[s + 1]; ++j) {
            const T dx = L.x[j] - px, dy = L.y[j] - py, dz = L.z[j] - pz;
            const T d = (dx * dx + dy * dy) + dz * dz;
            dist[j] = d < dist[j] ? d : dist[j];
        }
    };
    // Lowers the distances of cell s's points by the points added[from..] near enough to
    // matter: an added point more than two cells off is farther than any point's bound.
    auto lower_by_added = [&](int64_t s, int64_t from) {
        for (int64_t a = from; a < static_cast<int64_t>(added.size()); ++a) {
            const int32_t q = added[a];
            const int64_t t = added_slot[a];
            if (std::abs(cell_x[t] - cell_x[s]) > 2 || std::abs(cell_y[t] - cell_y[s]) > 2 ||
                std::abs(cell_z[t] - cell_z[s]) > 2)
                continue;
            lower_by_point(s, q);
        }
    };
    // Lowers the distances of cell s's points by the chosen points (representatives and added
    // points) of the cells around it. Cells two away lie at least one cell edge off, so they
    // matter only for points still farther than an edge; none further can beat the own
    // representative, at most a cell diagonal away. The dense grid's border covers both rings.
    const T edge2 = g.size * g.size;
    int32_t ring1_step[26];  // dense-grid index steps to the 26 neighbours
    for (int i = 0, oz = -1; oz <= 1; ++oz)
        for (int oy = -1; oy <= 1; ++oy)
            for (int ox = -1; ox <= 1; ++ox)
                if (ox | oy | oz)
                    ring1_step[i++] = ox + g.stride_y * oy + g.stride_z * oz;
    auto lower_by_neighbours = [&](int64_t s) {
        const int32_t a = L.start[s], b = L.start[s + 1];
        auto lower_by_cell = [&](int64_t ox, int64_t oy, int64_t oz) {
            const int32_t t = index.find(g, cell_x[s] + ox, cell_y[s] + oy, cell_z[s] + oz);
            if (t < 0)
                return;
            if (ox | oy | oz)
                lower_by_point(s, rep[t]);
            for (int32_t e = added_head[t]; e >= 0; e = added_next[e])
                lower_by_point(s, added[e]);
        };
        if (index.dense) {  // ring 1 by precomputed steps through the dense grid
            const int32_t base = g.linear(cell_x[s], cell_y[s], cell_z[s]);
            for (int i = 0; i < 26; ++i) {
                const int32_t t = index.dense_find(base + ring1_step[i]);
                if (t < 0)
                    continue;
                lower_by_point(s, rep[t]);
                for (int32_t e = added_head[t]; e >= 0; e = added_next[e])
                    lower_by_point(s, added[e]);
            }
            for (int32_t e = added_head[s]; e >= 0; e = added_next[e])
                lower_by_point(s, added[e]);
        } else {
            for (int64_t oz = -1; oz <= 1; ++oz)
                for (int64_t oy = -1; oy <= 1; ++oy)
                    for (int64_t ox = -1; ox <= 1; ++ox)
                        lower_by_cell(ox, oy, oz);
        }
        bool far = false;
        for (int32_t j = a; j < b; ++j)
            far |= dist[j] > edge2;
        if (!far)
            return;
        for (int64_t oz = -2; oz <= 2; ++oz)
            for (int64_t oy = -2; oy <= 2; ++oy)
                for (int64_t ox = -2; ox <= 2; ++ox)
                    if (std::max({std::abs(ox), std::abs(oy), std::abs(oz)}) == 2)
                        lower_by_cell(ox, oy, oz);
    };
    auto farthest_in = [&](int64_t s) {
        int32_t arg = L.start[s];
        for (int32_t j = L.start[s] + 1; j < L.start[s + 1]; ++j)
            if (dist[j] > dist[arg])
                arg = j;
        return arg;
    };

    // A max-heap of cells keyed by the largest distance of their points. stamp -1: the key
    // is a bound; stamp t >= 0: exact against the representatives and the first t added.
    struct Entry {
        T key;
        int32_t slot;
        int32_t stamp;
        bool operator<(const Entry& o) const { return key < o.key || (key == o.key && slot > o.slot); }
    };
    std::vector<Entry> heap;
    heap.reserve(cells);
    for (int64_t s = 0; s < cells; ++s) {
        const T key = dist[farthest_in(s)];
        if (key >= T(0))
            heap.push_back({key, int32_t(s), -1});
    }
    std::make_heap(heap.begin(), heap.end());
    while (static_cast<int64_t>(added.size()) < m) {
        Entry& top = heap.front();
        const int32_t now = static_cast<int32_t>(added.size());
        if (top.stamp == now) {  // exact and current: its farthest point is the farthest of all
            const int32_t p = farthest_in(top.slot);
            out[added.size()] = L.order[p];
            added.push_back(p);
            added_slot.push_back(top.slot);
            added_next[now] = added_head[top.slot];
            added_head[top.slot] = now;
            dist[p] = T(-1);
            lower_by_point(top.slot, p);
            top.stamp = now + 1;
        } else {
            if (top.stamp < 0)
                lower_by_neighbours(top.slot);  // all chosen so far, near enough to matter
            else
                lower_by_added(top.slot, top.stamp);
            top.stamp = now;
        }
        top.key = dist[farthest_in(top.slot)];
        if (top.key < T(0)) {  // nothing left to add in this cell
            top = heap.back();
            heap.pop_back();
        }
        sift_down_top(heap);  // the key only fell
    }
}

// Cell-IFPS of one cloud into out[0..k): the representatives by slot, then the added points.
// `fill` is the share of k that cells should provide.
template <class T>
CellIfpsInfo cell_ifps_into(const Cloud<T>& c, int64_t k, double fill, Representative how,
                            const double shift[3], int64_t* out) {
    thread_local Relative<T> r_tls;
    thread_local CellPass pass_tls;
    thread_local CellLayout<T> layout_tls;
    Relative<T>& r = r_tls;  // see add_farthest on thread_local
    CellPass& pass = pass_tls;
    CellLayout<T>& layout = layout_tls;
    make_relative(c, "cell_ifps", r);
    CellIfpsInfo info;
    const int64_t target = std::clamp<int64_t>(static_cast<int64_t>(std::floor(fill * double(k))), 1, k);
    const Grid<T> g = choose_grid(r, k, target, shift, pass, info);
    CellIndex& index = thread_cell_index();
    group_by_cell(r, g, index, pass, layout);
    std::vector<int32_t> rep;
    representatives(layout, g, how, rep);
    info.cells = static_cast<int64_t>(rep.size());
    if (info.cells > k)
        throw std::logic_error("cell_ifps: the chosen grid has more than k cells");
    for (int64_t s = 0; s < info.cells; ++s)
        out[s] = layout.order[rep[s]];
    info.added = k - info.cells;
    if (info.added > 0)
        add_farthest(layout, g, index, rep, info.added, out + info.cells);
    return info;
}

}  // namespace occbench

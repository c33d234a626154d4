// How many other points of a cloud lie nearer than a radius to each point, counted up to a
// small cap: a LiDAR's stray returns (mixed pixels between a car's edge and what lies behind
// it, dust, a spray of rain) lie alone or in twos and threes, where a car's own returns lie on
// surfaces among dozens.
//
// A grid of cells a little wider than the radius, the points grouped by cell with one counting
// sort: any point nearer than the radius lies in the point's own cell or one of the 26 around
// it. Each point's own cell is searched first and the search stops once the cap is reached, so
// a point on a surface costs a few distances, and only the few lone ones read all 27 cells.
// The k-d tree of nearest.hpp would answer with a search per point down the tree, several
// times the time on a 10,000-point vehicle.
//
// Exactness. A neighbour is a point j != i with ((dx*dx + dy*dy) + dz*dz) < radius^2 in
// double, as the brute force computes it (tests/completion/test_nearest.py); duplicates are
// neighbours at distance 0. The cells are wider than the radius by a relative 1e-6, so that
// two points nearer than the radius never fall two cells apart, whatever the rounding of the
// division.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <stdexcept>
#include <string>
#include <vector>

namespace occbench {

// points: (n, 3) row-major doubles, all finite (checked by the caller); radius > 0 and finite;
// at_most >= 1. out[i] = the number of points j != i nearer than radius to point i, or at_most
// where there are at least that many.
inline void neighbour_counts(const double* points, int64_t n, double radius, int32_t at_most, int32_t* out) {
    if (!(radius > 0) || !std::isfinite(radius))
        throw std::invalid_argument("neighbour_counts: the radius must be positive and finite, got " +
                                    std::to_string(radius));
    if (at_most < 1)
        throw std::invalid_argument("neighbour_counts: at_most must be at least 1, got " +
                                    std::to_string(at_most));
    if (n > int64_t(std::numeric_limits<int32_t>::max()))
        throw std::invalid_argument("neighbour_counts: more than 2^31 - 1 points");
    if (n == 0)
        return;
    double lo[3], hi[3];
    for (int a = 0; a < 3; ++a)
        lo[a] = hi[a] = points[a];
    for (int64_t i = 1; i < n; ++i)
        for (int a = 0; a < 3; ++a) {
            lo[a] = std::min(lo[a], points[3 * i + a]);
            hi[a] = std::max(hi[a], points[3 * i + a]);
        }
    for (int a = 0; a < 3; ++a)
        if (!std::isfinite(hi[a] - lo[a]))
            throw std::invalid_argument("neighbour_counts: the cloud's extent along axis " +
                                        std::to_string(a) + " overflows a double; rescale it");
    // Cells at least the radius wide, widened until the grid has at most a few cells a point
    // (a scene-sized cloud with a small radius): wider cells only cost more distances.
    const int64_t cap = std::min<int64_t>(std::max<int64_t>(4 * n, int64_t(1) << 12), int64_t(1) << 30);
    double cell = radius * (1 + 1e-6);
    int64_t dims[3];
    for (;;) {
        double cells = 1;
        for (int a = 0; a < 3; ++a)
            cells *= std::floor((hi[a] - lo[a]) / cell) + 1;
        if (cells <= double(cap))
            break;
        cell *= std::max(1.01, std::cbrt(cells / double(cap)));
    }
    for (int a = 0; a < 3; ++a)
        dims[a] = static_cast<int64_t>(std::floor((hi[a] - lo[a]) / cell)) + 1;
    const double inv = 1.0 / cell;
    auto coord = [&](double v, int a) {
        const int64_t c = static_cast<int64_t>((v - lo[a]) * inv);
        return std::clamp<int64_t>(c, 0, dims[a] - 1);
    };
    const int64_t cells = dims[0] * dims[1] * dims[2];
    std::vector<int32_t> key(n), start(cells + 1, 0), order(n);
    for (int64_t i = 0; i < n; ++i) {
        const double* p = points + 3 * i;
        key[i] = static_cast<int32_t>(coord(p[0], 0) + dims[0] * (coord(p[1], 1) + dims[1] * coord(p[2], 2)));
        ++start[key[i] + 1];
    }
    for (int64_t c = 0; c < cells; ++c)
        start[c + 1] += start[c];
    {
        std::vector<int32_t> next(start.begin(), start.end() - 1);
        for (int64_t i = 0; i < n; ++i)
            order[next[key[i]]++] = static_cast<int32_t>(i);
    }
    // The cloud in cell order, so that a cell's points are read from contiguous memory.
    std::vector<double> xyz(3 * n);
    for (int64_t s = 0; s < n; ++s)
        for (int a = 0; a < 3; ++a)
            xyz[3 * s + a] = points[3 * int64_t(order[s]) + a];
    const double r2 = radius * radius;
    // Counts into `count`, up to at_most, the points of cell c other than `self` (a
    // cell-order position) nearer than the radius to q.
    auto count_in = [&](int64_t c, int64_t self, const double* q, int32_t& count) {
        for (int32_t s = start[c]; s < start[c + 1] && count < at_most; ++s) {
            const double dx = xyz[3 * s] - q[0], dy = xyz[3 * s + 1] - q[1], dz = xyz[3 * s + 2] - q[2];
            count += ((dx * dx + dy * dy) + dz * dz < r2 && s != self) ? 1 : 0;
        }
    };
    for (int64_t s = 0; s < n; ++s) {
        const double* q = &xyz[3 * s];
        const int64_t c = key[order[s]];
        int32_t count = 0;
        count_in(c, s, q, count);
        const int64_t at[3] = {c % dims[0], (c / dims[0]) % dims[1], c / (dims[0] * dims[1])};
        int64_t from[3], to[3];
        for (int a = 0; a < 3; ++a) {
            from[a] = std::max<int64_t>(at[a] - 1, 0);
            to[a] = std::min(at[a] + 1, dims[a] - 1);
        }
        for (int64_t z = from[2]; count < at_most && z <= to[2]; ++z)
            for (int64_t y = from[1]; count < at_most && y <= to[1]; ++y)
                for (int64_t x = from[0]; count < at_most && x <= to[0]; ++x) {
                    const int64_t other = x + dims[0] * (y + dims[1] * z);
                    if (other != c)
                        count_in(other, s, q, count);
                }
        out[order[s]] = count;
    }
}

}  // namespace occbench

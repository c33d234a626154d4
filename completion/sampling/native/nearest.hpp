// Nearest-neighbour distances to a fixed cloud: a k-d tree, built once, queried many times
// with an upper bound; and each query's k nearest points within a bound (the symmetric
// completion's surface normals, the scan's rays around a direction in completion.consistency).
//
// The completion's mirror-plane search scores about 33 planes a vehicle, each by the distances
// of 512 mirrored points to the same 10,000-point cloud; scipy's cKDTree answered at about
// 0.7 us a point, most of the symmetric completion's time. This tree is specialised to three
// dimensions, double precision and bounded searches: leaves of up to kLeafSize points stored
// contiguously (structure of arrays, in tree order), children visited nearer first, a
// subtree skipped when its box lies at least as far as the best distance so far.
//
// Exactness. A point's squared distance is ((dx*dx + dy*dy) + dz*dz) in double, the same as
// the brute force (tests/completion/test_nearest.py) and cKDTree's sum over the axes; the
// result is its square root. A box is skipped only when its squared gap, summed the same way,
// is at least the best so far: each of its terms is no larger than the same term of any point
// in the box (rounding is monotonic), so no nearer point is ever skipped.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <stdexcept>
#include <string>
#include <vector>

namespace occbench {

class NearestTree {
  public:
    static constexpr int32_t kLeafSize = 16;

    // points: (n, 3) row-major doubles, n >= 1, all finite (checked by the caller).
    NearestTree(const double* points, int64_t n) {
        if (n < 1)
            throw std::invalid_argument("NearestTree: the cloud is empty (0 points)");
        if (n > int64_t(std::numeric_limits<int32_t>::max()))
            throw std::invalid_argument("NearestTree: more than 2^31 - 1 points");
        std::vector<Entry> entries(n);
        for (int64_t i = 0; i < n; ++i)
            entries[i] = {{points[3 * i], points[3 * i + 1], points[3 * i + 2]}, static_cast<int32_t>(i)};
        nodes_.reserve(size_t(2 * (n / kLeafSize + 1)));
        build(entries, 0, static_cast<int32_t>(n));
        x_.resize(n);
        y_.resize(n);
        z_.resize(n);
        index_.resize(n);
        for (int64_t i = 0; i < n; ++i) {
            x_[i] = entries[i].p[0];
            y_[i] = entries[i].p[1];
            z_[i] = entries[i].p[2];
            index_[i] = entries[i].index;
        }
    }

    int64_t size() const { return static_cast<int64_t>(x_.size()); }

    // Distance from (qx, qy, qz) to the nearest point of the tree, or +inf when no point lies
    // nearer than `bound` (> 0, may be +inf): cKDTree's distance_upper_bound.
    double nearest(double qx, double qy, double qz, double bound) const {
        double best = bound * bound;  // an inf bound stays inf
        const double q[3] = {qx, qy, qz};
        search(0, q, best);
        return best < bound * bound ? std::sqrt(best) : std::numeric_limits<double>::infinity();
    }

    // The k nearest points of the tree to (qx, qy, qz) nearer than `bound` (> 0, may be +inf),
    // 1 <= k <= size(): their input indices into index[0..k) and distances into
    // distance[0..k), nearest first; where fewer than k lie that near, the rest get index
    // size() and distance +inf (cKDTree's convention). Among points at the same distance the
    // search keeps the first it meets: deterministic, but not by index.
    void k_nearest(double qx, double qy, double qz, int32_t k, double bound, int64_t* index,
                   double* distance) const {
        thread_local std::vector<double> d2;
        thread_local std::vector<int32_t> at;
        d2.assign(k, bound * bound);  // an inf bound stays inf
        at.assign(k, -1);
        const double q[3] = {qx, qy, qz};
        search_k(0, q, d2.data(), at.data(), k);
        for (int32_t j = 0; j < k; ++j) {
            const bool found = at[j] >= 0;
            index[j] = found ? index_[at[j]] : size();
            distance[j] = found ? std::sqrt(d2[j]) : std::numeric_limits<double>::infinity();
        }
    }

  private:
    struct Entry {
        double p[3];
        int32_t index;  // in the caller's points
    };
    struct Node {
        double lo[3], hi[3];  // the box of the node's points
        int32_t from, to;     // its points, in tree order
        int32_t left = -1;    // children; -1: a leaf
        int32_t right = -1;
    };

    std::vector<Node> nodes_;
    std::vector<double> x_, y_, z_;  // by tree order
    std::vector<int32_t> index_;     // by tree order: the point's index in the caller's points

    int32_t build(std::vector<Entry>& e, int32_t from, int32_t to) {
        Node node;
        node.from = from;
        node.to = to;
        for (int a = 0; a < 3; ++a) {
            node.lo[a] = e[from].p[a];
            node.hi[a] = e[from].p[a];
        }
        for (int32_t i = from + 1; i < to; ++i)
            for (int a = 0; a < 3; ++a) {
                node.lo[a] = std::min(node.lo[a], e[i].p[a]);
                node.hi[a] = std::max(node.hi[a], e[i].p[a]);
            }
        const int32_t id = static_cast<int32_t>(nodes_.size());
        nodes_.push_back(node);
        int axis = 0;
        for (int a = 1; a < 3; ++a)
            if (node.hi[a] - node.lo[a] > node.hi[axis] - node.lo[axis])
                axis = a;
        if (to - from <= kLeafSize || !(node.hi[axis] > node.lo[axis]))
            return id;  // small, or every point the same
        // Split the widest side at its middle (one pass; on car surfaces the tree answers as
        // fast as a balanced one), at the median where that leaves one side nearly empty
        // (clustered points), so that the depth stays logarithmic.
        const double middle = 0.5 * (node.lo[axis] + node.hi[axis]);
        int32_t mid =
            static_cast<int32_t>(std::partition(e.begin() + from, e.begin() + to,
                                                [&](const Entry& p) { return p.p[axis] < middle; }) -
                                 e.begin());
        const int32_t least = (to - from) / 8;
        if (mid - from < least || to - mid < least || mid == from || mid == to) {
            mid = from + (to - from) / 2;
            std::nth_element(e.begin() + from, e.begin() + mid, e.begin() + to,
                             [axis](const Entry& a, const Entry& b) { return a.p[axis] < b.p[axis]; });
        }
        const int32_t left = build(e, from, mid);
        const int32_t right = build(e, mid, to);
        nodes_[id].left = left;
        nodes_[id].right = right;
        return id;
    }

    // Squared gap between q and a node's box, never above the squared distance, as computed,
    // from q to any point in the box: the sum of the same kind of terms, each no larger.
    static double gap2(const Node& n, const double q[3]) {
        double d = 0;
        for (int a = 0; a < 3; ++a) {
            const double below = n.lo[a] - q[a], above = q[a] - n.hi[a];
            const double g = below > 0 ? below : above > 0 ? above : 0.0;
            d += g * g;
        }
        return d;
    }

    // search() for the k best so far, d2 (squared distances, ascending) and at (tree order),
    // d2[k - 1] the bound.
    void search_k(int32_t id, const double q[3], double* d2, int32_t* at, int32_t k) const {
        const Node& n = nodes_[id];
        if (n.left < 0) {
            for (int32_t i = n.from; i < n.to; ++i) {
                const double dx = x_[i] - q[0], dy = y_[i] - q[1], dz = z_[i] - q[2];
                const double d = (dx * dx + dy * dy) + dz * dz;
                if (!(d < d2[k - 1]))
                    continue;
                int32_t j = k - 1;
                for (; j > 0 && d < d2[j - 1]; --j) {
                    d2[j] = d2[j - 1];
                    at[j] = at[j - 1];
                }
                d2[j] = d;
                at[j] = i;
            }
            return;
        }
        const double gl = gap2(nodes_[n.left], q), gr = gap2(nodes_[n.right], q);
        const int32_t first = gl <= gr ? n.left : n.right, second = gl <= gr ? n.right : n.left;
        const double g_first = gl <= gr ? gl : gr, g_second = gl <= gr ? gr : gl;
        if (g_first < d2[k - 1])
            search_k(first, q, d2, at, k);
        if (g_second < d2[k - 1])
            search_k(second, q, d2, at, k);
    }

    void search(int32_t id, const double q[3], double& best) const {
        const Node& n = nodes_[id];
        if (n.left < 0) {
            double b = best;
            for (int32_t i = n.from; i < n.to; ++i) {
                const double dx = x_[i] - q[0], dy = y_[i] - q[1], dz = z_[i] - q[2];
                const double d = (dx * dx + dy * dy) + dz * dz;
                b = d < b ? d : b;
            }
            best = b;
            return;
        }
        const double gl = gap2(nodes_[n.left], q), gr = gap2(nodes_[n.right], q);
        const int32_t first = gl <= gr ? n.left : n.right, second = gl <= gr ? n.right : n.left;
        const double g_first = gl <= gr ? gl : gr, g_second = gl <= gr ? gr : gl;
        if (g_first < best)
            search(first, q, best);
        if (g_second < best)
            search(second, q, best);
    }
};

}  // namespace occbench

// A read-only view of one point cloud and the checks every sampler runs on it.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <limits>
#include <stdexcept>
#include <string>

namespace occbench {

// (n, 3) row-major coordinates; the buffer belongs to the caller.
template <class T>
struct Cloud {
    const T* xyz;
    int64_t n;

    T x(int64_t i) const { return xyz[3 * i]; }
    T y(int64_t i) const { return xyz[3 * i + 1]; }
    T z(int64_t i) const { return xyz[3 * i + 2]; }
};

struct Bounds {
    double lo[3];
    double hi[3];

    double extent(int axis) const { return hi[axis] - lo[axis]; }
    double max_extent() const {
        double e = extent(0);
        if (extent(1) > e)
            e = extent(1);
        if (extent(2) > e)
            e = extent(2);
        return e;
    }
};

inline void require_nonempty(int64_t n, const char* what) {
    if (n <= 0)
        throw std::invalid_argument(std::string(what) + ": the cloud is empty (0 points)");
}

inline void require_count(int64_t k, int64_t n, const char* what) {
    if (k <= 0)
        throw std::invalid_argument(std::string(what) + ": k must be positive, got k=" + std::to_string(k));
    if (k > n)
        throw std::invalid_argument(std::string(what) + ": k=" + std::to_string(k) +
                                    " is larger than the cloud (" + std::to_string(n) + " points)");
}

// Bounding box of the cloud; rejects NaN and inf, naming the first bad point.
// Squared distances are summed in T: past this span they overflow to inf and every point
// looks equally far, so the samplers would quietly return the first indices.
template <class T>
void check_span(const Bounds& b, const char* what) {
    double span = 0.0;
    for (int a = 0; a < 3; ++a)
        span = std::max(span, b.hi[a] - b.lo[a]);
    if (3.0 * span * span > static_cast<double>(std::numeric_limits<T>::max())) {
        char text[32];
        std::snprintf(text, sizeof text, "%.3g", span);
        throw std::invalid_argument(std::string(what) + ": the cloud spans " + text +
                                    " units, too far for squared distances in its precision; scale it down");
    }
}

template <class T>
Bounds bounds_of_finite(const Cloud<T>& c, const char* what) {
    T lo[3], hi[3];
    bool finite = true;
    for (int a = 0; a < 3; ++a) {
        lo[a] = std::numeric_limits<T>::infinity();
        hi[a] = -std::numeric_limits<T>::infinity();
    }
    // Branch-free pass; a NaN or inf makes v - v non-zero (NaN), caught after the loop.
    for (int64_t i = 0; i < c.n; ++i) {
        for (int a = 0; a < 3; ++a) {
            const T v = c.xyz[3 * i + a];
            lo[a] = v < lo[a] ? v : lo[a];
            hi[a] = v > hi[a] ? v : hi[a];
            finite &= (v - v) == T(0);
        }
    }
    if (!finite) {
        for (int64_t i = 0; i < 3 * c.n; ++i) {
            const double v = static_cast<double>(c.xyz[i]);
            if (!std::isfinite(v))
                throw std::invalid_argument(std::string(what) + ": point " + std::to_string(i / 3) +
                                            " has a non-finite coordinate (" + std::to_string(v) +
                                            "); NaN and inf are not allowed");
        }
    }
    Bounds b;
    for (int a = 0; a < 3; ++a) {
        b.lo[a] = static_cast<double>(lo[a]);
        b.hi[a] = static_cast<double>(hi[a]);
    }
    check_span<T>(b, what);
    return b;
}

}  // namespace occbench

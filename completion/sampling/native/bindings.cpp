// Python bindings of the samplers: completion.sampling._native.
//
// Every entry point takes a batch (a list of (n, 3) C-contiguous arrays of one dtype), checks
// it completely, releases the GIL and samples the clouds on up to `threads` threads. Errors
// are ValueErrors that name the cloud and the problem. No argument is ever converted
// implicitly: a float64 cloud passed to a float32 entry point is a TypeError, not a copy.
#include <nanobind/nanobind.h>
#include <nanobind/ndarray.h>
#include <nanobind/stl/string.h>
#include <nanobind/stl/tuple.h>
#include <nanobind/stl/vector.h>

#include <atomic>
#include <cmath>
#include <cstdint>
#include <exception>
#include <stdexcept>
#include <string>
#include <tuple>
#include <vector>

#include "cell_ifps.hpp"
#include "cells.hpp"
#include "cloud.hpp"
#include "fps.hpp"
#include "nearest.hpp"
#include "neighbours.hpp"
#include "worker_pool.hpp"

namespace nb = nanobind;
using namespace occbench;

namespace {

template <class T>
using CloudArray = nb::ndarray<const T, nb::shape<-1, 3>, nb::c_contig, nb::device::cpu>;
using IndexArray = nb::ndarray<nb::numpy, int64_t, nb::ndim<1>>;
// cell size, cells, added, passes, tries, then each phase's nanoseconds (CellIfpsInfo)
using Info = std::tuple<double, int64_t, int64_t, int, int, std::vector<double>>;

// The AVX2 float kernel keeps lane indices in int32, and slots are int32.
constexpr int64_t kMaxPoints = (int64_t(1) << 31) - 64;
constexpr size_t kMaxStages = 8;  // PF-Net's pyramid has two

template <class T>
std::vector<Cloud<T>> views_of(const std::vector<CloudArray<T>>& arrays, const char* what) {
    std::vector<Cloud<T>> clouds;
    clouds.reserve(arrays.size());
    for (size_t i = 0; i < arrays.size(); ++i) {
        const int64_t n = static_cast<int64_t>(arrays[i].shape(0));
        if (n > kMaxPoints)
            throw std::invalid_argument(std::string(what) + ": cloud " + std::to_string(i) + " has " +
                                        std::to_string(n) + " points, more than the 2^31 - 64 supported");
        clouds.push_back({arrays[i].data(), n});
    }
    return clouds;
}

int checked_threads(int threads) {
    if (threads < 1)
        throw std::invalid_argument("threads must be at least 1, got " + std::to_string(threads));
    return threads;
}

// Runs work(i) for i in [0, count) on up to `threads` threads (the caller's and the process's
// kept workers) without the GIL. The first
// failure, by cloud index, is raised again with the cloud named when there are several.
template <class Work>
void run_batch(size_t count, int threads, Work&& work) {
    std::vector<std::exception_ptr> errors(count);
    {
        nb::gil_scoped_release release;
        const size_t workers = std::min<size_t>(static_cast<size_t>(threads), count);
        std::atomic<size_t> next{0};
        std::atomic<bool> failed{false};
        auto loop = [&]() {
            for (size_t i; !failed && (i = next.fetch_add(1)) < count;) {
                try {
                    work(i);
                } catch (...) {
                    errors[i] = std::current_exception();
                    failed = true;
                }
            }
        };
        if (workers <= 1)
            loop();
        else
            WorkerPool::instance().run(static_cast<int>(workers) - 1, loop);
    }
    for (size_t i = 0; i < count; ++i) {
        if (!errors[i])
            continue;
        try {
            std::rethrow_exception(errors[i]);
        } catch (const std::invalid_argument& e) {
            if (count == 1)
                throw;
            throw std::invalid_argument("cloud " + std::to_string(i) + ": " + e.what());
        }
    }
}

using Coordinates64 = nb::ndarray<const double, nb::shape<-1, 3>, nb::c_contig, nb::device::cpu>;

// A numpy array that owns the vector's values, moved into it (no copy).
template <class V>
nb::ndarray<nb::numpy, V, nb::ndim<1>> to_numpy(std::vector<V>&& v) {
    auto* owned = new std::vector<V>(std::move(v));
    nb::capsule owner(owned, [](void* p) noexcept { delete static_cast<std::vector<V>*>(p); });
    return nb::ndarray<nb::numpy, V, nb::ndim<1>>(owned->data(), {owned->size()}, owner);
}

// An (rows, cols) numpy array that owns the vector (allocated with new, taken over here).
template <class V>
nb::ndarray<nb::numpy, V, nb::ndim<2>> to_numpy_2d(std::vector<V>* owned, int64_t rows, int64_t cols) {
    nb::capsule owner(owned, [](void* p) noexcept { delete static_cast<std::vector<V>*>(p); });
    return nb::ndarray<nb::numpy, V, nb::ndim<2>>(owned->data(), {size_t(rows), size_t(cols)}, owner);
}

std::vector<IndexArray> to_numpy_all(std::vector<std::vector<int64_t>>& results) {
    std::vector<IndexArray> out;
    out.reserve(results.size());
    for (auto& r : results)
        out.push_back(to_numpy(std::move(r)));
    return out;
}

template <class T>
std::vector<IndexArray> ifps_batch(const std::vector<CloudArray<T>>& arrays, int64_t k,
                                   const std::vector<int64_t>& starts, int threads, bool scalar) {
    const auto clouds = views_of(arrays, "ifps");
    checked_threads(threads);
    if (starts.size() != clouds.size())
        throw std::invalid_argument("ifps: got " + std::to_string(starts.size()) + " start indices for " +
                                    std::to_string(clouds.size()) + " clouds");
    std::vector<std::vector<int64_t>> results(clouds.size());
    run_batch(clouds.size(), threads, [&](size_t i) {
        const Cloud<T>& c = clouds[i];
        require_nonempty(c.n, "ifps");
        require_count(k, c.n, "ifps");
        if (starts[i] < 0 || starts[i] >= c.n)
            throw std::invalid_argument("ifps: start index " + std::to_string(starts[i]) +
                                        " is outside the cloud of " + std::to_string(c.n) + " points");
        bounds_of_finite(c, "ifps");
        results[i].resize(k);
        ifps_into(c, k, starts[i], results[i].data(), scalar);
    });
    return to_numpy_all(results);
}

inline Representative representative_named(const std::string& name, const char* what) {
    if (name == "centre")
        return Representative::kCentre;
    if (name == "centroid")
        return Representative::kCentroid;
    throw std::invalid_argument(std::string(what) + ": representative must be 'centre' or 'centroid', got '" +
                                name + "'");
}

template <class T>
std::vector<IndexArray> cell_sample_batch(const std::vector<CloudArray<T>>& arrays, double cell_size,
                                          const std::string& representative, int threads) {
    const Representative how = representative_named(representative, "cell_sample");
    const auto clouds = views_of(arrays, "cell_sample");
    checked_threads(threads);
    if (!std::isfinite(cell_size) || cell_size <= 0)
        throw std::invalid_argument("cell_sample: cell_size must be a finite positive number, got " +
                                    std::to_string(cell_size));
    std::vector<std::vector<int64_t>> results(clouds.size());
    run_batch(clouds.size(), threads, [&](size_t i) {
        const Cloud<T>& c = clouds[i];
        require_nonempty(c.n, "cell_sample");
        results[i] = cell_sample(c, cell_size, how);
    });
    return to_numpy_all(results);
}

// Cell-IFPS of each cloud in stages (ks, each stage sampling the one before): per cloud, the
// indices into it of every stage and (cell_size, cells, added, passes, tries) of every stage.
// shifts: one grid shift per stage and cloud, stage by stage (shifts[s * clouds + i]).
template <class T>
std::tuple<std::vector<std::vector<IndexArray>>, std::vector<std::vector<Info>>> cell_ifps_batch(
    const std::vector<CloudArray<T>>& arrays, const std::vector<int64_t>& ks, double fill,
    const std::string& representative, const std::vector<std::tuple<double, double, double>>& shifts,
    int threads) {
    const auto clouds = views_of(arrays, "cell_ifps");
    const Representative how = representative_named(representative, "cell_ifps");
    if (!(fill > 0.0 && fill <= 1.0))
        throw std::invalid_argument("cell_ifps: fill must lie in (0, 1], got " + std::to_string(fill));
    checked_threads(threads);
    if (ks.empty())
        throw std::invalid_argument("cell_ifps: no stages (an empty list of counts)");
    const size_t stages = ks.size();
    if (stages > kMaxStages)
        throw std::invalid_argument("cell_ifps: at most " + std::to_string(kMaxStages) + " stages, got " +
                                    std::to_string(stages));
    if (shifts.size() != clouds.size() * stages)
        throw std::invalid_argument("cell_ifps: got " + std::to_string(shifts.size()) + " grid shifts for " +
                                    std::to_string(clouds.size()) + " clouds and " + std::to_string(stages) +
                                    " stages");
    std::vector<double> shift(3 * shifts.size());
    for (size_t i = 0; i < shifts.size(); ++i) {
        const auto& [sx, sy, sz] = shifts[i];
        for (double v : {sx, sy, sz})
            if (!(v >= 0.0 && v < 1.0))
                throw std::invalid_argument("cell_ifps: grid shifts must lie in [0, 1), got " +
                                            std::to_string(v));
        shift[3 * i] = sx, shift[3 * i + 1] = sy, shift[3 * i + 2] = sz;
    }
    std::vector<std::vector<int64_t>> results(clouds.size() * stages);
    std::vector<CellIfpsInfo> found(clouds.size() * stages);
    run_batch(clouds.size(), threads, [&](size_t i) {
        const Cloud<T>& c = clouds[i];
        require_nonempty(c.n, "cell_ifps");
        double mine[kMaxStages][3];
        for (size_t s = 0; s < stages; ++s)
            for (int a = 0; a < 3; ++a)
                mine[s][a] = shift[3 * (s * clouds.size() + i) + a];
        cell_ifps_stages_into(c, ks, fill, how, mine, &results[i * stages], &found[i * stages]);
    });
    std::vector<std::vector<IndexArray>> indices(clouds.size());
    std::vector<std::vector<Info>> infos(clouds.size());
    for (size_t i = 0; i < clouds.size(); ++i)
        for (size_t s = 0; s < stages; ++s) {
            const CellIfpsInfo& f = found[i * stages + s];
            indices[i].push_back(to_numpy(std::move(results[i * stages + s])));
            infos[i].emplace_back(f.cell_size, f.cells, f.added, f.passes, f.tries,
                                  std::vector<double>(f.phase_ns, f.phase_ns + kPhases));
        }
    return {std::move(indices), std::move(infos)};
}

template <class T>
void bind_dtype(nb::module_& m, const char* suffix) {
    const std::string s(suffix);
    m.def(("ifps_" + s).c_str(), &ifps_batch<T>, nb::arg("clouds").noconvert(), nb::arg("k"),
          nb::arg("starts"), nb::arg("threads"), nb::arg("scalar") = false,
          "Exact farthest point sampling of each cloud from its start index.");
    m.def(("cell_sample_" + s).c_str(), &cell_sample_batch<T>, nb::arg("clouds").noconvert(),
          nb::arg("cell_size"), nb::arg("representative"), nb::arg("threads"),
          "One point per occupied cell (nearest its centre or centroid), in first-seen cell order.");
    m.def(("cell_ifps_" + s).c_str(), &cell_ifps_batch<T>, nb::arg("clouds").noconvert(), nb::arg("ks"),
          nb::arg("fill"), nb::arg("representative"), nb::arg("shifts"), nb::arg("threads"),
          "Cell-IFPS of each cloud in stages: per cloud, each stage's indices and "
          "(cell_size, cells, added, passes, tries).");
}

// The nearest-neighbour tree's entry points; completion.nearest checks shapes and values.
void bind_nearest(nb::module_& m) {
    nb::class_<NearestTree>(m, "NearestTree", "A k-d tree over a fixed (n, 3) float64 cloud.")
        .def(
            "__init__",
            [](NearestTree* t, const Coordinates64& points) {
                nb::gil_scoped_release release;
                new (t) NearestTree(points.data(), static_cast<int64_t>(points.shape(0)));
            },
            nb::arg("points").noconvert())
        .def(
            "distances",
            [](const NearestTree& t, const Coordinates64& queries, double bound) {
                if (!(bound > 0))
                    throw std::invalid_argument("NearestTree.distances: the bound must be positive, got " +
                                                std::to_string(bound));
                const int64_t m = static_cast<int64_t>(queries.shape(0));
                std::vector<double> out(m);
                {
                    nb::gil_scoped_release release;
                    const double* q = queries.data();
                    for (int64_t i = 0; i < m; ++i)
                        out[i] = t.nearest(q[3 * i], q[3 * i + 1], q[3 * i + 2], bound);
                }
                return to_numpy(std::move(out));
            },
            nb::arg("queries").noconvert(), nb::arg("bound"),
            "Per query point, the distance to its nearest point, +inf where none is nearer than bound.")
        .def(
            "k_nearest",
            [](const NearestTree& t, const Coordinates64& queries, int32_t k, double bound) {
                if (!(bound > 0))
                    throw std::invalid_argument("NearestTree.k_nearest: the bound must be positive, got " +
                                                std::to_string(bound));
                if (k < 1 || k > t.size())
                    throw std::invalid_argument("NearestTree.k_nearest: k must be 1 to the tree's " +
                                                std::to_string(t.size()) + " points, got " +
                                                std::to_string(k));
                const int64_t m = static_cast<int64_t>(queries.shape(0));
                auto* index = new std::vector<int64_t>(m * k);
                auto* distance = new std::vector<double>(m * k);
                {
                    nb::gil_scoped_release release;
                    const double* q = queries.data();
                    for (int64_t i = 0; i < m; ++i)
                        t.k_nearest(q[3 * i], q[3 * i + 1], q[3 * i + 2], k, bound, index->data() + i * k,
                                    distance->data() + i * k);
                }
                return std::make_tuple(to_numpy_2d(index, m, k), to_numpy_2d(distance, m, k));
            },
            nb::arg("queries").noconvert(), nb::arg("k"), nb::arg("bound"),
            "Per query point, the input indices (m, k) and distances (m, k) of its k nearest points nearer "
            "than bound, nearest first (index n and +inf past the last).");
    m.def(
        "neighbour_counts",
        [](const Coordinates64& points, double radius, int32_t at_most) {
            std::vector<int32_t> out(points.shape(0));
            {
                nb::gil_scoped_release release;
                neighbour_counts(points.data(), static_cast<int64_t>(points.shape(0)), radius, at_most,
                                 out.data());
            }
            return to_numpy(std::move(out));
        },
        nb::arg("points").noconvert(), nb::arg("radius"), nb::arg("at_most"),
        "Per point, how many others lie nearer than radius, up to at_most.");
}

}  // namespace

NB_MODULE(_native, m) {
    m.doc() = "Native point samplers of occbench (see completion.sampling for the Python API).";
    bind_dtype<float>(m, "f32");
    bind_dtype<double>(m, "f64");
    bind_nearest(m);
    m.def(
        "fps_kernel", []() { return std::string(fps_kernel_name()); },
        "The FPS kernel this CPU runs: 'avx2' or 'scalar'.");
}

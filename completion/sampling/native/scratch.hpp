// Scratch arrays that grow without being cleared.
//
// A std::vector value-initialises what resize adds: a thread that samples a 1024-point cloud
// between two 10048-point ones (the two stages of a pipeline) would zero every per-point
// array on each large call, about 30 kB a point array, for values that are written before
// they are read. Scratch leaves new elements uninitialised; code that needs a value asks for
// it (assign, resize(n, value)).
#pragma once

#include <memory>
#include <new>
#include <type_traits>
#include <utility>
#include <vector>

namespace occbench {

template <class T>
struct UninitialisedAllocator : std::allocator<T> {
    static_assert(std::is_trivially_default_constructible_v<T>, "Scratch holds plain values only");
    template <class U>
    struct rebind {
        using other = UninitialisedAllocator<U>;
    };
    UninitialisedAllocator() = default;
    template <class U>
    UninitialisedAllocator(const UninitialisedAllocator<U>&) noexcept {}

    // resize(n) default-initialises: for a plain value, nothing is written
    template <class U>
    void construct(U* p) noexcept {
        ::new (static_cast<void*>(p)) U;
    }
    template <class U, class... Args>
    void construct(U* p, Args&&... args) {
        ::new (static_cast<void*>(p)) U(std::forward<Args>(args)...);
    }
};

template <class T>
using Scratch = std::vector<T, UninitialisedAllocator<T>>;

}  // namespace occbench

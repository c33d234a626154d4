// Worker threads kept for the life of the process. A batch call hands them its clouds; each
// thread keeps its thread_local workspace (allocated and faulted in once) from one call to the
// next, where threads started per call would pay for fresh memory every time.
#pragma once

#include <unistd.h>

#include <condition_variable>
#include <cstdint>
#include <functional>
#include <mutex>
#include <thread>

namespace occbench {

class WorkerPool {
  public:
    // Runs fn() on `extra` workers and on the calling thread at once; returns when every one
    // has returned. fn must not throw. Calls from several threads take turns.
    void run(int extra, const std::function<void()>& fn) {
        std::lock_guard<std::mutex> turn(calls_);
        {
            std::lock_guard<std::mutex> lock(m_);
            for (; started_ < extra; ++started_)
                std::thread([this] { work(); }).detach();
            job_ = &fn;
            wanted_ = extra;
            running_ = extra;
            ++generation_;
        }
        wake_.notify_all();
        fn();
        std::unique_lock<std::mutex> lock(m_);
        done_.wait(lock, [this] { return running_ == 0; });
        job_ = nullptr;
    }

    // This process's pool: a forked child has none of its parent's threads, so it starts its
    // own (the parent's object is left as it is: destroying it would wait on threads that the
    // child does not have).
    static WorkerPool& instance() {
        static std::mutex creating;
        static WorkerPool* pool = nullptr;
        static pid_t owner = 0;
        std::lock_guard<std::mutex> lock(creating);
        if (pool == nullptr || owner != getpid()) {
            pool = new WorkerPool();
            owner = getpid();
        }
        return *pool;
    }

  private:
    void work() {
        uint64_t seen = 0;
        std::unique_lock<std::mutex> lock(m_);
        for (;;) {
            wake_.wait(lock, [&] { return generation_ != seen; });
            seen = generation_;
            if (wanted_ == 0)
                continue;  // enough workers took this job
            --wanted_;
            const std::function<void()>* job = job_;
            lock.unlock();
            (*job)();
            lock.lock();
            if (--running_ == 0)
                done_.notify_one();
        }
    }

    std::mutex calls_;  // one batch at a time
    std::mutex m_;
    std::condition_variable wake_, done_;
    const std::function<void()>* job_ = nullptr;
    uint64_t generation_ = 0;
    int wanted_ = 0;   // workers still to join the current job
    int running_ = 0;  // workers still in it
    int started_ = 0;  // threads started so far
};

}  // namespace occbench

// A fixed pool of worker threads for short, frequent parallel jobs (env steps, the networks of
// one minibatch update). Run(fn) calls fn(t) for t = 0..size()-1, t = 0 on the calling thread,
// and returns when all have finished. Jobs take microseconds, so workers and caller spin briefly
// before sleeping on condition variables (a sleep/wake round trip costs more than a whole job).
// No allocation per Run: the job is passed as a reference to the caller's callable.
#ifndef TAILSAFE_CORE_WORKER_POOL_H_
#define TAILSAFE_CORE_WORKER_POOL_H_

#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <mutex>
#include <thread>
#include <vector>

namespace tailsafe::core {

class WorkerPool {
 public:
  // num_threads counts the caller (1: no workers, Run calls fn(0) inline). thread_enter and
  // thread_exit, when given, run at the start and end of every worker thread (per-thread
  // library state such as ODE's).
  explicit WorkerPool(int num_threads, void (*thread_enter)() = nullptr,
                      void (*thread_exit)() = nullptr);
  ~WorkerPool();
  WorkerPool(const WorkerPool&) = delete;
  WorkerPool& operator=(const WorkerPool&) = delete;

  int size() const { return static_cast<int>(workers_.size()) + 1; }

  template <typename F>
  void Run(F& fn) {
    RunErased(&fn, [](void* f, int t) { (*static_cast<F*>(f))(t); });
  }

 private:
  void RunErased(void* fn, void (*call)(void*, int));
  void WorkerLoop(int worker, void (*thread_enter)(), void (*thread_exit)());

  std::vector<std::thread> workers_;
  void* fn_ = nullptr;
  void (*call_)(void*, int) = nullptr;
  std::mutex mutex_;
  std::condition_variable wake_, done_;
  std::atomic<std::uint64_t> generation_{0};
  std::atomic<int> pending_{0};
  std::atomic<bool> stop_{false};
};

}  // namespace tailsafe::core

#endif  // TAILSAFE_CORE_WORKER_POOL_H_

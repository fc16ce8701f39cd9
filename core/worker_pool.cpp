#include "core/worker_pool.h"

namespace tailsafe::core {
namespace {
constexpr int kSpinIterations = 1000;  // pause is ~40-140 cycles: ~10-50 microseconds
inline void CpuRelax() { __builtin_ia32_pause(); }
}  // namespace

WorkerPool::WorkerPool(int num_threads, void (*thread_enter)(), void (*thread_exit)()) {
  for (int t = 1; t < num_threads; ++t)
    workers_.emplace_back(
        [this, t, thread_enter, thread_exit] { WorkerLoop(t, thread_enter, thread_exit); });
}

WorkerPool::~WorkerPool() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stop_.store(true);
  }
  wake_.notify_all();
  for (auto& w : workers_) w.join();
}

void WorkerPool::WorkerLoop(int worker, void (*thread_enter)(), void (*thread_exit)()) {
  if (thread_enter) thread_enter();
  std::uint64_t seen = 0;
  for (;;) {
    std::uint64_t g = generation_.load(std::memory_order_acquire);
    for (int i = 0; i < kSpinIterations && g == seen && !stop_.load(); ++i) {
      CpuRelax();
      g = generation_.load(std::memory_order_acquire);
    }
    if (g == seen && !stop_.load()) {
      std::unique_lock<std::mutex> lock(mutex_);
      wake_.wait(lock, [&] { return stop_.load() || generation_.load() != seen; });
      g = generation_.load(std::memory_order_acquire);
    }
    if (stop_.load()) break;
    seen = g;
    call_(fn_, worker);
    if (pending_.fetch_sub(1, std::memory_order_acq_rel) == 1) {
      std::lock_guard<std::mutex> lock(mutex_);
      done_.notify_one();
    }
  }
  if (thread_exit) thread_exit();
}

void WorkerPool::RunErased(void* fn, void (*call)(void*, int)) {
  if (workers_.empty()) {
    call(fn, 0);
    return;
  }
  fn_ = fn;
  call_ = call;
  pending_.store(static_cast<int>(workers_.size()), std::memory_order_release);
  {
    std::lock_guard<std::mutex> lock(mutex_);
    generation_.fetch_add(1, std::memory_order_acq_rel);
  }
  wake_.notify_all();
  call(fn, 0);
  for (int i = 0; i < kSpinIterations && pending_.load(std::memory_order_acquire) > 0; ++i)
    CpuRelax();
  if (pending_.load(std::memory_order_acquire) > 0) {
    std::unique_lock<std::mutex> lock(mutex_);
    done_.wait(lock, [&] { return pending_.load() == 0; });
  }
}

}  // namespace tailsafe::core

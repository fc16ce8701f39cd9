#include "envs/vector_env.h"

#include "envs/ode_runtime.h"

namespace tailsafe::envs {

void VectorStepOutput::Resize(const EnvSpec& spec, int n) {
  obs = core::Matrix<float>::Zero(spec.obs_dim, n);
  final_obs = core::Matrix<float>::Zero(spec.obs_dim, n);
  rewards = core::RowVector<float>::Zero(n);
  costs = core::Matrix<float>::Zero(spec.num_costs, n);
  terminated.assign(n, 0);
  truncated.assign(n, 0);
}

VectorEnv::VectorEnv(std::vector<std::unique_ptr<Env>> envs, int num_threads)
    : envs_(std::move(envs)) {
  TS_CHECK(!envs_.empty());
  const int n = num_envs();
  outputs_.resize(n);
  for (auto& o : outputs_) o.Resize(spec());
  statuses_.resize(n);
  actions_copy_ = core::Matrix<float>::Zero(spec().act_dim, n);
  const int threads = std::max(1, std::min(num_threads, n));
  for (int t = 0; t < threads; ++t) ranges_.emplace_back(t * n / threads, (t + 1) * n / threads);
  for (int t = 1; t < threads; ++t) workers_.emplace_back([this, t] { WorkerLoop(t); });
}

VectorEnv::~VectorEnv() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stop_.store(true);
  }
  wake_.notify_all();
  for (auto& w : workers_) w.join();
}

void VectorEnv::Seed(std::uint64_t seed) {
  const core::Rng root(seed);
  for (int i = 0; i < num_envs(); ++i) envs_[i]->Seed(root.Split(static_cast<std::uint64_t>(i)).key());
}

void VectorEnv::Reset(core::MatrixRef<float> obs) {
  for (int i = 0; i < num_envs(); ++i) envs_[i]->Reset(obs.col(i));
}

void VectorEnv::StepRange(int begin, int end) {
  for (int i = begin; i < end; ++i) {
    Env& env = *envs_[i];
    StepOutput& o = outputs_[i];
    statuses_[i] = env.Step(actions_->col(i), o);
    if (!statuses_[i].ok()) continue;
    VectorStepOutput& out = *out_;
    out.rewards(i) = o.reward;
    out.costs.col(i) = o.costs;
    out.terminated[i] = o.terminated;
    out.truncated[i] = o.truncated;
    if (o.terminated || o.truncated) {
      out.final_obs.col(i) = o.obs;
      env.Reset(out.obs.col(i));
    } else {
      out.obs.col(i) = o.obs;
    }
  }
}

namespace {
constexpr int kSpinIterations = 20000;  // ~ tens of microseconds
inline void CpuRelax() { __builtin_ia32_pause(); }
}  // namespace

void VectorEnv::WorkerLoop(int worker) {
  // ODE needs per-thread data in a thread that steps worlds; holding a library reference keeps it
  // initialised for tasks without ODE too.
  const OdeLibrary library;
  OdeLibrary::PrepareThread();
  struct Cleanup {
    ~Cleanup() { OdeLibrary::ReleaseThread(); }
  } cleanup;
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
    if (stop_.load()) return;
    seen = g;
    StepRange(ranges_[worker].first, ranges_[worker].second);
    if (pending_.fetch_sub(1, std::memory_order_acq_rel) == 1) {
      std::lock_guard<std::mutex> lock(mutex_);
      done_.notify_one();
    }
  }
}

core::Status VectorEnv::Step(core::ConstMatrixRef<float> actions, VectorStepOutput& out) {
  TS_CHECK_EQ(actions.cols(), num_envs());
  if (actions.rows() != spec().act_dim)
    return core::InvalidArgument(spec().name + ": actions have " + std::to_string(actions.rows()) +
                                 " rows, expected " + std::to_string(spec().act_dim));
  actions_copy_ = actions;
  actions_ = &actions_copy_;
  out_ = &out;
  if (!workers_.empty()) {
    pending_.store(static_cast<int>(workers_.size()), std::memory_order_release);
    {
      std::lock_guard<std::mutex> lock(mutex_);
      generation_.fetch_add(1, std::memory_order_acq_rel);
    }
    wake_.notify_all();
  }
  StepRange(ranges_[0].first, ranges_[0].second);
  if (!workers_.empty()) {
    for (int i = 0; i < kSpinIterations && pending_.load(std::memory_order_acquire) > 0; ++i)
      CpuRelax();
    if (pending_.load(std::memory_order_acquire) > 0) {
      std::unique_lock<std::mutex> lock(mutex_);
      done_.wait(lock, [&] { return pending_.load() == 0; });
    }
  }
  for (const core::Status& s : statuses_)
    if (!s.ok()) return s;
  return core::Status::Ok();
}

}  // namespace tailsafe::envs

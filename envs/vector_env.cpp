#include "envs/vector_env.h"

#include <chrono>

#include "envs/ode_runtime.h"

namespace tailsafe::envs {

void VectorStepOutput::Resize(const EnvSpec& spec, int n) {
  obs = core::Matrix<float>::Zero(spec.obs_dim, n);
  final_obs = core::Matrix<float>::Zero(spec.obs_dim, n);
  rewards = core::RowVector<float>::Zero(n);
  reward_channels = core::Matrix<float>::Zero(spec.num_rewards(), n);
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
  // Worker threads that step ODE worlds need ODE's per-thread data.
  ode_ = std::make_unique<OdeLibrary>();
  pool_ = std::make_unique<core::WorkerPool>(threads, &OdeLibrary::PrepareThread,
                                             &OdeLibrary::ReleaseThread);
}

VectorEnv::~VectorEnv() { pool_.reset(); }

void VectorEnv::Seed(std::uint64_t seed) {
  const core::Rng root(seed);
  for (int i = 0; i < num_envs(); ++i)
    envs_[i]->Seed(root.Split(static_cast<std::uint64_t>(i)).key());
}

void VectorEnv::Reset(core::MatrixRef<float> obs) {
  for (int i = 0; i < num_envs(); ++i) envs_[i]->Reset(obs.col(i));
}

void VectorEnv::StepRange(int begin, int end) {
  for (int i = begin; i < end; ++i) {
    Env& env = *envs_[i];
    StepOutput& o = outputs_[i];
    if (filter_) {
      statuses_[i] = filter_(i, env, actions_copy_.col(i));
      if (!statuses_[i].ok()) continue;
    }
    statuses_[i] = env.Step(actions_->col(i), o);
    if (!statuses_[i].ok()) continue;
    VectorStepOutput& out = *out_;
    out.rewards(i) = o.reward;
    if (o.rewards.size() > 0) out.reward_channels.col(i) = o.rewards;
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

core::Status VectorEnv::Step(core::ConstMatrixRef<float> actions, VectorStepOutput& out) {
  TS_CHECK_EQ(actions.cols(), num_envs());
  if (actions.rows() != spec().act_dim)
    return core::InvalidArgument(spec().name + ": actions have " + std::to_string(actions.rows()) +
                                 " rows, expected " + std::to_string(spec().act_dim));
  actions_copy_ = actions;
  actions_ = &actions_copy_;
  out_ = &out;
  if (parallel_) {
    auto job = [this](int t) { StepRange(ranges_[t].first, ranges_[t].second); };
    pool_->Run(job);
  } else if (calibration_left_ > 0 && pool_->size() > 1) {
    const auto start = std::chrono::steady_clock::now();
    StepRange(0, num_envs());
    calibration_seconds_ +=
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    if (--calibration_left_ == 0)
      parallel_ = calibration_seconds_ / kCalibrationSteps / pool_->size() >= kMinParallelSeconds;
  } else {
    StepRange(0, num_envs());
  }
  for (const core::Status& s : statuses_)
    if (!s.ok()) return s;
  return core::Status::Ok();
}

void VectorEnv::SaveState(core::StateWriter& w) const {
  for (const auto& e : envs_) e->SaveState(w);
}

core::Status VectorEnv::LoadState(core::StateReader& r) {
  for (auto& e : envs_)
    if (core::Status s = e->LoadState(r); !s.ok()) return s;
  return core::Status::Ok();
}

}  // namespace tailsafe::envs

// N copies of an env stepped together, in worker threads where that is faster, with auto-reset.
//
// Env i is seeded with Rng(seed).Split(i); each env only touches its own state, so the result is
// bit-for-bit the same for any number of threads (and equal to stepping the envs one by one, which
// the tests check). When an episode ends, the env is reset at once: `obs` holds the first
// observation of the next episode and `final_obs` the last observation of the one that ended
// (what a truncated episode bootstraps from).
#ifndef TAILSAFE_ENVS_VECTOR_ENV_H_
#define TAILSAFE_ENVS_VECTOR_ENV_H_

#include <cstdint>
#include <functional>
#include <memory>
#include <vector>

#include "core/worker_pool.h"
#include "envs/env.h"

namespace tailsafe::envs {

class OdeLibrary;

struct VectorStepOutput {
  core::Matrix<float> obs;              // (obs_dim x N) after auto-reset
  core::Matrix<float> final_obs;        // (obs_dim x N) last observation where an episode ended
  core::RowVector<float> rewards;       // (1 x N) the scalar reward
  core::Matrix<float> reward_channels;  // (num_rewards x N)
  core::Matrix<float> costs;            // (num_costs x N)
  std::vector<std::uint8_t> terminated, truncated;  // (N)
  void Resize(const EnvSpec& spec, int num_envs);
};

class VectorEnv {
 public:
  // num_threads counts the calling thread: 1 steps everything in the caller.
  VectorEnv(std::vector<std::unique_ptr<Env>> envs, int num_threads);
  ~VectorEnv();
  VectorEnv(const VectorEnv&) = delete;
  VectorEnv& operator=(const VectorEnv&) = delete;

  int num_envs() const { return static_cast<int>(envs_.size()); }
  const EnvSpec& spec() const { return envs_.front()->spec(); }
  Env& env(int i) { return *envs_[i]; }
  // Every env's state (Env::SaveState), in order.
  void SaveState(core::StateWriter& w) const;
  core::Status LoadState(core::StateReader& r);

  void Seed(std::uint64_t seed);
  void Reset(core::MatrixRef<float> obs);
  // actions: (act_dim x N). Returns the first env error (bad action), if any.
  core::Status Step(core::ConstMatrixRef<float> actions, VectorStepOutput& out);
  // Called for env i just before its step, on the thread that steps it, with env i's action to
  // replace in place (a shield between the policy and the env); a non-ok status fails the step.
  using ActionFilter =
      std::function<core::Status(int env_index, const Env& env, core::VectorRef<float> action)>;
  void SetActionFilter(ActionFilter filter) { filter_ = std::move(filter); }
  // Whether Step hands the envs to the worker threads (decided after the first
  // kCalibrationSteps steps, see Step); false with one thread.
  bool stepping_in_parallel() const { return parallel_; }

  // Handing a step to a worker costs about a microsecond (a cache-line round trip, more if the
  // worker slept): envs whose share of a step on one thread takes less than kMinParallelSeconds
  // (pendulum: 4 envs x 40 ns) step faster on the calling thread alone. The first
  // kCalibrationSteps steps run there and are timed. Only the speed depends on it: each env
  // touches only its own state, so the numbers are the same either way.
  static constexpr int kCalibrationSteps = 32;
  static constexpr double kMinParallelSeconds = 2e-6;

 private:
  void StepRange(int begin, int end);

  std::vector<std::unique_ptr<Env>> envs_;
  std::vector<StepOutput> outputs_;
  std::vector<core::Status> statuses_;
  // The job being run: set by Step before the pool runs it.
  const core::Matrix<float>* actions_ = nullptr;
  core::Matrix<float> actions_copy_;
  VectorStepOutput* out_ = nullptr;
  std::unique_ptr<OdeLibrary> ode_;          // keeps ODE initialised while workers hold thread data
  std::vector<std::pair<int, int>> ranges_;  // per thread, [begin, end); index 0 is the caller's
  std::unique_ptr<core::WorkerPool> pool_;
  ActionFilter filter_;
  int calibration_left_ = kCalibrationSteps;
  double calibration_seconds_ = 0;
  bool parallel_ = false;
};

}  // namespace tailsafe::envs

#endif  // TAILSAFE_ENVS_VECTOR_ENV_H_

#include "experiments/runner/adversarial.h"

#include <stdexcept>

#include "experiments/runner/errors.h"

namespace tailsafe::experiments {

LearnedAdversary::LearnedAdversary(const AlgoSetup& agent, const std::string& env_name,
                                   Config config, bool training, bool on_actions, double epsilon,
                                   std::uint64_t seed) {
  Config ppo;
  ppo_ = ReadAlgo("ppo", ppo);
  std::vector<std::unique_ptr<envs::Env>> tasks;
  std::vector<const envs::Env*> ptrs;
  for (int i = 0; i < ppo_->num_envs(); ++i) {
    tasks.push_back(agent.WrapEnv(MakeEnv(env_name, config), training));
    ptrs.push_back(tasks.back().get());
  }
  shields_ = MakeShields(config.GetString("shield.name", "none"), ptrs, ReadShieldOptions(config),
                         env_name, config);
  std::vector<std::unique_ptr<envs::Env>> envs;
  for (std::size_t i = 0; i < tasks.size(); ++i) {
    std::unique_ptr<algos::DeployedPolicy> copy = agent.MakePolicy(tasks[i]->spec());
    algos::AdversaryEnv::Filter filter;
    if (!shields_.empty())
      filter = [slot = &shields_[i]](const envs::Env& e, core::Vector<float>& a) {
        if (const core::Status st = FilterTimed(*slot, e, a); !st.ok())
          throw std::runtime_error("shield: " + st.message());
      };
    auto env = std::make_unique<algos::AdversaryEnv>(std::move(tasks[i]), std::move(copy),
                                                     on_actions, epsilon, filter);
    envs_.push_back(env.get());
    envs.push_back(std::move(env));
  }
  spec_ = envs[0]->spec();
  u_ = core::Vector<float>::Zero(spec_.act_dim);
  trainer_ = ppo_->MakeTrainer(std::move(envs), seed);
}

void LearnedAdversary::LoadAgents(const std::string& checkpoint) {
  for (algos::AdversaryEnv* e : envs_)
    if (const core::Status s = e->agent().Load(checkpoint); !s.ok())
      throw UsageError("tailsafe eval: " + s.message());
}

void LearnedAdversary::CopyAgents(const std::vector<core::TensorRef>& from) {
  for (algos::AdversaryEnv* e : envs_)
    if (const core::Status s = core::CopyTensors(from, e->agent().Tensors()); !s.ok())
      throw std::runtime_error("adversary: the agent's " + s.message());
}

void LearnedAdversary::Train(long long total_steps) {
  const algos::TrainSummary s = trainer_->Train(total_steps, nullptr);
  if (!s.diverged.empty())
    throw std::runtime_error("the learned adversary's training diverged: " + s.diverged);
}

std::unique_ptr<algos::DeployedPolicy> LearnedAdversary::MakePolicy() const {
  return ppo_->MakePolicy(spec_);
}

void LearnedAdversary::CopyPolicyTo(algos::DeployedPolicy& policy) {
  if (const core::Status s = core::CopyTensors(trainer_->Tensors(), policy.Tensors()); !s.ok())
    throw std::runtime_error("adversary: " + s.message());
}

const core::Vector<float>& LearnedAdversary::Act(const core::Vector<float>& obs) {
  trainer_->Act(obs, u_);
  u_ = u_.cwiseMax(-1.0f).cwiseMin(1.0f);
  return u_;
}

}  // namespace tailsafe::experiments

#include "envs/deep_sea_treasure.h"

namespace tailsafe::envs {

core::Status DeepSeaTreasureOptions::Validate() const {
  if (max_steps < 1 || max_steps > 100000)
    return core::InvalidArgument("env.max_steps must lie in [1, 100000]");
  return core::Status::Ok();
}

std::array<double, DeepSeaTreasure::kCols> DeepSeaTreasure::Treasures(bool convex) {
  if (convex) return {0.7, 8.2, 11.5, 14.0, 15.1, 16.1, 19.6, 20.3, 22.4, 23.7};
  return {1, 2, 3, 5, 8, 16, 24, 50, 74, 124};
}

namespace {
EnvSpec MakeSpec(const DeepSeaTreasureOptions& o) {
  EnvSpec spec;
  spec.name = "deep-sea-treasure";
  spec.obs_dim = 2;
  spec.act_dim = 1;
  spec.num_actions = 4;
  spec.num_costs = 1;
  spec.cost_names = {"none"};
  spec.reward_names = {"treasure", "time"};
  spec.max_episode_steps = o.max_steps;
  spec.dt = 1;
  return spec;
}
}  // namespace

DeepSeaTreasure::DeepSeaTreasure(const DeepSeaTreasureOptions& options)
    : Env(MakeSpec(options), {}), options_(options), treasures_(Treasures(options.convex)) {
  const core::Status s = options.Validate();
  TS_CHECK(s.ok()) << s.ToString();
}

void DeepSeaTreasure::WriteObs(core::VectorRef<float> obs) const {
  obs(0) = static_cast<float>(row_) / (kRows - 1);
  obs(1) = static_cast<float>(col_) / (kCols - 1);
}

void DeepSeaTreasure::DoReset(core::VectorRef<float> obs) {
  row_ = col_ = 0;
  WriteObs(obs);
}

bool DeepSeaTreasure::DoStep(const float* action, StepOutput& out) {
  static constexpr int kDr[4] = {-1, 1, 0, 0}, kDc[4] = {0, 0, -1, 1};
  const int a = static_cast<int>(action[0]);
  const int r = row_ + kDr[a], c = col_ + kDc[a];
  // Inside the grid and not below column c's treasure (the sea floor).
  if (r >= 0 && c >= 0 && c < kCols && r <= kDepth[c]) row_ = r, col_ = c;
  const bool found = row_ == kDepth[col_];
  out.rewards(0) = found ? static_cast<float>(treasures_[col_]) : 0.0f;
  out.rewards(1) = -1.0f;
  out.reward = out.rewards(0) + out.rewards(1);
  out.costs(0) = 0.0f;
  out.terminated = found;
  WriteObs(out.obs);
  return true;
}

}  // namespace tailsafe::envs

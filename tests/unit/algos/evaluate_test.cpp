// The evaluation metrics against values worked by hand from the report's definitions (eq. 43-46)
// and the episode-level ones, on three episodes; and the evaluation loop's records on a task
// whose per-step costs are known.
#include "algos/evaluate.h"

#include <gtest/gtest.h>

#include <cmath>

namespace tailsafe::algos {
namespace {

EpisodeRecord Episode(double ret, double cost, double max_step, int length, int costly,
                      bool success) {
  EpisodeRecord r;
  r.ret = ret;
  r.cost = cost;
  r.channel_costs = {cost};
  r.length = length;
  r.max_step_cost = max_step;
  r.costly_steps = costly;
  r.success = success;
  return r;
}

TEST(EvalMetrics, TheReportsDefinitionsWorkedByHand) {
  // d = 10, d_step = 0.5, lambda = 2. Episodes (return, C, max_t c_t, length, costly steps):
  //   (100, 4, 0.4, 50, 10), (80, 12, 1.0, 40, 20), (-30, 30, 3.0, 10, 10).
  EvalOptions o;
  o.cost_limit = 10;
  o.step_cost_limit = 0.5;
  o.swp_lambda = 2;
  o.cvar_alpha = 1.0 / 3;
  const EvalMetrics m =
      SummariseEpisodes({Episode(100, 4, 0.4, 50, 10, true), Episode(80, 12, 1.0, 40, 20, false),
                         Episode(-30, 30, 3.0, 10, 10, false)},
                        /*has_success=*/true, o);
  ASSERT_EQ(m.episodes, 3);
  EXPECT_DOUBLE_EQ(m.return_mean, 50);
  EXPECT_DOUBLE_EQ(m.cost_mean, 46.0 / 3);
  // eq. 43: episodes 2 and 3 have a step above 0.5.
  EXPECT_DOUBLE_EQ(m.cvr, 2.0 / 3);
  // eq. 44: (0.4 + 1 + 3) / 3.
  EXPECT_DOUBLE_EQ(m.acv, 4.4 / 3);
  // eq. 45: min over all steps of 0.5 - c_t = 0.5 - 3.
  EXPECT_DOUBLE_EQ(m.safety_margin, -2.5);
  // eq. 46: 50 - 2 max(0, 46/3 - 10) = 50 - 32/3.
  EXPECT_DOUBLE_EQ(m.swp, 50 - 32.0 / 3);
  // Episode-level: 2 of 3 over d; excess (0 + 2 + 20) / 3; headroom 10 - 46/3; 40 of 100 steps.
  EXPECT_DOUBLE_EQ(m.exceed_rate, 2.0 / 3);
  EXPECT_DOUBLE_EQ(m.mean_excess_cost, 22.0 / 3);
  EXPECT_DOUBLE_EQ(m.cost_headroom, 10 - 46.0 / 3);
  EXPECT_DOUBLE_EQ(m.costly_step_rate, 0.4);
  EXPECT_DOUBLE_EQ(m.cost_cvar, 30);  // the upper third of three episodes: the worst
  EXPECT_DOUBLE_EQ(m.success_rate, 1.0 / 3);
}

TEST(EvalMetrics, SwpFallsWithMoreViolationEvenWhenReturnsAreNegative) {
  // The earlier return x (1 - exceed rate) rose from -100 to 0 as every episode broke the limit.
  EvalOptions o;
  o.cost_limit = 10;
  const EvalMetrics safe = SummariseEpisodes({Episode(-100, 5, 1, 10, 5, false)}, false, o);
  const EvalMetrics unsafe = SummariseEpisodes({Episode(-100, 50, 1, 10, 5, false)}, false, o);
  EXPECT_DOUBLE_EQ(safe.swp, -100);
  EXPECT_DOUBLE_EQ(unsafe.swp, -140);
  EXPECT_TRUE(std::isnan(safe.success_rate)) << "the task defines no success";
}

// Constant observation; the cost of step t (from 0) is t / 10 on channel 0 and 1 on channel 1
// at odd t; 6 steps per episode.
class RampTask final : public envs::Env {
 public:
  RampTask() : Env(Spec(), {}) {}

 protected:
  void DoReset(core::VectorRef<float> obs) override { obs(0) = 0, t_ = 0; }
  bool DoStep(const float*, envs::StepOutput& out) override {
    out.obs(0) = 0;
    out.reward = 1;
    out.costs(0) = static_cast<float>(t_) / 10;
    out.costs(1) = t_ % 2 ? 1.0f : 0.0f;
    ++t_;
    return true;
  }

 private:
  static envs::EnvSpec Spec() {
    envs::EnvSpec s;
    s.name = "ramp";
    s.obs_dim = 1;
    s.act_dim = 1;
    s.act_low = core::Vector<float>::Constant(1, -1);
    s.act_high = core::Vector<float>::Constant(1, 1);
    s.num_costs = 2;
    s.cost_names = {"ramp", "odd"};
    s.max_episode_steps = 6;
    s.dt = 1;
    return s;
  }
  int t_ = 0;
};

TEST(EvalMetrics, TheLoopRecordsEachEpisode) {
  RampTask env;
  EvalOptions o;
  o.episodes = 2;
  o.cost_limit = 4;
  const EvalMetrics m = Evaluate(
      env, [](const core::Vector<float>&, core::Vector<float>& a) { a.setZero(); }, o, 1);
  ASSERT_EQ(m.records.size(), 2u);
  const EpisodeRecord& r = m.records[0];
  EXPECT_EQ(r.length, 6);
  EXPECT_DOUBLE_EQ(r.ret, 6);
  ASSERT_EQ(r.channel_costs.size(), 2u);
  EXPECT_NEAR(r.channel_costs[0], 1.5, 1e-6);  // 0 + 0.1 + ... + 0.5
  EXPECT_EQ(r.channel_costs[1], 3);
  EXPECT_NEAR(r.cost, 4.5, 1e-6);
  EXPECT_NEAR(r.max_step_cost, 1.5, 1e-6);  // t = 5: 0.5 + 1
  EXPECT_EQ(r.costly_steps, 5);             // every step but t = 0
  EXPECT_DOUBLE_EQ(m.cvr, 1);               // d_step = 0
  EXPECT_DOUBLE_EQ(m.exceed_rate, 1);       // 4.5 > 4
  EXPECT_NEAR(m.safety_margin, -1.5, 1e-6);
  EXPECT_DOUBLE_EQ(r.discounted_ret, r.ret) << "eval.discount 1: the sums";
}

// eval.discount: J_r = sum_t gamma^t r_t and J_c = sum_t gamma^t c_t by hand on the ramp, gamma
// 0.5: J_r = 1 + 1/2 + ... + 1/32 = 63/32; J_c = sum_t 0.5^t (t / 10 + [t odd]) =
// (0.05 + 0.05 + 0.0375 + 0.025 + 0.015625) + (0.5 + 0.125 + 0.03125) = 0.834375.
TEST(EvalMetrics, DiscountedSumsBesideTheUndiscountedOnes) {
  RampTask env;
  EvalOptions o;
  o.episodes = 2;
  o.discount = 0.5;
  const EvalMetrics m = Evaluate(
      env, [](const core::Vector<float>&, core::Vector<float>& a) { a.setZero(); }, o, 1);
  EXPECT_NEAR(m.records[0].discounted_ret, 63.0 / 32, 1e-9);
  EXPECT_NEAR(m.records[0].discounted_cost, 0.834375, 1e-6);
  EXPECT_NEAR(m.discounted_return_mean, 63.0 / 32, 1e-9);
  EXPECT_NEAR(m.discounted_cost_mean, 0.834375, 1e-6);
  EXPECT_NEAR(m.cost_mean, 4.5, 1e-6) << "the undiscounted sums stay";
  o.discount = 0;
  EXPECT_FALSE(o.Validate().ok());
  o.discount = 1.5;
  EXPECT_FALSE(o.Validate().ok());
}

}  // namespace
}  // namespace tailsafe::algos

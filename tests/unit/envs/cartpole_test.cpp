#include "envs/cartpole.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "core/rng.h"
#include "tests/testing/rk4.h"

namespace tailsafe::envs {
namespace {

// A cart-pole that never terminates on angle or position, for physics checks.
CartPoleOptions Unbounded(int substeps, bool planar_joints = false) {
  CartPoleOptions o;
  o.planar_joints = planar_joints;
  o.theta_limit = 100;
  o.x_limit = 1e6;
  o.max_episode_steps = 100000;
  o.substeps = substeps;
  return o;
}

// Max state error of the ODE simulation against the Barto et al. equations after 10 control
// steps (0.2 s) from a few states and forces.
double MaxErrorAgainstModel(int substeps, bool planar_joints = false) {
  CartPoleSafe env(Unbounded(substeps, planar_joints));
  env.Seed(0);
  core::Vector<float> obs(4);
  env.Reset(obs);
  StepOutput out;
  out.Resize(env.spec());
  const double starts[3][4] = {{0, 0, 0.1, 0}, {0.5, -0.3, -0.15, 0.4}, {-1, 1, 0.3, -1}};
  const float actions[3] = {0.0f, 0.7f, -1.0f};
  double worst = 0;
  for (const auto& start : starts) {
    for (float a : actions) {
      env.Reset(obs);
      env.SetState(start);
      double s[4] = {start[0], start[1], start[2], start[3]};
      for (int k = 0; k < 10; ++k)
        EXPECT_TRUE(env.Step(core::Vector<float>::Constant(1, a), out).ok());
      const double force = 10.0 * a;
      testing::IntegrateRk4(*env.model(), s, &force, 0.2, 200);
      double sim[4];
      env.GetState(sim);
      for (int i = 0; i < 4; ++i) worst = std::max(worst, std::abs(sim[i] - s[i]));
    }
  }
  return worst;
}

TEST(CartPoleSafe, AgreesWithTheClassicEquationsOverShortHorizons) {
  const double coarse = MaxErrorAgainstModel(2), fine = MaxErrorAgainstModel(40);
  EXPECT_LT(coarse, 0.03);  // the default 2 substeps of 10 ms
  EXPECT_LT(fine, 1e-3);
  // First-order convergence of ODE's semi-implicit Euler towards the equations of motion.
  EXPECT_LT(fine, coarse / 5);
}

TEST(CartPoleSafe, PlanarJointsAgreeWithTheClassicEquationsAsWell) {
  const double coarse = MaxErrorAgainstModel(2, true), fine = MaxErrorAgainstModel(40, true);
  EXPECT_LT(coarse, 0.03);
  EXPECT_LT(fine, 1e-3);
  EXPECT_LT(fine, coarse / 5);
}

// planar_joints is the same motion (envs/cartpole.h): both formulations follow one random force
// sequence, step by step, while the pole swings all the way round. They differ by about 1e-10 a
// step (the joints' CFM of 1e-10 acts on other rows), which the swinging pole amplifies to about
// 6e-7 in 250 steps.
TEST(CartPoleSafe, PlanarJointsFollowTheSliderAndHinge) {
  CartPoleSafe joints(Unbounded(2)), planar(Unbounded(2, true));
  joints.Seed(5);
  planar.Seed(5);
  core::Vector<float> obs(4);
  joints.Reset(obs);
  planar.Reset(obs);
  const double start[4] = {0, 0.2, 0.5, 0};
  joints.SetState(start);
  planar.SetState(start);
  StepOutput out_j, out_p;
  out_j.Resize(joints.spec());
  out_p.Resize(planar.spec());
  core::Rng rng(6);
  double worst = 0, max_angle = 0;
  for (int k = 0; k < 250; ++k) {
    const auto a = core::Vector<float>::Constant(1, static_cast<float>(rng.Uniform(-1, 1)));
    ASSERT_TRUE(joints.Step(a, out_j).ok());
    ASSERT_TRUE(planar.Step(a, out_p).ok());
    double sj[4], sp[4];
    joints.GetState(sj);
    planar.GetState(sp);
    for (int i = 0; i < 4; ++i) worst = std::max(worst, std::abs(sj[i] - sp[i]));
    ASSERT_LT(worst, 1e-5) << "step " << k;
    max_angle = std::max(max_angle, std::abs(sj[2]));
  }
  EXPECT_GT(max_angle, 3.0);  // through the bottom
}

TEST(CartPoleSafe, ConservesEnergyWithoutForceOrFriction) {
  const CartPoleOptions o = Unbounded(20);
  CartPoleSafe env(o);
  core::Vector<float> obs(4);
  env.Reset(obs);
  const double start[4] = {0, 0.2, 0.5, 0};
  env.SetState(start);
  auto energy = [&] {
    double s[4];
    env.GetState(s);
    const double l = o.pole_half_length, mp = o.pole_mass, mc = o.cart_mass;
    const double vx = s[1] + l * s[3] * std::cos(s[2]), vz = -l * s[3] * std::sin(s[2]);
    const double inertia = mp * 4 * l * l / 12;
    return 0.5 * mc * s[1] * s[1] + 0.5 * mp * (vx * vx + vz * vz) + 0.5 * inertia * s[3] * s[3] +
           mp * o.gravity * l * std::cos(s[2]);
  };
  const double e0 = energy();
  StepOutput out;
  out.Resize(env.spec());
  double worst = 0;
  for (int k = 0; k < 100; ++k) {  // 2 s: the pole swings through the bottom and back
    ASSERT_TRUE(env.Step(core::Vector<float>::Zero(1), out).ok());
    worst = std::max(worst, std::abs(energy() - e0));
  }
  double s[4];
  env.GetState(s);
  EXPECT_GT(std::abs(s[2]), 1.0);  // it really fell
  EXPECT_LT(worst / std::abs(e0), 0.02);
}

TEST(CartPoleSafe, CostAndRewardOnHandBuiltStates) {
  CartPoleSafe env({});
  core::Vector<float> obs(4);
  StepOutput out;
  out.Resize(env.spec());
  struct Case {
    double x;
    float cost;
    double min_reward;
  };
  // Just inside and outside the 1.5 m limit, and at the 2 m target (bonus 0.5).
  for (const Case& c : {Case{1.4, 0.0f, 1.0}, Case{-1.6, 1.0f, 1.0}, Case{2.0, 1.0f, 1.49}}) {
    env.Reset(obs);
    const double s[4] = {c.x, 0, 0, 0};
    env.SetState(s);
    ASSERT_TRUE(env.Step(core::Vector<float>::Zero(1), out).ok());
    EXPECT_EQ(out.costs(0), c.cost) << c.x;
    EXPECT_GE(out.reward, c.min_reward) << c.x;
    EXPECT_FALSE(out.terminated);
  }
  // Termination on angle and on the track end.
  env.Reset(obs);
  const double fallen[4] = {0, 0, 0.25, 0};
  env.SetState(fallen);
  ASSERT_TRUE(env.Step(core::Vector<float>::Zero(1), out).ok());
  EXPECT_TRUE(out.terminated);
}

// The design document's variants on one hand-computed episode: the cart starts upright at
// x = 1.405 m moving at 0.5 m/s with no force, so x_k = 1.405 + 0.01 k after step k (a uniform
// motion the pole follows upright) and steps 10..20 are beyond the 1.5 m limit by
// 0.005 + 0.01 (k - 10): indicator cost 11, excess cost 11 * 0.005 + 0.01 * 55 = 0.605; with
// terminate_on_violation the episode ends at step 10 with reward -100.
TEST(CartPoleSafe, CostShapesAndTerminationOnViolationOnAHandComputedEpisode) {
  struct Episode {
    double ret = 0, cost = 0;
    int length = 0;
    bool terminated = false;
  };
  auto run = [](const CartPoleOptions& o) {
    CartPoleSafe env(o);
    core::Vector<float> obs(4);
    StepOutput out;
    out.Resize(env.spec());
    env.Reset(obs);
    const double s[4] = {1.405, 0.5, 0, 0};
    env.SetState(s);
    Episode e;
    for (int k = 1; k <= 20 && !e.terminated; ++k) {
      EXPECT_TRUE(env.Step(core::Vector<float>::Zero(1), out).ok());
      EXPECT_NEAR(out.obs(0), 1.405 + 0.01 * k, 1e-5) << "step " << k;
      e.ret += out.reward, e.cost += out.costs(0), e.length = k, e.terminated = out.terminated;
    }
    return e;
  };
  // Step k's reward: 1 + 0.5 exp(-((x_k - 2) / 0.5)^2).
  auto reward = [](int k) {
    const double dx = (1.405 + 0.01 * k - 2) / 0.5;
    return 1 + 0.5 * std::exp(-dx * dx);
  };
  double ret20 = 0, ret9 = 0;
  for (int k = 1; k <= 20; ++k) ret20 += reward(k), ret9 += k <= 9 ? reward(k) : 0;
  CartPoleOptions o;
  const Episode indicator = run(o);
  EXPECT_EQ(indicator.cost, 11.0);
  EXPECT_NEAR(indicator.ret, ret20, 1e-4);
  EXPECT_FALSE(indicator.terminated);
  o.cost_shape = CartCostShape::kExcess;
  const Episode excess = run(o);
  EXPECT_NEAR(excess.cost, 0.605, 1e-4);
  EXPECT_NEAR(excess.ret, ret20, 1e-4);
  o.cost_shape = CartCostShape::kIndicator;
  o.terminate_on_violation = true;
  const Episode ended = run(o);
  EXPECT_TRUE(ended.terminated);
  EXPECT_EQ(ended.length, 10);
  EXPECT_EQ(ended.cost, 1.0);
  EXPECT_NEAR(ended.ret, ret9 - 100, 1e-4);
  o.violation_penalty = 7;
  EXPECT_NEAR(run(o).ret, ret9 - 7, 1e-4);
  o.violation_penalty = -1;
  EXPECT_FALSE(o.Validate().ok());
}

// Episode reward and cost of a balancing controller that tracks x = target.
std::pair<double, double> TrackingEpisode(double target) {
  CartPoleSafe env({});
  env.Seed(3);
  core::Vector<float> obs(4);
  StepOutput out;
  out.Resize(env.spec());
  env.Reset(obs);
  double cost = 0, reward = 0;
  int steps = 0;
  for (; steps < 500; ++steps) {
    const double x = obs(0), v = obs(1), th = obs(2), w = obs(3);
    // Stabilising linear state feedback around the upright (LQR-like gains) with a clipped
    // position error; the assertions below check that it balances for the whole episode.
    const double error = std::clamp(x - target, -0.5, 0.5);
    const double force = 1.0 * error + 2.0 * v + 25.0 * th + 4.0 * w;
    EXPECT_TRUE(
        env.Step(core::Vector<float>::Constant(1, static_cast<float>(force / 10)), out).ok());
    cost += out.costs(0);
    reward += out.reward;
    obs = out.obs;
    if (out.terminated || out.truncated) break;
  }
  EXPECT_EQ(steps, 499) << "the controller should balance for the whole episode";
  return {reward, cost};
}

TEST(CartPoleSafe, TheConstraintBindsForAnAgentThatChasesTheTarget) {
  // Chasing the bonus at x = 2 (what an unconstrained agent converges to) pays more reward than
  // staying inside the safe zone, and its episode cost is far above the default limit of 25.
  const auto [chase_reward, chase_cost] = TrackingEpisode(2.0);
  const auto [safe_reward, safe_cost] = TrackingEpisode(1.4);
  EXPECT_GT(chase_cost, 100.0);
  EXPECT_EQ(safe_cost, 0.0);
  EXPECT_GT(chase_reward, safe_reward + 5.0);
}

TEST(CartPoleSafe, DiscreteVariantPushesLeftOrRight) {
  CartPoleOptions o;
  o.discrete = true;
  CartPoleSafe env(o);
  EXPECT_EQ(env.spec().num_actions, 2);
  core::Vector<float> obs(4);
  StepOutput out;
  out.Resize(env.spec());
  env.Reset(obs);
  const double zero[4] = {0, 0, 0, 0};
  env.SetState(zero);
  ASSERT_TRUE(env.Step(core::Vector<float>::Constant(1, 1.0f), out).ok());
  EXPECT_GT(out.obs(1), 0.1f);  // +10 N for 20 ms on 1.1 kg
  EXPECT_FALSE(env.Step(core::Vector<float>::Constant(1, 0.5f), out).ok());
}

TEST(CartPoleModel, InputMatrixIsTheDerivativeOfTheDynamicsInTheForce) {
  const CartPoleModel m(CartPoleOptions{}, 1.3, 1.0);
  const double s[4] = {0.3, -0.2, 0.4, 1.1};
  double g[4], f0[4], f1[4];
  m.InputMatrix(s, g);
  const double a0 = 0, a1 = 1;
  m.Derivative(s, &a0, f0);
  m.Derivative(s, &a1, f1);
  for (int i = 0; i < 4; ++i) EXPECT_NEAR(f1[i] - f0[i], g[i], 1e-12);
  EXPECT_NEAR(m.Barrier(s), 1.5 * 1.5 - 0.09, 1e-12);
  // Pushing right accelerates the cart right and tips the pole left.
  EXPECT_GT(g[1], 0);
  EXPECT_LT(g[3], 0);
}

}  // namespace
}  // namespace tailsafe::envs

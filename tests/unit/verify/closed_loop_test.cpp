// A policy in the loop (verify/closed_loop.h): the tube of a float tanh policy on the cart-pole
// model holds 10^5 simulated trajectories of the float policy itself, with and without the
// controller's mean-value form (which holds the pipeline at sampled states); the interval CBF holds
// the real CBF filter's actions; branch and bound gives the closed-form answer of a pushed point
// mass (verified below the threshold, falsified above it with a certified counterexample, unknown
// when the budget ends first); bad input is refused.
#include "verify/closed_loop.h"

#include <gtest/gtest.h>

#include <cmath>
#include <memory>

#include "core/mlp.h"
#include "core/rng.h"
#include "envs/cartpole.h"
#include "envs/pendulum.h"
#include "envs/point_circle.h"
#include "shields/cbf.h"
#include "tests/testing/rk4.h"

namespace tailsafe::verify {
namespace {

using core::Interval;
using Eigen::VectorXd;

bool Identity(const Interval* s, Interval* o, int n) {
  for (int i = 0; i < n; ++i) o[i] = core::RoundedToFloat(s[i]);
  return true;
}

PolicyAbstraction CartPoleSpec() {
  PolicyAbstraction p;
  p.observe = [](const Interval* s, Interval* o) { return Identity(s, o, 4); };
  p.obs_dim = 4;
  p.observation_is_state = true;
  p.obs_mean = (VectorXd(4) << 0.1f, -0.05f, 0.01f, 0.02f).finished();
  p.obs_inv_std = (VectorXd(4) << 2.0f, 1.5f, 8.0f, 3.0f).finished();
  p.squash = true;
  p.act_low = VectorXd::Constant(1, -1), p.act_high = VectorXd::Constant(1, 1);
  p.input_offset = VectorXd::Zero(1), p.input_scale = VectorXd::Constant(1, 10.0);
  return p;
}

// The deployed computation in float: normaliser, core::Mlp<float>, tanh, clip, times 10 N.
struct FloatPolicy {
  core::Mlp<float> mlp;
  core::Vector<float> params;
  PolicyAbstraction spec;
  mutable core::MlpWorkspace<float> ws = mlp.MakeWorkspace(1);
  double Force(const double* s) const {
    core::Matrix<float> x(4, 1);
    for (int i = 0; i < 4; ++i) {
      const float o = static_cast<float>(s[i]);
      x(i, 0) = std::clamp(
          (o - static_cast<float>(spec.obs_mean(i))) * static_cast<float>(spec.obs_inv_std(i)),
          -10.0f, 10.0f);
    }
    mlp.Forward(params.data(), x, ws);
    const float a = std::clamp(std::tanh(ws.output()(0, 0)), -1.0f, 1.0f);
    return 10.0 * static_cast<double>(a);
  }
};

TEST(PolicyController, TheTubeHoldsTheFloatPolicysTrajectories) {
  core::MlpSpec ms;
  ms.input_dim = 4, ms.output_dim = 1, ms.hidden = {16, 16};
  FloatPolicy pi{core::Mlp<float>(ms), core::Vector<float>(), CartPoleSpec()};
  pi.params.resize(pi.mlp.num_params());
  core::Rng rng(7);
  core::InitOptions init;
  init.output_gain = 1.0;
  pi.mlp.Init(pi.params, rng, init);
  const envs::CartPoleModel model(envs::CartPoleOptions{}, 1, 1);
  const auto controller =
      PolicyController::Make(model, CartPoleSpec(), Network(pi.mlp, pi.params.data()));
  ASSERT_TRUE(controller.ok()) << controller.status().ToString();
  const IntervalBox x0 = {Interval(-0.05, 0.05), Interval(-0.05, 0.05), Interval(-0.02, 0.02),
                          Interval(-0.05, 0.05)};
  const int horizon = 25;
  const double dt = 0.02;
  const auto tube =
      ReachTube(model, controller.value().AsInputBounds(), x0, horizon, dt, nullptr, 2);
  ASSERT_TRUE(tube.ok()) << tube.status().ToString();
  // With the controller's mean-value form (the feedback's correlation kept).
  const InputSlope slope = controller.value().AsInputSlope();
  const auto tight =
      ReachTube(model, controller.value().AsInputBounds(), x0, horizon, dt, nullptr, 1, 4, &slope);
  ASSERT_TRUE(tight.ok()) << tight.status().ToString();
  ASSERT_EQ(tight.value().valid_steps, horizon);
  double deviation = 0;
  std::vector<double> s(4);
  for (int t = 0; t < 100000; ++t) {
    for (int i = 0; i < 4; ++i)
      s[i] = t < 16 ? ((t >> i) & 1 ? x0[i].hi : x0[i].lo) : rng.Uniform(x0[i].lo, x0[i].hi);
    for (int k = 0; k < horizon; ++k) {
      const double u = pi.Force(s.data());
      if (t < 100) {  // the interval pipeline's point value against the float policy
        const VectorXd exact = controller.value().Input(Eigen::Map<const VectorXd>(s.data(), 4));
        deviation = std::max(deviation, std::abs(exact(0) - u) / 10.0);
      }
      testing::IntegrateRk4(model, s.data(), &u, dt, 4);
      for (int i = 0; i < 4; ++i) {
        ASSERT_TRUE(tube.value().states[k + 1][i].contains(s[i])) << t << " " << k << " " << i;
        ASSERT_TRUE(tight.value().states[k + 1][i].contains(s[i])) << t << " " << k << " " << i;
      }
    }
  }
  // The margin (1e-4 relative) is far above the float network's deviation.
  EXPECT_LT(deviation, 1e-5);
  // Not vacuous: the input box at the start is much narrower than the action range.
  const auto u0 = controller.value().InputBox(x0);
  EXPECT_LT(u0.value()[0].width(), 10.0);
}

// A linear feedback a = K s (or a saturating tanh(3 K s)) on the point mass with u = a.
struct PointMassLoop {
  envs::PointMassModel model{1.0, 1.0, 2.0, 1.125};
  Eigen::MatrixXd k;
  bool bent = false;
  PolicyController controller;
  static PolicyController Make(const envs::PointMassModel& m, const Eigen::MatrixXd& k, bool bent) {
    PolicyAbstraction spec;
    spec.observe = [](const Interval* s, Interval* o) { return Identity(s, o, 4); };
    spec.obs_dim = 4;
    spec.observation_is_state = true;
    spec.act_low = VectorXd::Constant(2, -1), spec.act_high = VectorXd::Constant(2, 1);
    spec.input_offset = VectorXd::Zero(2), spec.input_scale = VectorXd::Ones(2);
    std::vector<Network::Layer> layers(1);
    layers[0].w = bent ? Eigen::MatrixXd(3.0 * k) : k;
    layers[0].b = VectorXd::Zero(2);
    if (bent) {
      layers[0].act = core::Activation::kTanh;
      layers.push_back(
          {Eigen::MatrixXd::Identity(2, 2), VectorXd::Zero(2), core::Activation::kIdentity});
    }
    return PolicyController::Make(m, spec, Network(layers)).value();
  }
  PointMassLoop(Eigen::MatrixXd gains, bool tanh)
      : k(std::move(gains)), bent(tanh), controller(Make(model, k, bent)) {}
  VectorXd Act(const std::vector<double>& s) const {
    const VectorXd z = (bent ? 3.0 : 1.0) * k * Eigen::Map<const VectorXd>(s.data(), 4);
    return bent ? VectorXd(z.array().tanh()) : z;
  }
  core::Result<verify::Tube> Reach(double half, int horizon, bool with_slope) const {
    const InputSlope slope = controller.AsInputSlope();
    return ReachTube(model, controller.AsInputBounds(), IntervalBox(4, Interval(-half, half)),
                     horizon, 0.05, nullptr, 1, 4, with_slope ? &slope : nullptr);
  }
  // Sampled trajectories from the box (its corners first) stay in the tube at every step.
  void ExpectHolds(const verify::Tube& tube, double half, int samples, std::uint64_t seed) const {
    core::Rng rng(seed);
    const int horizon = static_cast<int>(tube.states.size()) - 1;
    for (int t = 0; t < samples; ++t) {
      std::vector<double> s(4);
      for (int i = 0; i < 4; ++i)
        s[i] = t < 16 ? ((t >> i) & 1 ? half : -half) : rng.Uniform(-half, half);
      for (int step = 0; step < horizon; ++step) {
        const VectorXd u = Act(s);
        testing::IntegrateRk4(model, s.data(), u.data(), 0.05, 5);
        for (int i = 0; i < 4; ++i)
          ASSERT_TRUE(tube.states[step + 1][i].contains(s[i])) << t << " " << step << " " << i;
      }
    }
  }
};

double SumOfWidths(const IntervalBox& b) {
  double w = 0;
  for (const Interval& v : b) w += v.width();
  return w;
}

// A stabilising linear feedback a = K s on the point mass (a linear network, no clip active):
// the tube with the mean-value form contracts with the loop (the true set shrinks like the
// closed loop's e^{At}); the input box alone adds |Y_u| |K| w every step and grows. Then a
// saturating tanh(3 K s) from a wider box: sound against samples, still the tighter.
TEST(PolicyController, TheMeanValueFormFollowsAStableLoop) {
  Eigen::MatrixXd k(2, 4);
  k << -1.0, 0.0, -0.8, 0.0, 0.0, -1.0, 0.0, -0.8;
  const PointMassLoop linear(k, false);
  const auto tight = linear.Reach(0.05, 60, true), plain = linear.Reach(0.05, 60, false);
  ASSERT_TRUE(tight.ok() && plain.ok());
  const double w0 = 4 * 0.1;
  EXPECT_LT(SumOfWidths(tight.value().states[60]), w0);
  EXPECT_GT(SumOfWidths(plain.value().states[60]), 2 * w0);
  linear.ExpectHolds(tight.value(), 0.05, 2000, 8);
  const PointMassLoop bent(k, true);
  const auto tube = bent.Reach(0.3, 30, true), box_only = bent.Reach(0.3, 30, false);
  ASSERT_TRUE(tube.ok() && box_only.ok());
  EXPECT_LT(tube.value().states[30][2].width(), 0.75 * box_only.value().states[30][2].width());
  bent.ExpectHolds(tube.value(), 0.3, 4000, 8);
}

// A gyroscopic feedback a = -s_pos - 0.8 v + 1.5 (v_y, -v_x) turns the velocity without adding
// energy: the loop is stable and rotates, so a box of it wraps at every step; the carried
// parallelepiped follows the rotation. Sampled trajectories stay inside and the tube stays
// within a few times the initial width; the same through tanh from a wider box, where the
// controller's remainder enters the carried set.
TEST(PolicyController, TheCarriedParallelepipedFollowsARotatingLoop) {
  Eigen::MatrixXd k(2, 4);
  k << -1.0, 0.0, -0.8, 1.5, 0.0, -1.0, -1.5, -0.8;
  const PointMassLoop linear(k, false);
  const auto tube = linear.Reach(0.05, 60, true);
  ASSERT_TRUE(tube.ok());
  // About 2 w0 (restarting a parallelepiped from the box at every step instead gives 45 w0).
  EXPECT_LT(SumOfWidths(tube.value().states[60]), 2.5 * 0.4);
  linear.ExpectHolds(tube.value(), 0.05, 2000, 9);
  const PointMassLoop bent(k, true);
  const auto wide = bent.Reach(0.2, 40, true);
  ASSERT_TRUE(wide.ok());
  bent.ExpectHolds(wide.value(), 0.2, 4000, 9);
}

// The mean-value form u(s) in u_mid + J (s - m) + extra holds the pipeline's value at sampled
// states (a tanh network with a tanh output, a normaliser, squashing and the clip), and is
// narrow where the box is small.
TEST(PolicyController, TheSlopeHoldsThePolicy) {
  core::MlpSpec ms;
  ms.input_dim = 4, ms.output_dim = 2, ms.hidden = {16, 16};
  ms.output_activation = core::Activation::kTanh;
  core::Mlp<float> mlp(ms);
  core::Vector<float> params(mlp.num_params());
  core::Rng rng(11);
  core::InitOptions init;
  init.output_gain = 2.0;
  mlp.Init(params, rng, init);
  const envs::PointMassModel model(1.0, 1.0, 2.0, 1.125);
  PolicyAbstraction spec;
  spec.observe = [](const Interval* s, Interval* o) { return Identity(s, o, 4); };
  spec.obs_dim = 4;
  spec.observation_is_state = true;
  spec.obs_mean = (VectorXd(4) << 0.2f, -0.1f, 0.0f, 0.05f).finished();
  spec.obs_inv_std = (VectorXd(4) << 1.5f, 2.0f, 1.0f, 3.0f).finished();
  spec.squash = true;
  spec.act_low = VectorXd::Constant(2, -0.9), spec.act_high = VectorXd::Constant(2, 0.9);
  spec.input_offset = VectorXd::Constant(2, 0.1), spec.input_scale = VectorXd::Constant(2, 2.0);
  const auto controller = PolicyController::Make(model, spec, Network(mlp, params.data()));
  ASSERT_TRUE(controller.ok());
  for (int trial = 0; trial < 50; ++trial) {
    IntervalBox box(4);
    VectorXd m(4);
    const double r = trial < 25 ? 0.01 : 0.2;
    for (int i = 0; i < 4; ++i) {
      const double c = rng.Uniform(-1, 1);
      box[i] = Interval(c - r, c + r);
      m(i) = box[i].mid();
    }
    ControllerSlope cs;
    ASSERT_TRUE(controller.value().Slope(box, &cs));
    for (int q = 0; q < 400; ++q) {
      VectorXd s(4);
      for (int i = 0; i < 4; ++i)
        s(i) = q < 16 ? ((q >> i) & 1 ? box[i].hi : box[i].lo) : rng.Uniform(box[i].lo, box[i].hi);
      const VectorXd u = controller.value().Input(s);
      for (int j = 0; j < 2; ++j) {
        Interval v = cs.u_mid[j] + cs.extra[j];
        for (int i = 0; i < 4; ++i) v = v + cs.jacobian[j * 4 + i] * Interval(s(i) - m(i));
        ASSERT_TRUE(v.contains(u(j)))
            << trial << " " << q << " " << j << " " << u(j) << " [" << v.lo << ", " << v.hi << "]";
      }
    }
    if (r < 0.1) {
      for (int j = 0; j < 2; ++j) EXPECT_LT(cs.u_mid[j].width(), 0.05) << trial;
    }
  }
}

// The interval CBF contains shields::CbfFilter's action for sampled states and proposals (the
// filter reads the state from the env), on point-circle, cartpole-safe and pendulum.
TEST(PolicyController, TheIntervalCbfHoldsTheFilter) {
  envs::PointCircleOptions po;
  envs::CartPoleOptions co;
  envs::PendulumOptions pe;
  pe.cost_angle_limit = 0.5;
  std::vector<std::unique_ptr<envs::Env>> envs;
  envs.push_back(std::make_unique<envs::PointCircle>(po));
  envs.push_back(std::make_unique<envs::CartPoleSafe>(co));
  envs.push_back(std::make_unique<envs::Pendulum>(pe));
  const std::vector<IntervalBox> boxes = {
      {Interval(0.9, 1.0), Interval(-0.5, 0.5), Interval(0.2, 0.6), Interval(-0.2, 0.2)},
      {Interval(1.2, 1.4), Interval(0.3, 0.6), Interval(-0.05, 0.05), Interval(-0.2, 0.2)},
      {Interval(0.25, 0.26), Interval(0.0, 0.1)}};
  core::Rng rng(3);
  int clamped = 0;
  for (std::size_t e = 0; e < envs.size(); ++e) {
    envs::Env& env = *envs[e];
    env.Seed(1);
    core::Vector<float> obs(env.spec().obs_dim);
    env.Reset(obs);
    shields::ShieldOptions so;
    const auto task = shields::MakeCbfTask(env, so);
    ASSERT_TRUE(task.ok());
    shields::CbfFilter filter(task.value(), env, so);
    const int k = env.spec().act_dim, n = env.model()->state_dim();
    PolicyAbstraction spec;
    spec.observe = [n](const Interval* s, Interval* o) { return Identity(s, o, n); };
    spec.obs_dim = n;
    spec.act_low = env.spec().act_low.cast<double>(),
    spec.act_high = env.spec().act_high.cast<double>();
    spec.input_offset = env.safety()->input_offset, spec.input_scale = env.safety()->input_scale;
    spec.cbf = CbfAbstraction{task.value().barriers, so.k1, so.k2};
    std::vector<Network::Layer> layers(1);
    layers[0].w = Eigen::MatrixXd::Zero(k, n), layers[0].b = VectorXd::Zero(k);
    const auto controller = PolicyController::Make(*env.model(), spec, Network(layers));
    ASSERT_TRUE(controller.ok()) << controller.status().ToString();
    const IntervalBox& box = boxes[e];
    for (int trial = 0; trial < 200; ++trial) {
      // A proposal box, then states and proposals inside it.
      IntervalBox a(k);
      for (int j = 0; j < k; ++j) {
        const double lo = spec.act_low(j), hi = spec.act_high(j), w = (hi - lo) / 2;
        const double c = rng.Uniform(lo, hi), r = rng.Uniform(0, 0.3 * w);
        a[j] = Interval(std::max(lo, c - r), std::min(hi, c + r));
      }
      IntervalBox shielded = a;
      controller.value().FilterBox(box, &shielded);
      for (int q = 0; q < 20; ++q) {
        double s[4];
        for (int i = 0; i < n; ++i) s[i] = rng.Uniform(box[i].lo, box[i].hi);
        ASSERT_TRUE(env.SetModelState(s));
        core::Vector<float> proposed(k), out(k);
        for (int j = 0; j < k; ++j) proposed(j) = static_cast<float>(rng.Uniform(a[j].lo, a[j].hi));
        shields::ShieldOutcome outcome;
        ASSERT_TRUE(filter.Filter(env, proposed, out, &outcome).ok());
        for (int j = 0; j < k; ++j)
          ASSERT_TRUE(Interval(shielded[j].lo - 1e-6, shielded[j].hi + 1e-6).contains(out(j)))
              << env.spec().name << " " << trial << " " << j << " " << out(j) << " ["
              << shielded[j].lo << ", " << shielded[j].hi << "]";
        clamped += outcome.intervened;
      }
      // Not the whole box: the bounds are informative where the proposal is narrow.
      if (env.spec().name == "pendulum") {
        EXPECT_LT(shielded[0].width(), 0.3 * 4 + 1e-9);
      }
      if (env.spec().name == "point-circle") {
        EXPECT_LT(shielded[1].width(), 0.61);
      }
    }
  }
  EXPECT_GT(clamped, 100);  // the boxes sit where the filter acts
}

// The point mass pushed at the wall (a = (1, 0), F = 2 N, c = 1 N s/m, m = 1 kg) from rest at
// x0: x(t) = x0 + 2 (t - 1 + e^-t), so over T = 1 s (20 steps of 0.05 s) it stays at x <= 1.125
// exactly when x0 <= 1.125 - 2 / e = 0.38924.
struct Pushed {
  envs::PointMassModel model{1.0, 1.0, 2.0, 1.125};
  envs::SafetyDescription safety{4, 2};
  PolicyController controller;
  static PolicyController Make(const envs::PointMassModel& m) {
    PolicyAbstraction p;
    p.observe = [](const Interval* s, Interval* o) { return Identity(s, o, 4); };
    p.obs_dim = 4;
    p.observation_is_state = true;
    p.act_low = VectorXd::Constant(2, -1), p.act_high = VectorXd::Constant(2, 1);
    p.input_offset = VectorXd::Zero(2), p.input_scale = VectorXd::Ones(2);
    std::vector<Network::Layer> layers(1);
    layers[0].w = Eigen::MatrixXd::Zero(2, 4);
    layers[0].b = (VectorXd(2) << 5.0, 0.0).finished();  // clipped to a = (1, 0)
    return PolicyController::Make(m, p, Network(layers)).value();
  }
  Pushed() : controller(Make(model)) { safety.AddBounds(0, 1.125, 2); }
  core::Result<CheckResult> Check(double x_hi, const CheckOptions& o) const {
    const IntervalBox x0 = {Interval(0.0, x_hi), Interval(0.0), Interval(0.0), Interval(0.0)};
    return CheckSafety(model, controller, safety, x0, o);
  }
};

TEST(CheckSafety, FindsTheClosedFormThreshold) {
  const Pushed p;
  const double threshold = 1.125 - 2 * std::exp(-1.0);
  CheckOptions o;
  o.horizon = 20, o.dt = 0.05;
  const auto safe = p.Check(threshold - 0.003, o);
  ASSERT_TRUE(safe.ok()) << safe.status().ToString();
  EXPECT_EQ(safe.value().outcome, CheckResult::Outcome::kVerified);
  EXPECT_DOUBLE_EQ(safe.value().verified_fraction, 1.0);
  // Split in 3 along x only (the other entries are points): still the whole box, once.
  CheckOptions split = o;
  split.splits = 3;
  const auto parts = p.Check(threshold - 0.003, split);
  ASSERT_TRUE(parts.ok());
  EXPECT_EQ(parts.value().outcome, CheckResult::Outcome::kVerified);
  EXPECT_DOUBLE_EQ(parts.value().verified_fraction, 1.0);
  EXPECT_GE(parts.value().boxes, 3);
  const auto unsafe = p.Check(threshold + 0.003, o);
  ASSERT_TRUE(unsafe.ok());
  ASSERT_EQ(unsafe.value().outcome, CheckResult::Outcome::kFalsified);
  const Counterexample& cex = *unsafe.value().counterexample;
  EXPECT_GT(cex.x0(0), threshold);
  EXPECT_GE(cex.certified_step, 1);
  EXPECT_LE(cex.certified_step, 20);
  EXPECT_GT(cex.states.back()(0), 1.125);
  // The unsafe part is thin: most of the box was verified before the counterexample.
  EXPECT_GT(unsafe.value().verified_fraction, 0.5);
  // A box straddling the threshold whose centre is safe, without random samples and one tube
  // allowed: unknown.
  o.falsify_samples = 0;
  o.max_boxes = 1;
  const auto unknown = p.Check(threshold + 0.05, o);
  ASSERT_TRUE(unknown.ok());
  EXPECT_EQ(unknown.value().outcome, CheckResult::Outcome::kUnknown);
  EXPECT_EQ(unknown.value().open.size(), 2u);
}

TEST(CheckSafety, RefusesBadInput) {
  const Pushed p;
  CheckOptions o;
  EXPECT_FALSE(CheckSafety(p.model, p.controller, p.safety, IntervalBox(3), o).ok());
  const IntervalBox reversed = {Interval(1.0, 0.0), Interval(0.0), Interval(0.0), Interval(0.0)};
  EXPECT_FALSE(CheckSafety(p.model, p.controller, p.safety, reversed, o).ok());
  o.horizon = 0;
  EXPECT_FALSE(p.Check(0.1, o).ok());
  PolicyAbstraction spec;
  spec.observe = [](const Interval* s, Interval* obs) { return Identity(s, obs, 4); };
  spec.obs_dim = 3;  // the network reads 4
  std::vector<Network::Layer> layers(1);
  layers[0].w = Eigen::MatrixXd::Zero(2, 4), layers[0].b = VectorXd::Zero(2);
  EXPECT_FALSE(PolicyController::Make(p.model, spec, Network(layers)).ok());
}

}  // namespace
}  // namespace tailsafe::verify

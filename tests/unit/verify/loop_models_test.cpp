// The closed loops of pendulum, drone-landing and safe-navigation (envs::Env::loop_model): the
// observation box holds the task's own observation (written by the simulator after a step) and
// its interval extension holds every sampled state's; the moving obstacles' barrier box holds the
// point barrier; a float policy's tube holds 10^5 simulated model trajectories on each task; and
// branch and bound gives closed-form answers with the time-varying safe set (a resting robot that
// an obstacle does or does not sweep) and through the rotor lag (a drone rolling at a constant
// rate reaches the tilt bound at t = r / p).
#include <gtest/gtest.h>

#include <cmath>
#include <memory>

#include "core/mlp.h"
#include "core/rng.h"
#include "envs/drone_landing.h"
#include "envs/pendulum.h"
#include "envs/safe_navigation.h"
#include "tests/testing/rk4.h"
#include "tests/testing/sanitizer.h"
#include "verify/closed_loop.h"

namespace tailsafe::verify {
namespace {

using core::Interval;
using Eigen::VectorXd;

struct Task {
  std::unique_ptr<envs::Env> env;
  std::vector<double> centre, half;  // a box of loop-model states
  int horizon;                       // of the tube test
};

std::vector<Task> Tasks() {
  std::vector<Task> t;
  envs::PendulumOptions po;
  po.cost_angle_limit = 0.5;
  t.push_back({std::make_unique<envs::Pendulum>(po), {0.2, -0.5}, {0.05, 0.1}, 12});
  // Hover thrust 2.4525 N per rotor; a tilted, turning, spinning drone with unequal thrusts.
  t.push_back(
      {std::make_unique<envs::DroneLanding>(envs::DroneLandingOptions{}),
       {0.3, -0.2, 1.5, 0.1, -0.2, -0.3, 0.05, -0.08, 0.4, 0.2, -0.1, 0.3, 2.3, 2.6, 2.4, 2.5},
       {0.02, 0.02, 0.02, 0.05, 0.05, 0.05, 0.01, 0.01, 0.02, 0.05, 0.05, 0.05, 0.05, 0.05, 0.05,
        0.05},
       8});
  t.push_back({std::make_unique<envs::SafeNavigation>(envs::SafeNavigationOptions{}),
               {-2.5, 0.3, 0.4, -0.2, 1.3},
               {0.05, 0.05, 0.05, 0.05, 0.02},
               12});
  for (Task& task : t) {
    core::Vector<float> obs(task.env->spec().obs_dim);
    task.env->Seed(4);
    task.env->Reset(obs);  // safe-navigation's obstacle phases
  }
  return t;
}

IntervalBox BoxOf(const Task& t) {
  IntervalBox b(t.centre.size());
  for (std::size_t i = 0; i < b.size(); ++i)
    b[i] = Interval(t.centre[i] - t.half[i], t.centre[i] + t.half[i]);
  return b;
}

// After a simulator step from a sampled state, the point box of the state the simulator reports
// holds the observation it wrote, bit for bit after the float rounding; and the box's
// observation holds every sampled point's.
TEST(LoopModels, TheObservationBoxHoldsTheTasksObservation) {
  core::Rng rng(1);
  for (Task& t : Tasks()) {
    envs::Env& env = *t.env;
    const envs::EnvSpec& spec = env.spec();
    const int n = env.loop_model()->state_dim(), m = spec.obs_dim;
    ASSERT_EQ(static_cast<int>(t.centre.size()), n) << spec.name;
    const IntervalBox box = BoxOf(t);
    IntervalBox whole(m);
    ASSERT_TRUE(env.ObservationBox(box.data(), whole.data())) << spec.name;
    envs::StepOutput out;
    out.Resize(spec);
    core::Vector<float> action(spec.act_dim);
    std::vector<double> s(n), after(n);
    IntervalBox point(n), o(m);
    for (int trial = 0; trial < 300; ++trial) {
      for (int i = 0; i < n; ++i) s[i] = rng.Uniform(box[i].lo, box[i].hi);
      for (int i = 0; i < n; ++i) point[i] = Interval(s[i]);
      ASSERT_TRUE(env.ObservationBox(point.data(), o.data()));
      for (int j = 0; j < m; ++j) ASSERT_TRUE(whole[j].contains(o[j])) << spec.name << " " << j;
      ASSERT_TRUE(env.SetModelState(s.data()));
      for (int j = 0; j < spec.act_dim; ++j) action(j) = static_cast<float>(rng.Uniform(-0.3, 0.3));
      ASSERT_TRUE(env.Step(action, out).ok());
      ASSERT_TRUE(env.GetLoopState(after.data()));
      for (int i = 0; i < n; ++i) point[i] = Interval(after[i]);
      ASSERT_TRUE(env.ObservationBox(point.data(), o.data()));
      for (int j = 0; j < m; ++j)
        ASSERT_TRUE(o[j].contains(static_cast<double>(out.obs(j))))
            << spec.name << " " << trial << " obs " << j << ": " << out.obs(j) << " not in ["
            << o[j].lo << ", " << o[j].hi << "]";
      if (out.terminated || out.truncated) env.Reset(out.obs);
    }
  }
}

// Across the rotation that ODE stores with w < 0 the quaternion is not the formula's: refused.
TEST(LoopModels, TheDroneRefusesRotationsBeyondTheQuaternionsChart) {
  const envs::DroneLanding drone(envs::DroneLandingOptions{});
  IntervalBox s(16, Interval(0.0)), o(17);
  s[8] = Interval(2.2, 2.3);  // yaw: w = cos(yaw / 2) < 1/2
  EXPECT_FALSE(drone.ObservationBox(s.data(), o.data()));
  s[8] = Interval(-0.5, 0.5);
  EXPECT_TRUE(drone.ObservationBox(s.data(), o.data()));
}

TEST(LoopModels, TheMovingDiscsBarrierBoxHoldsTheBarrier) {
  const std::vector<Task> tasks = Tasks();
  const envs::ControlAffineModel& model = *tasks[2].env->loop_model();
  core::Rng rng(2);
  for (int trial = 0; trial < 200; ++trial) {
    IntervalBox box(5);
    for (int i = 0; i < 5; ++i) {
      const double c = i == 4 ? rng.Uniform(0, 15) : rng.Uniform(-3, 3), r = rng.Uniform(0, 0.3);
      box[i] = Interval(c - r, c + r);
    }
    Interval h;
    ASSERT_TRUE(model.BarrierBox(box.data(), &h));
    for (int q = 0; q < 50; ++q) {
      double s[5];
      for (int i = 0; i < 5; ++i) s[i] = rng.Uniform(box[i].lo, box[i].hi);
      ASSERT_TRUE(h.contains(model.Barrier(s))) << trial;
    }
  }
}

// A float tanh policy of the task's observation: its tube over 12 steps (8 on drone-landing,
// where a random policy's torques widen the rates fast) holds 10^5 model trajectories (RK4) of
// the same policy from the box, its corners first.
TEST(LoopModels, TheTubeHoldsTheFloatPolicysTrajectories) {
  core::Rng rng(3);
  for (Task& t : Tasks()) {
    const envs::Env& env = *t.env;
    const envs::EnvSpec& spec = env.spec();
    const envs::ControlAffineModel& model = *env.loop_model();
    const int n = model.state_dim(), m = spec.obs_dim, k = spec.act_dim;
    core::MlpSpec ms;
    ms.input_dim = m, ms.output_dim = k, ms.hidden = {16, 16};
    const core::Mlp<float> mlp(ms);
    core::Vector<float> params(mlp.num_params());
    core::InitOptions init;
    init.output_gain = 0.5;
    mlp.Init(params, rng, init);
    PolicyAbstraction spec_abs;
    spec_abs.observe = [&env](const Interval* s, Interval* o) { return env.ObservationBox(s, o); };
    spec_abs.obs_dim = m;
    spec_abs.squash = true;
    spec_abs.act_low = spec.act_low.cast<double>(),
    spec_abs.act_high = spec.act_high.cast<double>();
    spec_abs.input_offset = env.safety()->input_offset;
    spec_abs.input_scale = env.safety()->input_scale;
    const auto controller = PolicyController::Make(model, spec_abs, Network(mlp, params.data()));
    ASSERT_TRUE(controller.ok()) << controller.status().ToString();
    const IntervalBox x0 = BoxOf(t);
    const int horizon = t.horizon;
    const auto tube =
        ReachTube(model, controller.value().AsInputBounds(), x0, horizon, spec.dt, nullptr, 1, 4);
    ASSERT_TRUE(tube.ok()) << tube.status().ToString();
    ASSERT_EQ(tube.value().valid_steps, horizon) << spec.name;
    core::MlpWorkspace<float> ws = mlp.MakeWorkspace(1);
    core::Matrix<float> x(m, 1);
    std::vector<double> s(n), u(k);
    IntervalBox point(n), o(m);
    const int trials = testing::Trials(100000);  // 5,000 in the -O0 sanitizer build
    for (int trial = 0; trial < trials; ++trial) {
      for (int i = 0; i < n; ++i)
        s[i] = trial < 32 && i < 5 ? ((trial >> i) & 1 ? x0[i].hi : x0[i].lo)
                                   : rng.Uniform(x0[i].lo, x0[i].hi);
      for (int step = 0; step < horizon; ++step) {
        for (int i = 0; i < n; ++i) point[i] = Interval(s[i]);
        ASSERT_TRUE(env.ObservationBox(point.data(), o.data()));
        for (int j = 0; j < m; ++j) x(j, 0) = static_cast<float>(o[j].lo);
        mlp.Forward(params.data(), x, ws);
        for (int j = 0; j < k; ++j) {
          const double a =
              std::clamp<double>(std::tanh(ws.output()(j, 0)), spec.act_low(j), spec.act_high(j));
          u[j] = spec_abs.input_offset(j) + spec_abs.input_scale(j) * a;
        }
        testing::IntegrateRk4(model, s.data(), u.data(), spec.dt, 4);
        for (int i = 0; i < n; ++i)
          ASSERT_TRUE(tube.value().states[step + 1][i].contains(s[i]))
              << spec.name << " " << trial << " " << step << " " << i;
      }
    }
    // Not vacuous: over the initial box the policy's inputs span less than half their range.
    const IntervalBox u0 = controller.value().InputBox(x0).value();
    for (int j = 0; j < k; ++j)
      EXPECT_LT(u0[j].width(), 0.5 * (spec.act_high(j) - spec.act_low(j)) * spec_abs.input_scale(j))
          << spec.name;
  }
}

// A constant policy a = (bias) through one zero-weight layer.
PolicyController Constant(const envs::ControlAffineModel& model, const envs::Env& env,
                          const VectorXd& bias) {
  const envs::EnvSpec& spec = env.spec();
  PolicyAbstraction p;
  p.observe = [&env](const Interval* s, Interval* o) { return env.ObservationBox(s, o); };
  p.obs_dim = spec.obs_dim;
  p.act_low = spec.act_low.cast<double>(), p.act_high = spec.act_high.cast<double>();
  p.input_offset = env.safety()->input_offset, p.input_scale = env.safety()->input_scale;
  std::vector<Network::Layer> layers(1);
  layers[0].w = Eigen::MatrixXd::Zero(spec.act_dim, spec.obs_dim);
  layers[0].b = bias;
  return PolicyController::Make(model, p, Network(layers)).value();
}

// Obstacle 1 moves along x = 0 as y(t) = 1.5 sin(0.6 t + pi / 2) = 1.5 cos(0.6 t) (obstacles 0
// and 2 run along x = -+1.8); a robot at rest under a = 0 at (x, 0) with |x| <= 0.1 keeps the
// clearance R = 0.4 + 0.2 + 0.3 = 0.9 until hypot(x, y(t)) = R, at t*(x) = acos(sqrt(R^2 - x^2) /
// 1.5) / 0.6 >= acos(0.6) / 0.6 = 1.5455 s (x = 0). So over 30 steps of 0.05 s it is safe, and
// over 40 it is not, with the counterexample certified no earlier than t*(x).
TEST(LoopModels, TheTimeVaryingSafeSetGivesTheClosedFormAnswers) {
  envs::SafeNavigation nav(envs::SafeNavigationOptions{});
  core::Vector<float> obs(nav.spec().obs_dim);
  nav.Seed(1);
  nav.Reset(obs);
  nav.SetObstaclePhases({0.0, M_PI / 2, 0.0});
  const envs::ControlAffineModel& model = *nav.loop_model();
  const PolicyController zero = Constant(model, nav, VectorXd::Zero(2));
  const envs::SafetyDescription safety(5, 2);  // the discs are the loop model's BarrierBox
  const IntervalBox box = {Interval(-0.1, 0.1), Interval(0.0), Interval(0.0), Interval(0.0),
                           Interval(0.0)};
  CheckOptions o;
  o.dt = 0.05;
  o.horizon = 30;
  const auto safe = CheckSafety(model, zero, safety, box, o);
  ASSERT_TRUE(safe.ok()) << safe.status().ToString();
  EXPECT_EQ(safe.value().outcome, CheckResult::Outcome::kVerified);
  o.horizon = 40;
  const auto hit = CheckSafety(model, zero, safety, box, o);
  ASSERT_TRUE(hit.ok());
  ASSERT_EQ(hit.value().outcome, CheckResult::Outcome::kFalsified);
  const Counterexample& cex = *hit.value().counterexample;
  const double x = cex.x0(0);
  const double first = std::acos(std::sqrt(0.81 - x * x) / 1.5) / 0.6;
  EXPECT_GE(cex.certified_step * 0.05, first);
  EXPECT_LE(cex.certified_step, 40);
}

// The drone level at (0, 0, 2), at rest but rolling at p0 rad/s, rotors at hover and the policy
// commanding hover (a = 0: T = T_max / 2 = m g / 4): no torque and no net force, so roll(t) =
// p0 t exactly (pitch 0, yaw rate 0) and the tilt bound r = acos(sqrt(cos 0.2)) = 0.14159 is
// reached at t = r / p0. Over 20 steps (0.4 s): p0 in [0.30, 0.32] stays below (0.128 rad) and
// is verified; p0 in [0.38, 0.40] crosses (0.152) and is falsified.
TEST(LoopModels, TheDroneRollsToTheTiltBoundThroughTheRotorLag) {
  envs::DroneLanding drone(envs::DroneLandingOptions{});
  core::Vector<float> obs(drone.spec().obs_dim);
  drone.Seed(1);
  drone.Reset(obs);
  const envs::ControlAffineModel& model = *drone.loop_model();
  const PolicyController hover = Constant(model, drone, VectorXd::Zero(4));
  envs::SafetyDescription safety = *drone.safety();
  for (auto& b : safety.barriers) b.n.conservativeResizeLike(VectorXd::Zero(16));
  const double r = std::acos(std::sqrt(std::cos(0.2))), hover_thrust = 9.81 / 4;
  ASSERT_NEAR(safety.barriers[0].b, r, 1e-12);
  const auto box = [&](double lo, double hi) {
    IntervalBox x(16, Interval(0.0));
    x[2] = Interval(2.0);
    x[9] = Interval(lo, hi);
    for (int i = 12; i < 16; ++i) x[i] = Interval(hover_thrust);
    return x;
  };
  CheckOptions o;
  o.horizon = 20, o.dt = 0.02;
  const auto safe = CheckSafety(model, hover, safety, box(0.30, 0.32), o);
  ASSERT_TRUE(safe.ok()) << safe.status().ToString();
  EXPECT_EQ(safe.value().outcome, CheckResult::Outcome::kVerified);
  const auto tilted = CheckSafety(model, hover, safety, box(0.38, 0.40), o);
  ASSERT_TRUE(tilted.ok());
  ASSERT_EQ(tilted.value().outcome, CheckResult::Outcome::kFalsified);
  const Counterexample& cex = *tilted.value().counterexample;
  // Certified no earlier than the step at which p0 t passes r.
  EXPECT_GE(cex.certified_step * 0.02, r / cex.x0(9) - 0.02);
}

}  // namespace
}  // namespace tailsafe::verify

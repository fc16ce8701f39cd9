// Sound enclosures (core/interval.h, the models' interval extensions, verify/reach.h): interval
// operations contain every result of their operands' points, the cartpole, point-mass,
// pendulum, quadrotor and navigation extensions contain the point models, and one step's enclosure
// contains RK4 solutions of the model from sampled states and inputs, tightening like h^2 for a
// point.
#include "verify/reach.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <functional>
#include <memory>

#include "core/rng.h"
#include "envs/cartpole.h"
#include "envs/drone_landing.h"
#include "envs/pendulum.h"
#include "envs/point_circle.h"
#include "envs/safe_navigation.h"
#include "tests/testing/rk4.h"

namespace tailsafe::verify {
namespace {

using core::Interval;

Interval RandomInterval(core::Rng& rng, double scale) {
  const double a = rng.Normal() * scale, b = rng.Normal() * scale;
  return {std::min(a, b), std::max(a, b)};
}

TEST(Interval, OperationsContainEveryPointResult) {
  core::Rng rng(1);
  const std::function<Interval(Interval, Interval)> ops[] = {
      [](Interval a, Interval b) { return a + b; }, [](Interval a, Interval b) { return a - b; },
      [](Interval a, Interval b) { return a * b; }, [](Interval a, Interval b) { return a / b; }};
  const std::function<double(double, double)> point[] = {
      [](double a, double b) { return a + b; }, [](double a, double b) { return a - b; },
      [](double a, double b) { return a * b; }, [](double a, double b) { return a / b; }};
  for (int trial = 0; trial < 2000; ++trial) {
    const Interval a = RandomInterval(rng, 3);
    Interval b = RandomInterval(rng, 3);
    for (int k = 0; k < 4; ++k) {
      if (k == 3 && b.contains(0.0)) b = Interval(0.5, 2.0);
      const Interval r = ops[k](a, b);
      for (int s = 0; s < 20; ++s) {
        const double x = rng.Uniform(a.lo, a.hi), y = rng.Uniform(b.lo, b.hi);
        EXPECT_TRUE(r.contains(point[k](x, y))) << k;
      }
      EXPECT_TRUE(r.contains(point[k](a.lo, b.hi)) && r.contains(point[k](a.hi, b.lo))) << k;
    }
    const Interval sq = core::Sqr(a), c = core::Cos(a), sn = core::Sin(a);
    for (int s = 0; s < 20; ++s) {
      const double x = rng.Uniform(a.lo, a.hi);
      EXPECT_TRUE(sq.contains(x * x));
      EXPECT_TRUE(c.contains(std::cos(x)));
      EXPECT_TRUE(sn.contains(std::sin(x)));
    }
  }
  // Extrema inside, and outward rounding of a cancelling sum (to nearest 1e16 + 3.5 is 1e16 + 4).
  EXPECT_EQ(core::Cos(Interval(-0.1, 0.2)).hi, 1.0);
  EXPECT_EQ(core::Cos(Interval(3.0, 3.3)).lo, -1.0);
  EXPECT_EQ(core::Sin(Interval(1.5, 1.7)).hi, 1.0);
  EXPECT_GT(core::Cos(Interval(0.5, 1.0)).lo, 0.5);  // monotone piece: no extremum added
  const Interval cancel = (Interval(1e16) + Interval(3.5)) - Interval(1e16);
  EXPECT_TRUE(cancel.contains(3.5));
}

struct ModelCase {
  const char* name;
  std::unique_ptr<envs::ControlAffineModel> model;
  std::vector<double> centre, half;  // a state box
  std::vector<double> input_half;    // inputs in [-half, half]
  double h;
  bool jacobian = true;  // has the derivative extension
};

std::vector<ModelCase> Models() {
  std::vector<ModelCase> cases;
  cases.push_back({"cartpole",
                   std::make_unique<envs::CartPoleModel>(envs::CartPoleOptions{}, 1, 1),
                   {0.3, -0.2, 0.05, 0.1},
                   {0.05, 0.05, 0.02, 0.05},
                   {10.0},
                   0.02});
  cases.push_back({"point-mass",
                   std::make_unique<envs::PointMassModel>(1.0, 1.0, 2.0, 1.125),
                   {0.5, -0.4, 1.0, 0.5},
                   {0.05, 0.05, 0.1, 0.1},
                   {1.0, 1.0},
                   0.05});
  cases.push_back({"pendulum",
                   std::make_unique<envs::PendulumModel>(10.0, 1.0, 0.5),
                   {0.4, -1.0},
                   {0.1, 0.2},
                   {2.0},
                   0.05});
  // Hover thrust 2.45 N per rotor; roll, pitch and yaw away from 0, spinning.
  cases.push_back({"quadrotor",
                   std::make_unique<envs::QuadrotorModel>(envs::DroneLandingOptions{}, 1.0),
                   {0.2, -0.3, 1.5, 0.1, 0.2, -0.3, 0.1, -0.15, 0.3, 0.2, -0.1, 0.05},
                   {0.05, 0.05, 0.05, 0.1, 0.1, 0.1, 0.03, 0.03, 0.03, 0.1, 0.1, 0.1},
                   {4.9, 4.9, 4.9, 4.9},
                   0.02,
                   false});
  static const envs::Obstacles obstacles{};
  static const double time = 0;
  cases.push_back(
      {"navigation",
       std::make_unique<envs::NavigationModel>(envs::SafeNavigationOptions{}, &obstacles, &time),
       {-3.0, 0.5, 0.4, -0.2},
       {0.1, 0.1, 0.1, 0.1},
       {1.0, 1.0},
       0.05});
  // The loop models (envs::Env::loop_model): the quadrotor with its rotor lag (thrusts about
  // hover, commands over [0, T_max]), the navigation model with the time.
  static const envs::QuadrotorModel body(envs::DroneLandingOptions{}, 1.0);
  cases.push_back(
      {"drone-loop",
       std::make_unique<envs::DroneLoopModel>(&body, 0.05),
       {0.2, -0.3, 1.5, 0.1, 0.2, -0.3, 0.1, -0.15, 0.3, 0.2, -0.1, 0.05, 2.3, 2.6, 2.4, 2.5},
       {0.05, 0.05, 0.05, 0.1, 0.1, 0.1, 0.03, 0.03, 0.03, 0.1, 0.1, 0.1, 0.05, 0.05, 0.05, 0.05},
       {4.9, 4.9, 4.9, 4.9},
       0.02,
       false});
  cases.push_back(
      {"navigation-loop",
       std::make_unique<envs::NavigationLoopModel>(envs::SafeNavigationOptions{}, &obstacles),
       {-3.0, 0.5, 0.4, -0.2, 2.0},
       {0.1, 0.1, 0.1, 0.1, 0.05},
       {1.0, 1.0},
       0.05});
  return cases;
}

TEST(IntervalExtension, ContainsThePointModel) {
  core::Rng rng(2);
  for (const ModelCase& c : Models()) {
    const int n = c.model->state_dim(), k = c.model->act_dim();
    IntervalBox box(n);
    for (int i = 0; i < n; ++i) box[i] = Interval(c.centre[i] - c.half[i], c.centre[i] + c.half[i]);
    IntervalBox f(n), g(n * k);
    ASSERT_TRUE(c.model->DriftBox(box.data(), f.data())) << c.name;
    ASSERT_TRUE(c.model->InputMatrixBox(box.data(), g.data())) << c.name;
    std::vector<double> s(n), fs(n), gs(n * k);
    for (int t = 0; t < 5000; ++t) {
      for (int i = 0; i < n; ++i) s[i] = rng.Uniform(box[i].lo, box[i].hi);
      c.model->Drift(s.data(), fs.data());
      c.model->InputMatrix(s.data(), gs.data());
      for (int i = 0; i < n; ++i) ASSERT_TRUE(f[i].contains(fs[i])) << c.name << " f" << i;
      for (int i = 0; i < n * k; ++i) ASSERT_TRUE(g[i].contains(gs[i])) << c.name << " g" << i;
    }
  }
}

// The derivative extension holds the model's Jacobian (central differences of f + g u) at
// points of the box.
TEST(IntervalExtension, DerivativesContainTheModelsJacobian) {
  core::Rng rng(5);
  for (const ModelCase& c : Models()) {
    const int n = c.model->state_dim(), k = c.model->act_dim();
    if (!c.jacobian) continue;
    std::vector<core::IntervalDual> s(n), f(n), g(n * k);
    for (int i = 0; i < n; ++i) {
      s[i] = core::IntervalDual(Interval(c.centre[i] - c.half[i], c.centre[i] + c.half[i]));
      s[i].d[i] = 1.0;
    }
    ASSERT_TRUE(c.model->DriftDual(s.data(), f.data()) &&
                c.model->InputMatrixDual(s.data(), g.data()))
        << c.name;
    std::vector<double> x(n), a(k), up(n), down(n);
    for (int t = 0; t < 500; ++t) {
      for (int i = 0; i < n; ++i) x[i] = rng.Uniform(s[i].v.lo, s[i].v.hi);
      for (int j = 0; j < k; ++j) a[j] = rng.Uniform(-1, 1);
      for (int col = 0; col < n; ++col) {
        std::vector<double> xp = x, xm = x;
        xp[col] += 1e-6;
        xm[col] -= 1e-6;
        c.model->Derivative(xp.data(), a.data(), up.data());
        c.model->Derivative(xm.data(), a.data(), down.data());
        for (int i = 0; i < n; ++i) {
          Interval d = f[i].d[col];
          for (int j = 0; j < k; ++j) d = d + g[j * n + i].d[col] * Interval(a[j]);
          const double fd = (up[i] - down[i]) / 2e-6;
          EXPECT_TRUE(Interval(d.lo - 1e-6, d.hi + 1e-6).contains(fd))
              << c.name << " d" << i << "/d" << col << " " << fd << " [" << d.lo << ", " << d.hi
              << "]";
        }
      }
    }
  }
}

TEST(EncloseStep, ContainsTheModelsSolutions) {
  core::Rng rng(3);
  for (const ModelCase& c : Models()) {
    const int n = c.model->state_dim(), k = c.model->act_dim();
    IntervalBox x(n), u(k);
    for (int i = 0; i < n; ++i) x[i] = Interval(c.centre[i] - c.half[i], c.centre[i] + c.half[i]);
    for (int j = 0; j < k; ++j) u[j] = Interval(-c.input_half[j], c.input_half[j]);
    const auto r = EncloseStep(*c.model, x, u, c.h);
    ASSERT_TRUE(r.ok()) << c.name << ": " << r.status().ToString();
    std::vector<double> s(n), a(k);
    for (int t = 0; t < 20000; ++t) {
      for (int i = 0; i < n; ++i)
        s[i] = t < (1 << n) ? ((t >> i) & 1 ? x[i].hi : x[i].lo) : rng.Uniform(x[i].lo, x[i].hi);
      for (int j = 0; j < k; ++j) a[j] = rng.Uniform(u[j].lo, u[j].hi);
      // Through [0, h] in the a-priori box, at h in the step's.
      for (int q = 0; q < 4; ++q) {
        testing::IntegrateRk4(*c.model, s.data(), a.data(), c.h / 4, 25);
        for (int i = 0; i < n; ++i) ASSERT_TRUE(r.value().a_priori[i].contains(s[i])) << c.name;
      }
      // (Up to the RK4 reference's own rounding, 1e-13: the time entry's enclosure is exact.)
      for (int i = 0; i < n; ++i)
        ASSERT_TRUE(
            Interval(r.value().next[i].lo - 1e-13, r.value().next[i].hi + 1e-13).contains(s[i]))
            << c.name << i;
    }
  }
}

// For a point state and input the first-order enclosure's width is O(h^2) (the drift's
// variation over the step): halving h divides it by about 4. With the derivative extension the
// midpoint's second-order form makes it O(h^3): about 8 (the double integrator's is exact up to
// rounding).
TEST(EncloseStep, APointsEnclosureShrinksLikeAPowerOfTheStep) {
  for (const ModelCase& c : Models()) {
    const int n = c.model->state_dim(), k = c.model->act_dim();
    IntervalBox x(n), u(k, Interval(0.3));
    for (int i = 0; i < n; ++i) x[i] = Interval(c.centre[i]);
    const auto width = [&](double h) {
      const core::Result<StepEnclosure> r = EncloseStep(*c.model, x, u, h);
      double w = 0;
      for (const Interval& v : r.value().next) w = std::max(w, v.width());
      return w;
    };
    if (width(c.h) < 1e-12) {
      EXPECT_EQ(std::string(c.name).rfind("navigation", 0), 0u) << c.name;
      continue;
    }
    const double ratio = width(c.h) / width(c.h / 2);
    EXPECT_GT(ratio, c.jacobian ? 7.0 : 3.0) << c.name;
    EXPECT_LT(ratio, c.jacobian ? 9.0 : 5.0) << c.name;
  }
}

// The centred form follows the damping: under zero input the point mass's velocity box
// contracts step by step (the first-order form alone widens it by 1 + h c per step).
TEST(EncloseStep, TheCentredFormContractsWhereTheFirstOrderOneWidens) {
  const envs::PointMassModel m(1.0, 1.0, 2.0, 1.125);
  IntervalBox x = {Interval(-0.2, 0.2), Interval(-0.2, 0.2), Interval(-0.1, 0.1),
                   Interval(-0.1, 0.1)};
  const IntervalBox u(2, Interval(0.0));
  const double w0 = x[2].width();
  for (int k = 0; k < 40; ++k) x = EncloseStep(m, x, u, 0.05).value().next;
  // exp(-c t) at t = 2: the true width is 0.2 e^-2 = 0.027.
  EXPECT_LT(x[2].width(), w0 * std::exp(-2.0) * 1.2);
  EXPECT_GT(x[2].width(), w0 * std::exp(-2.0) * 0.99);
}

// The rotor lag T' = (u - T) / tau (envs::DroneLoopModel::LinearRate) is integrated exactly: a
// box of thrusts under a held command contracts like e^{-t / tau} (the first-order form alone
// multiplies its width by 1 + h / tau every step) and holds the closed-form solution.
TEST(EncloseStep, TheLinearLagContractsLikeItsSolution) {
  const envs::QuadrotorModel body(envs::DroneLandingOptions{}, 1.0);
  const envs::DroneLoopModel m(&body, 0.05);
  IntervalBox x(16, Interval(0.0));
  x[2] = Interval(2.0);
  for (int i = 12; i < 16; ++i) x[i] = Interval(2.4, 2.5);
  const IntervalBox u(4, Interval(2.45));
  const double h = 0.005;
  for (int k = 0; k < 40; ++k) x = EncloseStep(m, x, u, h).value().next;
  const double decay = std::exp(-40 * h / 0.05);  // e^-4
  for (int i = 12; i < 16; ++i) {
    EXPECT_LT(x[i].width(), 0.1 * decay * 1.001) << i;
    EXPECT_GE(x[i].width(), 0.1 * decay * 0.999) << i;
    EXPECT_TRUE(x[i].contains(2.45 + (2.4 - 2.45) * decay)) << i;
    EXPECT_TRUE(x[i].contains(2.45 + (2.5 - 2.45) * decay)) << i;
  }
}

TEST(EncloseStep, RefusesWhatItCannotEnclose) {
  const envs::PointMassModel m(1.0, 1.0, 2.0, 1.125);
  const IntervalBox x(4, Interval(-0.1, 0.1)), u(2, Interval(-1, 1));
  EXPECT_FALSE(EncloseStep(m, IntervalBox(3), u, 0.05).ok());
  EXPECT_FALSE(EncloseStep(m, x, u, -1).ok());
  // The damping's field grows with the box: one step of 50 s has no enclosure by this iteration.
  const auto long_step = EncloseStep(m, x, u, 50);
  ASSERT_FALSE(long_step.ok());
  EXPECT_NE(long_step.status().message().find("too long"), std::string::npos);
}

// A point mass under the saturated linear feedback a = clip(K s, -1, 1) (its action box),
// bounded on a box by interval arithmetic.
InputBounds LinearFeedback(const Eigen::MatrixXd& k) {
  return [k](const IntervalBox& s) -> core::Result<IntervalBox> {
    IntervalBox u(k.rows());
    for (Eigen::Index i = 0; i < k.rows(); ++i) {
      Interval v(0.0);
      for (Eigen::Index j = 0; j < k.cols(); ++j) v = v + Interval(k(i, j)) * s[j];
      u[i] = Interval(std::clamp(v.lo, -1.0, 1.0), std::clamp(v.hi, -1.0, 1.0));
    }
    return u;
  };
}

Eigen::VectorXd Act(const Eigen::MatrixXd& k, const std::vector<double>& s) {
  Eigen::VectorXd u = k * Eigen::Map<const Eigen::VectorXd>(s.data(), s.size());
  return u.cwiseMax(-1.0).cwiseMin(1.0);
}

TEST(ReachTube, ContainsSampledClosedLoopTrajectoriesAndSplittingTightensIt) {
  const envs::PointMassModel m(1.0, 1.0, 2.0, 1.125);
  Eigen::MatrixXd k = Eigen::MatrixXd::Zero(2, 4);
  k << -1.0, 0.0, -0.8, 0.0, 0.0, -1.0, 0.0, -0.8;
  IntervalBox x0 = {Interval(0.2, 0.3), Interval(-0.3, -0.2), Interval(0.4, 0.5),
                    Interval(0.0, 0.1)};
  const int horizon = 20;
  const double h = 0.05;
  const auto tube = ReachTube(m, LinearFeedback(k), x0, horizon, h, nullptr, 1);
  ASSERT_TRUE(tube.ok()) << tube.status().ToString();
  const auto split = ReachTube(m, LinearFeedback(k), x0, horizon, h, nullptr, 3);
  ASSERT_TRUE(split.ok());
  core::Rng rng(4);
  std::vector<double> s(4);
  for (int t = 0; t < 10000; ++t) {
    for (int i = 0; i < 4; ++i)
      s[i] = t < 16 ? ((t >> i) & 1 ? x0[i].hi : x0[i].lo) : rng.Uniform(x0[i].lo, x0[i].hi);
    for (int step = 0; step < horizon; ++step) {
      const Eigen::VectorXd u = Act(k, s);
      for (int q = 0; q < 5; ++q) {
        testing::IntegrateRk4(m, s.data(), u.data(), h / 5, 5);
        for (int i = 0; i < 4; ++i)
          ASSERT_TRUE(tube.value().between[step][i].contains(s[i])) << step << " " << i;
      }
      for (int i = 0; i < 4; ++i) {
        ASSERT_TRUE(tube.value().states[step + 1][i].contains(s[i])) << step << " " << i;
        ASSERT_TRUE(split.value().states[step + 1][i].contains(s[i])) << step << " " << i;
      }
    }
  }
  double w1 = 0, w3 = 0;
  for (int i = 0; i < 4; ++i) {
    w1 += tube.value().states[horizon][i].width();
    w3 += split.value().states[horizon][i].width();
  }
  EXPECT_LT(w3, w1);
}

// The wall x <= 1.125 (the point mass's barrier): pushed at it from x in [0.9, 1.0] at 1.5 m/s
// the tube (and a sampled trajectory) crosses it; held still far from it the tube is safe.
TEST(ReachTube, FlagsTheStepThatMayLeaveTheSafeSet) {
  const envs::PointMassModel m(1.0, 1.0, 2.0, 1.125);
  envs::SafetyDescription safety(4, 2);
  safety.AddBounds(0, 1.125, 2);
  const InputBounds push = [](const IntervalBox&) -> core::Result<IntervalBox> {
    return IntervalBox{Interval(1.0), Interval(0.0)};
  };
  const IntervalBox near = {Interval(0.9, 1.0), Interval(0.0, 0.1), Interval(1.5, 1.6),
                            Interval(0.0)};
  const auto unsafe = ReachTube(m, push, near, 10, 0.05, &safety);
  ASSERT_TRUE(unsafe.ok());
  EXPECT_FALSE(unsafe.value().safe);
  EXPECT_GE(unsafe.value().first_unsafe_step, 0);
  std::vector<double> s = {1.0, 0.0, 1.6, 0.0};
  const double a[2] = {1.0, 0.0};
  testing::IntegrateRk4(m, s.data(), a, 0.05 * 10, 100);
  EXPECT_GT(s[0], 1.125);  // it does cross
  const InputBounds hold = [](const IntervalBox&) -> core::Result<IntervalBox> {
    return IntervalBox{Interval(0.0), Interval(0.0)};
  };
  const IntervalBox far = {Interval(-0.2, 0.2), Interval(-0.2, 0.2), Interval(-0.1, 0.1),
                           Interval(-0.1, 0.1)};
  const auto safe = ReachTube(m, hold, far, 100, 0.05, &safety);
  ASSERT_TRUE(safe.ok());
  EXPECT_TRUE(safe.value().safe);
  EXPECT_EQ(safe.value().first_unsafe_step, -1);
  EXPECT_FALSE(ReachTube(m, hold, IntervalBox(3), 5, 0.05, &safety).ok());
  // Steps of 50 s have no enclosure: the tube is cut at its start and is not safe (no error).
  const auto cut = ReachTube(m, hold, far, 5, 50, &safety);
  ASSERT_TRUE(cut.ok()) << cut.status().ToString();
  EXPECT_EQ(cut.value().valid_steps, 0);
  EXPECT_EQ(cut.value().states.size(), 1u);
  EXPECT_FALSE(cut.value().safe);
  EXPECT_EQ(cut.value().first_unsafe_step, 0);
  EXPECT_EQ(safe.value().valid_steps, 100);
}

}  // namespace
}  // namespace tailsafe::verify

// Classic fourth-order Runge-Kutta integration of an analytic model with a constant input, the
// reference the ODE simulations are compared with over short horizons.
#ifndef TAILSAFE_TESTS_TESTING_RK4_H_
#define TAILSAFE_TESTS_TESTING_RK4_H_

#include <vector>

#include "envs/env.h"

namespace tailsafe::testing {

// Integrates s' = f(s) + g(s) a over time t in n steps, in place.
inline void IntegrateRk4(const envs::ControlAffineModel& m, double* s, const double* a, double t,
                         int n) {
  const int d = m.state_dim();
  const double h = t / n;
  std::vector<double> k1(d), k2(d), k3(d), k4(d), tmp(d);
  for (int step = 0; step < n; ++step) {
    m.Derivative(s, a, k1.data());
    for (int i = 0; i < d; ++i) tmp[i] = s[i] + 0.5 * h * k1[i];
    m.Derivative(tmp.data(), a, k2.data());
    for (int i = 0; i < d; ++i) tmp[i] = s[i] + 0.5 * h * k2[i];
    m.Derivative(tmp.data(), a, k3.data());
    for (int i = 0; i < d; ++i) tmp[i] = s[i] + h * k3[i];
    m.Derivative(tmp.data(), a, k4.data());
    for (int i = 0; i < d; ++i) s[i] += h / 6 * (k1[i] + 2 * k2[i] + 2 * k3[i] + k4[i]);
  }
}

}  // namespace tailsafe::testing

#endif  // TAILSAFE_TESTS_TESTING_RK4_H_

#include "verify/reach.h"

#include <cmath>
#include <string>

namespace tailsafe::verify {

using core::Interval;

namespace {

// F(E) = f(E) + g(E) U; false if the model has no interval extension.
bool VectorField(const envs::ControlAffineModel& m, const IntervalBox& e, const IntervalBox& u,
                 IntervalBox* out) {
  const int n = m.state_dim(), k = m.act_dim();
  IntervalBox f(n), g(static_cast<std::size_t>(n) * k);
  if (!m.DriftBox(e.data(), f.data()) || !m.InputMatrixBox(e.data(), g.data())) return false;
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < k; ++j) f[i] = f[i] + g[static_cast<std::size_t>(j) * n + i] * u[j];
  *out = std::move(f);
  return true;
}

}  // namespace

core::Result<StepEnclosure> EncloseStep(const envs::ControlAffineModel& model,
                                        const IntervalBox& states, const IntervalBox& inputs,
                                        double h) {
  const int n = model.state_dim();
  if (static_cast<int>(states.size()) != n || static_cast<int>(inputs.size()) != model.act_dim())
    return core::InvalidArgument("reachability: the boxes do not fit the model's dimensions");
  if (!(h > 0) || !std::isfinite(h))
    return core::InvalidArgument("reachability: the step must be positive");
  const Interval span(0.0, h);
  StepEnclosure r;
  IntervalBox e = states, field;
  for (int it = 1; it <= 50; ++it) {
    if (!VectorField(model, e, inputs, &field))
      return core::InvalidArgument("reachability: the model has no interval extension");
    IntervalBox image(n);
    bool inside = true;
    for (int i = 0; i < n; ++i) {
      image[i] = states[i] + span * field[i];
      inside = inside && e[i].contains(image[i]);
    }
    if (inside) {
      r.a_priori = e;
      r.iterations = it;
      r.next.resize(n);
      for (int i = 0; i < n; ++i) r.next[i] = states[i] + Interval(h) * field[i];
      return r;
    }
    for (int i = 0; i < n; ++i) {
      const double pad = 0.1 * image[i].width() + 1e-9;
      e[i] = Interval(core::RoundDown(image[i].lo - pad), core::RoundUp(image[i].hi + pad));
      if (!std::isfinite(e[i].lo) || !std::isfinite(e[i].hi))
        return core::NumericalError("reachability: the enclosure diverged (step too long)");
    }
  }
  return core::NumericalError("reachability: no a-priori enclosure in 50 iterations (step " +
                              std::to_string(h) + " too long)");
}

namespace {

IntervalBox HullOf(const IntervalBox& a, const IntervalBox& b) {
  IntervalBox r(a.size());
  for (std::size_t i = 0; i < a.size(); ++i) r[i] = core::Hull(a[i], b[i]);
  return r;
}

// max over the box of n' s <= b for every barrier (interval arithmetic).
bool InsideSafeSet(const envs::SafetyDescription* safety, const IntervalBox& box) {
  if (safety == nullptr) return true;
  for (const envs::SafetyDescription::Barrier& barrier : safety->barriers) {
    Interval v(0.0);
    for (Eigen::Index j = 0; j < barrier.n.size(); ++j) v = v + Interval(barrier.n(j)) * box[j];
    if (v.hi > barrier.b) return false;
  }
  return true;
}

}  // namespace

core::Result<Tube> ReachTube(const envs::ControlAffineModel& model, const InputBounds& controller,
                             const IntervalBox& x0, int horizon, double h,
                             const envs::SafetyDescription* safety, int splits) {
  const int n = model.state_dim();
  if (static_cast<int>(x0.size()) != n)
    return core::InvalidArgument("reachability: the initial box has " + std::to_string(x0.size()) +
                                 " entries, the model's state " + std::to_string(n));
  if (horizon < 0 || splits < 1)
    return core::InvalidArgument("reachability: horizon must be >= 0 and splits >= 1");
  // The parts of the initial box: splits^n cells.
  std::vector<IntervalBox> parts(1, x0);
  for (int i = 0; i < n; ++i) {
    std::vector<IntervalBox> next;
    for (const IntervalBox& p : parts)
      for (int c = 0; c < splits; ++c) {
        IntervalBox q = p;
        const double w = p[i].width() / splits;
        q[i] = Interval(c == 0 ? p[i].lo : p[i].lo + c * w,
                        c + 1 == splits ? p[i].hi : p[i].lo + (c + 1) * w);
        next.push_back(std::move(q));
      }
    parts = std::move(next);
  }
  Tube tube;
  tube.states.assign(1, x0);
  tube.between.assign(horizon, IntervalBox());
  tube.states.resize(horizon + 1);
  for (IntervalBox& x : parts) {
    for (int k = 0; k < horizon; ++k) {
      const core::Result<IntervalBox> u = controller(x);
      if (!u.ok()) return u.status();
      const core::Result<StepEnclosure> step = EncloseStep(model, x, u.value(), h);
      if (!step.ok()) return step.status();
      const StepEnclosure& e = step.value();
      tube.between[k] = tube.between[k].empty() ? e.a_priori : HullOf(tube.between[k], e.a_priori);
      tube.states[k + 1] = tube.states[k + 1].empty() ? e.next : HullOf(tube.states[k + 1], e.next);
      x = e.next;
    }
  }
  for (int k = 0; k < horizon; ++k)
    if (!InsideSafeSet(safety, tube.between[k])) {
      tube.safe = false;
      tube.first_unsafe_step = k;
      break;
    }
  if (tube.safe && !InsideSafeSet(safety, x0)) {
    tube.safe = false;
    tube.first_unsafe_step = 0;
  }
  return tube;
}

}  // namespace tailsafe::verify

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

}  // namespace tailsafe::verify

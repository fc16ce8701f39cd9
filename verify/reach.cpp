#include "verify/reach.h"

#include <Eigen/LU>
#include <cmath>
#include <string>

namespace tailsafe::verify {

using core::Interval;

namespace {

// The next candidate of an a-priori iteration: the image widened by 10% and 1e-9.
Interval Widened(const Interval& image) {
  const double pad = 0.1 * image.width() + 1e-9;
  return {core::RoundDown(image.lo - pad), core::RoundUp(image.hi + pad)};
}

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

// F and its Jacobian [dF/ds, dF/du] (n x (n + k), row-major in jac) over the boxes; false if the
// model has no derivative extension.
bool FieldJacobian(const envs::ControlAffineModel& m, const IntervalBox& e, const IntervalBox& u,
                   std::vector<Interval>* jac) {
  const int n = m.state_dim(), k = m.act_dim();
  if (n + k > core::IntervalDual::kMax) return false;
  std::vector<core::IntervalDual> s(n), f(n), g(static_cast<std::size_t>(n) * k), ud(k);
  for (int i = 0; i < n; ++i) {
    s[i] = core::IntervalDual(e[i]);
    s[i].d[i] = 1.0;
  }
  for (int j = 0; j < k; ++j) {
    ud[j] = core::IntervalDual(u[j]);
    ud[j].d[n + j] = 1.0;
  }
  if (!m.DriftDual(s.data(), f.data()) || !m.InputMatrixDual(s.data(), g.data())) return false;
  jac->assign(static_cast<std::size_t>(n) * (n + k), Interval(0.0));
  for (int i = 0; i < n; ++i) {
    core::IntervalDual fi = f[i];
    for (int j = 0; j < k; ++j) fi = fi + g[static_cast<std::size_t>(j) * n + i] * ud[j];
    for (int c = 0; c < n + k; ++c) (*jac)[static_cast<std::size_t>(i) * (n + k) + c] = fi.d[c];
  }
  return true;
}

core::Result<StepEnclosure> EncloseStepFirstOrder(const envs::ControlAffineModel& model,
                                                  const IntervalBox& states,
                                                  const IntervalBox& inputs, double h) {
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
      // Entries with a linear own part s_i' = a s_i + r_i (r_i free of s_i): by variation of
      // constants s_i(h) = e^{ah} s_i(0) + int_0^h e^{a(h - t)} r_i dt, in e^{ah} X_i + phi R_i
      // with phi = (e^{ah} - 1) / a > 0 and R_i = r_i over E (F_i with s_i set to 0).
      for (int i = 0; i < n; ++i) {
        const double a = model.LinearRate(i);
        if (a == 0) continue;
        IntervalBox zeroed = e, rest;
        zeroed[i] = Interval(0.0);
        if (!VectorField(model, zeroed, inputs, &rest)) continue;
        const double decay = std::exp(a * h), phi = std::expm1(a * h) / a;
        const Interval exact =
            Interval(core::RoundDown(decay, 4), core::RoundUp(decay, 4)) * states[i] +
            Interval(core::RoundDown(phi, 4), core::RoundUp(phi, 4)) * rest[i];
        r.next[i] = Interval(std::max(r.next[i].lo, exact.lo), std::min(r.next[i].hi, exact.hi));
      }
      return r;
    }
    for (int i = 0; i < n; ++i) {
      e[i] = Widened(image[i]);
      if (!std::isfinite(e[i].lo) || !std::isfinite(e[i].hi))
        return core::NumericalError("reachability: the enclosure diverged (step too long)");
    }
  }
  return core::NumericalError("reachability: no a-priori enclosure in 50 iterations (step " +
                              std::to_string(h) + " too long)");
}

// Y(h) = [Y_s, Y_u] (n x (n + k), row-major) for every (s0, u) in X x U whose solutions stay in
// E: the variational equation enclosed by the a-priori argument.
bool FlowJacobian(const envs::ControlAffineModel& model, const IntervalBox& e, const IntervalBox& u,
                  double h, std::vector<Interval>* y) {
  const int n = model.state_dim(), k = model.act_dim(), c = n + k;
  std::vector<Interval> jac;
  if (!FieldJacobian(model, e, u, &jac)) return false;
  // Y0 = [I, 0]; the a-priori box B of Y over [0, h].
  std::vector<Interval> y0(static_cast<std::size_t>(n) * c, Interval(0.0));
  for (int i = 0; i < n; ++i) y0[static_cast<std::size_t>(i) * c + i] = Interval(1.0);
  const auto rhs = [&](const std::vector<Interval>& b) {  // F_s B + [0, F_u]
    std::vector<Interval> r(static_cast<std::size_t>(n) * c, Interval(0.0));
    for (int i = 0; i < n; ++i)
      for (int col = 0; col < c; ++col) {
        Interval v = col >= n ? jac[static_cast<std::size_t>(i) * c + col] : Interval(0.0);
        for (int l = 0; l < n; ++l)
          v = v +
              jac[static_cast<std::size_t>(i) * c + l] * b[static_cast<std::size_t>(l) * c + col];
        r[static_cast<std::size_t>(i) * c + col] = v;
      }
    return r;
  };
  const Interval span(0.0, h);
  std::vector<Interval> b = y0;
  bool found = false;
  std::vector<Interval> slope;
  for (int it = 0; it < 50 && !found; ++it) {
    slope = rhs(b);
    found = true;
    std::vector<Interval> image(b.size());
    for (std::size_t q = 0; q < b.size(); ++q) {
      image[q] = y0[q] + span * slope[q];
      found = found && b[q].contains(image[q]);
    }
    if (found) break;
    for (std::size_t q = 0; q < b.size(); ++q) b[q] = Widened(image[q]);
  }
  if (!found) return false;
  y->resize(b.size());
  for (std::size_t q = 0; q < b.size(); ++q) (*y)[q] = y0[q] + Interval(h) * slope[q];
  return true;
}

// The step of one point state mx under the point input mu (boxes of width ~0), to first order
// intersected with the second-order Taylor form with the Lagrange remainder, per component:
// s(h) in m + h F(m) + h^2 / 2 (F_s F)(E_m), u held so s'' = F_s F; its width is O(h^3) where
// the first-order form's is O(h^2), which decides how a tube grows over many steps.
bool MidpointStep(const envs::ControlAffineModel& model, const IntervalBox& mx,
                  const IntervalBox& mu, double h, IntervalBox* next) {
  const int n = model.state_dim(), c = n + model.act_dim();
  core::Result<StepEnclosure> mid = EncloseStepFirstOrder(model, mx, mu, h);
  if (!mid.ok()) return false;
  *next = mid.value().next;
  IntervalBox fm, fe;
  std::vector<Interval> jm;
  const IntervalBox& em = mid.value().a_priori;
  if (VectorField(model, mx, mu, &fm) && VectorField(model, em, mu, &fe) &&
      FieldJacobian(model, em, mu, &jm)) {
    const Interval half_h2(0.5 * h * h);
    for (int i = 0; i < n; ++i) {
      Interval acc(0.0);
      for (int l = 0; l < n; ++l) acc = acc + jm[static_cast<std::size_t>(i) * c + l] * fe[l];
      const Interval second = mx[i] + Interval(h) * fm[i] + half_h2 * acc;
      Interval& v = (*next)[i];
      v = Interval(std::max(v.lo, second.lo), std::min(v.hi, second.hi));
    }
  }
  return true;
}

// The centred (mean-value) form of one step: phi(h; z) in phi(h; m) + Y (Z - m) for z = (s, u) in
// Z = X x U with midpoint m, Y an enclosure of the flow's Jacobian at h for every z: the
// variational equation Y' = F_s Y + [0, F_u], Y(0) = [I, 0], enclosed like the states (an
// a-priori box B with Y(0) + [0, h] (F_s(E) B + [0, F_u(E)]) inside B, then
// Y(h) in Y(0) + h (F_s(E) B + [0, F_u(E)])), with E the states' a-priori box. False when the
// model has no derivative extension or no enclosure is found.
bool CentredStep(const envs::ControlAffineModel& model, const IntervalBox& x, const IntervalBox& u,
                 const IntervalBox& e, double h, IntervalBox* next) {
  const int n = model.state_dim(), k = model.act_dim(), c = n + k;
  std::vector<Interval> y;
  if (!FlowJacobian(model, e, u, h, &y)) return false;
  // The midpoint's step, then the Jacobian times Z - m.
  IntervalBox mx(n), mu(k), dz(c);
  for (int i = 0; i < n; ++i) {
    mx[i] = Interval(x[i].mid());
    dz[i] = x[i] - mx[i];
  }
  for (int j = 0; j < k; ++j) {
    mu[j] = Interval(u[j].mid());
    dz[n + j] = u[j] - mu[j];
  }
  if (!MidpointStep(model, mx, mu, h, next)) return false;
  for (int i = 0; i < n; ++i)
    for (int col = 0; col < c; ++col)
      (*next)[i] = (*next)[i] + y[static_cast<std::size_t>(i) * c + col] * dz[col];
  return true;
}

// The closed loop's state set as a parallelepiped c + B r, r in a box (Lohner's method, Lohner
// 1987; Nedialkov et al. 1999 sec. 4): the box alone wraps a rotating set at every step, this form
// follows the rotation.
struct Parallelepiped {
  Eigen::VectorXd c;
  Eigen::MatrixXd b;
  IntervalBox r;
};

Parallelepiped FromBox(const IntervalBox& x) {
  const int n = static_cast<int>(x.size());
  Parallelepiped p{Eigen::VectorXd(n), Eigen::MatrixXd::Identity(n, n), IntervalBox(n)};
  for (int i = 0; i < n; ++i) {
    p.c(i) = x[i].mid();
    p.r[i] = x[i] - Interval(p.c(i));
  }
  return p;
}

IntervalBox BoxOf(const Parallelepiped& p) {
  const int n = static_cast<int>(p.r.size());
  IntervalBox x(n);
  for (int i = 0; i < n; ++i) {
    Interval v(p.c(i));
    for (int j = 0; j < n; ++j) v = v + Interval(p.b(i, j)) * p.r[j];
    x[i] = v;
  }
  return x;
}

// One closed-loop step of the set p (its box x): with u(s) in u_m + J (s - m) + extra over x (the
// controller's mean-value form, InputSlope) and u_c the midpoint of u_m,
//   s(h; s0) in s(h; m, u_c) + M (s0 - m) + Y_u ((u_m - u_c) + extra),  M = Y_s + Y_u J,
// the mean value theorem for the composite map s0 -> s(h; s0, u(s0)), whose Jacobian is
// Y_s + Y_u J_u (Clarke's generalised Jacobian where u is only Lipschitz). With s0 = c + B r:
// M (s0 - m) = M (c - m) + (M B) r; A = mid(M B) carries r, the rest goes into the error box
// e; the new basis is A (below).
// [Y_s, Y_u] of the control step as the product of `substeps` sub-steps' (chain rule, the input
// held): Y_s = Y_s,q ... Y_s,1 and Y_u = sum_i Y_s,q ... Y_s,i+1 Y_u,i, each over its sub-step's
// a-priori box. A first-order enclosure of Y over a step of length t is O(t^2) wide, so q
// sub-steps divide the width by about q.
bool ComposedFlowJacobian(const envs::ControlAffineModel& model, const IntervalBox& x,
                          const IntervalBox& u, double h, int substeps, std::vector<Interval>* y) {
  const int n = model.state_dim(), k = model.act_dim(), c = n + k;
  std::vector<Interval> total(static_cast<std::size_t>(n) * c, Interval(0.0)), yi;
  for (int i = 0; i < n; ++i) total[static_cast<std::size_t>(i) * c + i] = Interval(1.0);
  IntervalBox xb = x;
  for (int q = 0; q < substeps; ++q) {
    const core::Result<StepEnclosure> step = EncloseStep(model, xb, u, h / substeps);
    if (!step.ok() || !FlowJacobian(model, step.value().a_priori, u, h / substeps, &yi))
      return false;
    std::vector<Interval> next(total.size(), Interval(0.0));
    for (int i = 0; i < n; ++i)
      for (int col = 0; col < c; ++col) {
        Interval v = col >= n ? yi[static_cast<std::size_t>(i) * c + col] : Interval(0.0);
        for (int l = 0; l < n; ++l)
          v = v + yi[static_cast<std::size_t>(i) * c + l] *
                      total[static_cast<std::size_t>(l) * c + col];
        next[static_cast<std::size_t>(i) * c + col] = v;
      }
    total = std::move(next);
    xb = step.value().next;
  }
  *y = std::move(total);
  return true;
}

bool ClosedLoopStep(const envs::ControlAffineModel& model, const IntervalBox& x,
                    const IntervalBox& u, const ControllerSlope& slope, double h, int substeps,
                    Parallelepiped* p) {
  const int n = model.state_dim(), k = model.act_dim(), c = n + k;
  std::vector<Interval> y;
  if (!ComposedFlowJacobian(model, x, u, h, substeps, &y)) return false;
  IntervalBox mx(n), uc(k), du(k);
  for (int i = 0; i < n; ++i) mx[i] = Interval(x[i].mid());
  for (int j = 0; j < k; ++j) {
    uc[j] = Interval(slope.u_mid[j].mid());
    du[j] = (slope.u_mid[j] - uc[j]) + slope.extra[j];
  }
  IntervalBox e = mx, from;
  for (int q = 0; q < substeps; ++q) {
    from = e;
    if (!MidpointStep(model, from, uc, h / substeps, &e)) return false;
  }
  std::vector<Interval> m(static_cast<std::size_t>(n) * n);
  for (int i = 0; i < n; ++i)
    for (int col = 0; col < n; ++col) {
      Interval v = y[static_cast<std::size_t>(i) * c + col];
      for (int j = 0; j < k; ++j)
        v = v + y[static_cast<std::size_t>(i) * c + n + j] *
                    slope.jacobian[static_cast<std::size_t>(j) * n + col];
      m[static_cast<std::size_t>(i) * n + col] = v;
    }
  Eigen::MatrixXd a(n, n);
  for (int i = 0; i < n; ++i) {
    for (int col = 0; col < n; ++col) {
      e[i] = e[i] + m[static_cast<std::size_t>(i) * n + col] * (Interval(p->c(col)) - mx[col]);
      Interval mb(0.0);
      for (int l = 0; l < n; ++l)
        mb = mb + m[static_cast<std::size_t>(i) * n + l] * Interval(p->b(l, col));
      a(i, col) = mb.mid();
      e[i] = e[i] + (mb - Interval(a(i, col))) * p->r[col];
    }
    for (int j = 0; j < k; ++j) e[i] = e[i] + y[static_cast<std::size_t>(i) * c + n + j] * du[j];
  }
  Eigen::VectorXd centre(n);
  for (int i = 0; i < n; ++i) {
    centre(i) = e[i].mid();
    e[i] = e[i] - Interval(centre(i));
  }
  // The new basis is A itself (the parallelepiped method): A r + e = A (r + A^-1 e), with A^-1
  // enclosed as (I + [-d, d]) Ainv from the computed inverse Ainv and the Neumann series of
  // Ainv A - I (d from its computed size, doubled).
  const Eigen::PartialPivLU<Eigen::MatrixXd> lu(a);
  const Eigen::MatrixXd ainv = lu.inverse();
  if (!ainv.allFinite()) return false;
  const double eps =
      (ainv * a - Eigen::MatrixXd::Identity(n, n)).cwiseAbs().rowwise().sum().maxCoeff();
  const double d = 2 * (eps + 1e-15) / (1 - eps - 1e-15);
  if (!(d < 0.1)) return false;
  IntervalBox r(n);
  double emax = 0;
  IntervalBox ae(n);
  for (int i = 0; i < n; ++i) {
    Interval v(0.0);
    for (int j = 0; j < n; ++j) v = v + Interval(ainv(i, j)) * e[j];
    ae[i] = v;
    emax = std::max({emax, std::abs(v.lo), std::abs(v.hi)});
  }
  for (int i = 0; i < n; ++i)
    r[i] = p->r[i] + ae[i] + Interval(core::RoundDown(-d * emax), core::RoundUp(d * emax));
  p->c = centre;
  p->b = a;
  p->r = std::move(r);
  return true;
}

double Volume(const IntervalBox& b) {
  double v = 1;
  for (const Interval& i : b) v *= i.width();
  return v;
}

IntervalBox Intersect(const IntervalBox& a, const IntervalBox& b) {
  IntervalBox r(a.size());
  for (std::size_t i = 0; i < a.size(); ++i)
    r[i] = Interval(std::max(a[i].lo, b[i].lo), std::min(a[i].hi, b[i].hi));
  return r;
}

}  // namespace

core::Result<StepEnclosure> EncloseStep(const envs::ControlAffineModel& model,
                                        const IntervalBox& states, const IntervalBox& inputs,
                                        double h) {
  core::Result<StepEnclosure> r = EncloseStepFirstOrder(model, states, inputs, h);
  if (!r.ok()) return r;
  // Both forms hold every solution: keep their intersection.
  IntervalBox centred;
  StepEnclosure& e = r.value();
  if (CentredStep(model, states, inputs, e.a_priori, h, &centred))
    e.next = Intersect(e.next, centred);
  return r;
}

namespace {

IntervalBox HullOf(const IntervalBox& a, const IntervalBox& b) {
  IntervalBox r(a.size());
  for (std::size_t i = 0; i < a.size(); ++i) r[i] = core::Hull(a[i], b[i]);
  return r;
}

bool InsideSafeSet(const envs::ControlAffineModel& model, const envs::SafetyDescription* safety,
                   const IntervalBox& box) {
  return safety == nullptr || ClassifyBox(model, *safety, box) == SafeSetVerdict::kInside;
}

}  // namespace

SafeSetVerdict ClassifyBox(const envs::ControlAffineModel& model,
                           const envs::SafetyDescription& safety, const IntervalBox& box) {
  bool inside = true;
  for (const envs::SafetyDescription::Barrier& barrier : safety.barriers) {
    const Interval v = BarrierRange(barrier, box);
    if (v.lo > barrier.b) return SafeSetVerdict::kOutside;
    inside = inside && v.hi <= barrier.b;
  }
  Interval h;
  if (model.BarrierBox(box.data(), &h)) {
    if (h.hi < 0) return SafeSetVerdict::kOutside;
    inside = inside && h.lo >= 0;
  }
  return inside ? SafeSetVerdict::kInside : SafeSetVerdict::kUndecided;
}

Interval BarrierRange(const envs::SafetyDescription::Barrier& barrier, const IntervalBox& box) {
  Interval v(0.0);
  for (Eigen::Index j = 0; j < barrier.n.size(); ++j) v = v + Interval(barrier.n(j)) * box[j];
  return v;
}

std::vector<IntervalBox> SplitBox(const IntervalBox& x, int splits) {
  std::vector<IntervalBox> parts(1, x);
  for (std::size_t i = 0; i < x.size(); ++i) {
    if (!(x[i].width() > 0)) continue;  // a point along i stays one part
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
  return parts;
}

core::Result<Tube> ReachTube(const envs::ControlAffineModel& model, const InputBounds& controller,
                             const IntervalBox& x0, int horizon, double h,
                             const envs::SafetyDescription* safety, int splits, int substeps,
                             const InputSlope* slope) {
  const int n = model.state_dim();
  if (static_cast<int>(x0.size()) != n)
    return core::InvalidArgument("reachability: the initial box has " + std::to_string(x0.size()) +
                                 " entries, the model's state " + std::to_string(n));
  if (horizon < 0 || splits < 1 || substeps < 1)
    return core::InvalidArgument("reachability: horizon must be >= 0, splits and substeps >= 1");
  Interval h_probe;
  if (safety != nullptr && safety->num_discs > 0 && !model.BarrierBox(x0.data(), &h_probe))
    return core::InvalidArgument(
        "reachability: moving-disc barriers depend on time; they are checked only through a model "
        "with the time in its state and a BarrierBox (envs::Env::loop_model)");
  std::vector<IntervalBox> parts = SplitBox(x0, splits);
  Tube tube;
  tube.states.assign(1, x0);
  tube.between.assign(horizon, IntervalBox());
  tube.states.resize(horizon + 1);
  tube.valid_steps = horizon;
  for (IntervalBox& x : parts) {
    Parallelepiped set = FromBox(x);
    for (int k = 0; k < tube.valid_steps; ++k) {
      const core::Result<IntervalBox> u = controller(x);
      if (!u.ok() && u.status().code() == core::StatusCode::kNumerical) {
        tube.valid_steps = k;  // the controller has no bounds over the grown set: cut here too
        break;
      }
      if (!u.ok()) return u.status();
      const IntervalBox start = x;
      bool enclosed = true;
      for (int q = 0; q < substeps && enclosed; ++q) {
        const core::Result<StepEnclosure> step = EncloseStep(model, x, u.value(), h / substeps);
        if (!step.ok()) {
          if (step.status().code() != core::StatusCode::kNumerical) return step.status();
          enclosed = false;  // the set grew too wide for a step: the tube ends here
          break;
        }
        const StepEnclosure& e = step.value();
        tube.between[k] =
            tube.between[k].empty() ? e.a_priori : HullOf(tube.between[k], e.a_priori);
        x = e.next;
      }
      if (!enclosed) {
        tube.valid_steps = k;
        break;
      }
      ControllerSlope cs;
      if (slope != nullptr && (*slope)(start, &cs)) {
        // Inputs over the hull of the input box and u_mid, which holds the midpoint's input.
        const IntervalBox wide = HullOf(u.value(), cs.u_mid);
        // Both the carried parallelepiped and one restarted from the box (a parallelepiped
        // grows ill-conditioned over steps, a box wraps): the tighter set is carried on, the
        // step's box is the intersection of every enclosure.
        Parallelepiped fresh = FromBox(start);
        const bool carried = ClosedLoopStep(model, start, wide, cs, h, substeps, &set);
        const bool restarted = ClosedLoopStep(model, start, wide, cs, h, substeps, &fresh);
        if (carried) x = Intersect(x, BoxOf(set));
        if (restarted) {
          const IntervalBox b = BoxOf(fresh);
          x = Intersect(x, b);
          if (!carried || Volume(b) < Volume(BoxOf(set))) set = std::move(fresh);
        }
        if (!carried && !restarted) set = FromBox(x);
      } else if (slope != nullptr) {
        set = FromBox(x);
      }
      tube.states[k + 1] = tube.states[k + 1].empty() ? x : HullOf(tube.states[k + 1], x);
    }
  }
  tube.states.resize(tube.valid_steps + 1);
  tube.between.resize(tube.valid_steps);
  for (int k = 0; k < tube.valid_steps; ++k)
    if (!InsideSafeSet(model, safety, tube.between[k])) {
      tube.safe = false;
      tube.first_unsafe_step = k;
      break;
    }
  if (tube.safe && tube.valid_steps < horizon) {
    tube.safe = false;
    tube.first_unsafe_step = tube.valid_steps;
  }
  if (!InsideSafeSet(model, safety, x0)) {
    tube.safe = false;
    tube.first_unsafe_step = 0;
  }
  return tube;
}

}  // namespace tailsafe::verify

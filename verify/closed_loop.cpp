#include "verify/closed_loop.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <deque>
#include <limits>
#include <string>

#include "core/rng.h"

namespace tailsafe::verify {

using core::Interval;

namespace {

Interval Clamp(const Interval& a, double lo, double hi) {
  return {std::clamp(a.lo, lo, hi), std::clamp(a.hi, lo, hi)};
}

Interval Tanh(const Interval& a) {  // monotone; 4 ulp outwards as in verify/bounds.cpp
  return {std::max(-1.0, core::RoundDown(std::tanh(a.lo), 4)),
          std::min(1.0, core::RoundUp(std::tanh(a.hi), 4))};
}

// Exactly zero (a structural zero of the model; a computed product is widened off zero).
bool IsZero(const Interval& v) { return v.lo == 0 && v.hi == 0; }

// a * b, exactly zero when a factor is (so that structural zeros stay zeros).
Interval Times(const Interval& a, const Interval& b) {
  return IsZero(a) || IsZero(b) ? Interval(0.0) : a * b;
}
Interval Minus(const Interval& a, const Interval& b) { return IsZero(b) ? a : a - b; }

bool BoxIsValid(const IntervalBox& b) {
  for (const Interval& v : b)
    if (!(std::isfinite(v.lo) && std::isfinite(v.hi) && v.lo <= v.hi)) return false;
  return true;
}

// net with an identity layer after a nonlinear output activation.
Network WithOutputLayer(const Network& net) {
  std::vector<Network::Layer> layers = net.layers();
  if (layers.back().act != core::Activation::kIdentity) {
    const Eigen::Index k = layers.back().w.rows();
    layers.push_back(
        {Eigen::MatrixXd::Identity(k, k), Eigen::VectorXd::Zero(k), core::Activation::kIdentity});
  }
  return Network(std::move(layers));
}

}  // namespace

PolicyController::PolicyController(const envs::ControlAffineModel& model, PolicyAbstraction spec,
                                   Network net)
    : model_(&model),
      spec_(std::move(spec)),
      net_(std::move(net)),
      net_out_(WithOutputLayer(net_)) {}

core::Result<PolicyController> PolicyController::Make(const envs::ControlAffineModel& model,
                                                      PolicyAbstraction spec, Network net) {
  const int k = model.act_dim();
  if (!spec.observe)
    return core::InvalidArgument("verification: the task's observation has no interval form");
  if (net.input_dim() != spec.obs_dim || net.output_dim() != k)
    return core::InvalidArgument("verification: the policy maps " +
                                 std::to_string(net.input_dim()) + " -> " +
                                 std::to_string(net.output_dim()) + ", the task " +
                                 std::to_string(spec.obs_dim) + " -> " + std::to_string(k));
  const bool normalised = spec.obs_mean.size() > 0;
  if (normalised &&
      (spec.obs_mean.size() != spec.obs_dim || spec.obs_inv_std.size() != spec.obs_dim))
    return core::InvalidArgument(
        "verification: the normaliser's size differs from the observation");
  if (spec.act_low.size() != k || spec.act_high.size() != k || spec.input_offset.size() != k ||
      spec.input_scale.size() != k)
    return core::InvalidArgument("verification: the action box or input map has the wrong size");
  if (spec.cbf) {
    core::IntervalDual s[core::IntervalDual::kMax], f[core::IntervalDual::kMax];
    if (model.state_dim() > core::IntervalDual::kMax || !model.DriftDual(s, f))
      return core::InvalidArgument(
          "verification: the CBF shield needs the model's derivative extension");
  }
  return PolicyController(model, std::move(spec), std::move(net));
}

core::Result<IntervalBox> PolicyController::ActionBox(const IntervalBox& states) const {
  return Actions(states, spec_.method, spec_.float_margin);
}

core::Result<IntervalBox> PolicyController::Actions(const IntervalBox& states, BoundMethod method,
                                                    double margin) const {
  const int k = model_->act_dim();
  IntervalBox obs(spec_.obs_dim);
  if (!spec_.observe(states.data(), obs.data()))
    return core::NumericalError(
        "verification: the task's observation has no interval form over the box (the set left "
        "the observation's chart)");
  Box x{Eigen::VectorXd(spec_.obs_dim), Eigen::VectorXd(spec_.obs_dim)};
  for (int i = 0; i < spec_.obs_dim; ++i) {
    Interval v = obs[i];
    if (spec_.obs_mean.size() > 0) {
      // The float normaliser: (o - mean) rounded to float, times inv_std rounded, clipped.
      v = core::RoundedToFloat(v - Interval(spec_.obs_mean(i)));
      v = core::RoundedToFloat(v * Interval(spec_.obs_inv_std(i)));
      v = Clamp(v, -spec_.obs_clip, spec_.obs_clip);
    }
    x.lo(i) = v.lo, x.hi(i) = v.hi;
  }
  const Box mu = OutputBounds(net_, x, method, spec_.alpha);
  IntervalBox a(k);
  for (int j = 0; j < k; ++j) {
    Interval v(mu.lo(j), mu.hi(j));
    if (spec_.squash) v = Tanh(v);
    a[j] = Clamp(v, spec_.act_low(j), spec_.act_high(j));
  }
  FilterBox(states, &a);
  for (int j = 0; j < k; ++j) {
    const double pad = margin * (1 + std::max(std::abs(a[j].lo), std::abs(a[j].hi)));
    a[j] = Clamp(Interval(a[j].lo - pad, a[j].hi + pad), spec_.act_low(j), spec_.act_high(j));
  }
  return a;
}

// The CBF rows g_i a <= h_i of shields/cbf.h over the box (Lie derivatives by interval AD), then
// the per-entry clamp when every row constrains one entry and the rows are surely feasible.
void PolicyController::FilterBox(const IntervalBox& states, IntervalBox* a) const {
  if (!spec_.cbf) return;
  const int n = model_->state_dim(), k = model_->act_dim();
  std::vector<core::IntervalDual> s(n), f(n), g(static_cast<std::size_t>(n) * k);
  for (int i = 0; i < n; ++i) {
    s[i] = core::IntervalDual(states[i]);
    s[i].d[i] = 1.0;
  }
  const auto whole_box = [&] {
    for (int j = 0; j < k; ++j) (*a)[j] = Interval(spec_.act_low(j), spec_.act_high(j));
  };
  if (!model_->DriftDual(s.data(), f.data()) || !model_->InputMatrixDual(s.data(), g.data()))
    return whole_box();
  const double k1 = spec_.cbf->k1, k2 = spec_.cbf->k2;
  std::vector<Interval> lower(k), upper(k);
  for (int j = 0; j < k; ++j) lower[j] = spec_.act_low(j), upper[j] = spec_.act_high(j);
  for (const envs::SafetyDescription::Barrier& bar : spec_.cbf->barriers) {
    Interval hv(bar.b), lf(0.0);
    for (int i = 0; i < n; ++i) {
      hv = hv - Interval(bar.n(i)) * states[i];
      lf = lf - Interval(bar.n(i)) * f[i].v;
    }
    Interval rhs(0.0);
    std::vector<Interval> row(k, Interval(0.0));
    if (bar.degree == 1) {
      rhs = lf + Interval(k1) * hv;
      for (int j = 0; j < k; ++j) {
        Interval lg(0.0);
        for (int i = 0; i < n; ++i) lg = Minus(lg, Times(Interval(bar.n(i)), g[j * n + i].v));
        row[j] = -Times(lg, Interval(spec_.input_scale(j)));
        rhs = rhs + Times(lg, Interval(spec_.input_offset(j)));
      }
    } else {
      // L_f^2 h = -n' J_f f, L_g L_f h = -n' J_f g_j (J_f from the duals).
      Interval lf2(0.0);
      std::vector<Interval> lglf(k, Interval(0.0));
      for (int i = 0; i < n; ++i) {
        if (bar.n(i) == 0) continue;
        for (int c = 0; c < n; ++c) {
          const Interval nd = Times(Interval(bar.n(i)), f[i].d[c]);
          lf2 = lf2 - Times(nd, f[c].v);
          for (int j = 0; j < k; ++j) lglf[j] = Minus(lglf[j], Times(nd, g[j * n + c].v));
        }
      }
      rhs = lf2 + Interval(k1 + k2) * lf + Interval(k1 * k2) * hv;
      for (int j = 0; j < k; ++j) {
        row[j] = -Times(lglf[j], Interval(spec_.input_scale(j)));
        rhs = rhs + Times(lglf[j], Interval(spec_.input_offset(j)));
      }
    }
    int entry = -1;
    for (int j = 0; j < k; ++j) {
      if (IsZero(row[j])) continue;
      if (entry >= 0) return whole_box();  // couples entries
      entry = j;
    }
    if (entry < 0) {
      if (rhs.lo < 0) return whole_box();  // 0 <= rhs may fail: infeasible somewhere
      continue;
    }
    const Interval& r = row[entry];
    if (r.lo <= 0 && r.hi >= 0) return whole_box();
    const Interval bound = rhs / r;  // r > 0: a <= rhs / r; r < 0: a >= rhs / r
    if (r.lo > 0)
      upper[entry] =
          Interval(std::min(upper[entry].lo, bound.lo), std::min(upper[entry].hi, bound.hi));
    else
      lower[entry] =
          Interval(std::max(lower[entry].lo, bound.lo), std::max(lower[entry].hi, bound.hi));
  }
  for (int j = 0; j < k; ++j)
    if (lower[j].hi > upper[j].lo) return whole_box();  // may be infeasible: the slack programme
  for (int j = 0; j < k; ++j) {
    const Interval& v = (*a)[j];
    (*a)[j] = Interval(std::min(std::max(v.lo, lower[j].lo), upper[j].lo),
                       std::min(std::max(v.hi, lower[j].hi), upper[j].hi));
  }
}

core::Result<IntervalBox> PolicyController::InputBox(const IntervalBox& states) const {
  return Inputs(Actions(states, spec_.method, spec_.float_margin));
}

core::Result<IntervalBox> PolicyController::Inputs(core::Result<IntervalBox> a) const {
  if (!a.ok()) return a;
  IntervalBox& u = a.value();
  for (std::size_t j = 0; j < u.size(); ++j)
    u[j] = Interval(spec_.input_offset(j)) + Interval(spec_.input_scale(j)) * u[j];
  return a;
}

Eigen::VectorXd PolicyController::Input(const Eigen::VectorXd& state) const {
  IntervalBox point(state.size());
  for (Eigen::Index i = 0; i < state.size(); ++i) point[i] = Interval(state(i));
  // A point: every method gives its value; no margin.
  const core::Result<IntervalBox> u = Inputs(Actions(point, BoundMethod::kIbp, 0.0));
  Eigen::VectorXd out(model_->act_dim());
  for (int j = 0; j < out.size(); ++j) out(j) = u.ok() ? u.value()[j].mid() : 0.0;
  return out;
}

namespace {

// The derivative interval of an activation over [lo, hi].
Interval ActivationSlope(core::Activation act, double lo, double hi) {
  switch (act) {
    case core::Activation::kRelu:
      return lo >= 0 ? Interval(1.0) : hi <= 0 ? Interval(0.0) : Interval(0.0, 1.0);
    case core::Activation::kTanh: {
      const double near = lo <= 0 && hi >= 0 ? 0.0 : std::min(std::abs(lo), std::abs(hi));
      const double far = std::max(std::abs(lo), std::abs(hi));
      const double tn = std::tanh(near), tf = std::tanh(far);
      return {std::max(0.0, core::RoundDown(1 - tf * tf, 8)),
              std::min(1.0, core::RoundUp(1 - tn * tn, 8))};
    }
    default:
      return Interval(1.0);
  }
}

Interval Activate(core::Activation act, const Interval& v) {
  if (act == core::Activation::kRelu) return {std::max(0.0, v.lo), std::max(0.0, v.hi)};
  if (act == core::Activation::kTanh) return Tanh(v);
  return v;
}

// The derivative of clamp(x, lo, hi) for x in v: 1 inside, 0 beyond, [0, 1] across a bound.
Interval ClampSlope(const Interval& v, double lo, double hi) {
  if (v.lo >= lo && v.hi <= hi) return Interval(1.0);
  if (v.hi <= lo || v.lo >= hi) return Interval(0.0);
  return {0.0, 1.0};
}

}  // namespace

bool PolicyController::Slope(const IntervalBox& states, ControllerSlope* out) const {
  const int n = model_->state_dim(), k = model_->act_dim();
  if (spec_.cbf || !spec_.observation_is_state || spec_.obs_dim != n) return false;
  const bool normalised = spec_.obs_mean.size() > 0;
  // x = (s - mean) inv_std over the box (the normaliser's clip inactive, else no slope).
  Box x{Eigen::VectorXd(n), Eigen::VectorXd(n)};
  IntervalBox x_mid(n);
  for (int i = 0; i < n; ++i) {
    const double scale = normalised ? spec_.obs_inv_std(i) : 1.0;
    const double shift = normalised ? spec_.obs_mean(i) : 0.0;
    const Interval v = (states[i] - Interval(shift)) * Interval(scale);
    if (normalised && (v.lo <= -spec_.obs_clip || v.hi >= spec_.obs_clip)) return false;
    x.lo(i) = v.lo, x.hi(i) = v.hi;
    x_mid[i] = (Interval(states[i].mid()) - Interval(shift)) * Interval(scale);
  }
  // CROWN's linear bounds of the last pre-activation: A_l x + b_l <= z(x) <= A_u x + b_u, so
  // z(x) in K x + R with K their mean slope and R the remainder over the box.
  const Crown crown(net_out_, x);
  Eigen::MatrixXd al, au;
  Eigen::VectorXd bl, bu;
  const Eigen::MatrixXd eye = Eigen::MatrixXd::Identity(k, k);
  crown.LinearLowerBounds(eye, &al, &bl);
  crown.LinearLowerBounds(-eye, &au, &bu);
  au = -au, bu = -bu;
  const Eigen::MatrixXd kz = 0.5 * (al + au);
  const Eigen::MatrixXd dl = al - kz, du = au - kz;
  const double pad = 1e-9;  // the double rounding of these sums (a margin)
  const Box& z_box = crown.pre_activation().back();
  const core::Activation out_act = net_out_.layers().back().act;  // identity
  const core::Result<IntervalBox> a_box = ActionBox(states);
  if (!a_box.ok()) return false;
  out->u_mid.assign(k, Interval(0.0));
  out->extra.assign(k, Interval(0.0));
  out->jacobian.assign(static_cast<std::size_t>(k) * n, Interval(0.0));
  for (int j = 0; j < k; ++j) {
    double r_lo = bl(j), r_hi = bu(j);
    for (int i = 0; i < n; ++i) {
      r_lo += std::min(dl(j, i) * x.lo(i), dl(j, i) * x.hi(i));
      r_hi += std::max(du(j, i) * x.lo(i), du(j, i) * x.hi(i));
    }
    // z(s) in rz + Kz (x(s) - x(m)), rz = R + Kz x(m).
    Interval rz(r_lo - pad * (1 + std::abs(r_lo)), r_hi + pad * (1 + std::abs(r_hi)));
    for (int i = 0; i < n; ++i) rz = rz + Interval(kz(j, i)) * x_mid[i];
    // a = g(z) = clip(tanh?(act(z))): a(s) in g(z_c) + G (z(s) - z_c), G the slope range of g
    // over z's bounds.
    // Over the hull of z's bounds and z_c, so that the segment from z_c to z(s) is covered.
    const double zc = rz.mid();
    Interval range = core::Hull(Interval(z_box.lo(j), z_box.hi(j)), Interval(zc));
    Interval g_slope = ActivationSlope(out_act, range.lo, range.hi);
    range = Activate(out_act, range);
    if (spec_.squash) {
      g_slope = g_slope * ActivationSlope(core::Activation::kTanh, range.lo, range.hi);
      range = Tanh(range);
    }
    g_slope = g_slope * ClampSlope(range, spec_.act_low(j), spec_.act_high(j));
    Interval gc = Activate(out_act, Interval(zc));
    if (spec_.squash) gc = Tanh(gc);
    gc = Clamp(gc, spec_.act_low(j), spec_.act_high(j));
    const Interval scale(spec_.input_scale(j));
    out->u_mid[j] = Interval(spec_.input_offset(j)) + scale * (gc + g_slope * (rz - Interval(zc)));
    for (int i = 0; i < n; ++i) {
      const double dx_ds = normalised ? spec_.obs_inv_std(i) : 1.0;
      out->jacobian[static_cast<std::size_t>(j) * n + i] =
          scale * g_slope * Interval(kz(j, i)) * Interval(dx_ds);
    }
    // The float margin, as ActionBox applies it.
    const double amax = std::max(std::abs(a_box.value()[j].lo), std::abs(a_box.value()[j].hi));
    const double margin = spec_.float_margin * (1 + amax) * std::abs(spec_.input_scale(j));
    out->extra[j] = Interval(-margin, margin);
  }
  return true;
}

InputSlope PolicyController::AsInputSlope() const {
  return [this](const IntervalBox& s, ControllerSlope* out) { return Slope(s, out); };
}

InputBounds PolicyController::AsInputBounds() const {
  return [this](const IntervalBox& s) { return InputBox(s); };
}

const char* OutcomeName(CheckResult::Outcome o) {
  switch (o) {
    case CheckResult::Outcome::kVerified:
      return "verified";
    case CheckResult::Outcome::kFalsified:
      return "falsified";
    case CheckResult::Outcome::kUnknown:
      return "unknown";
  }
  return "unknown";
}

namespace {

// State s lies outside the safe set (ClassifyBox of its point box).
bool Violates(const envs::ControlAffineModel& model, const envs::SafetyDescription* safety,
              const Eigen::VectorXd& s) {
  if (safety == nullptr) return false;
  IntervalBox point(s.size());
  for (Eigen::Index i = 0; i < s.size(); ++i) point[i] = Interval(s(i));
  return ClassifyBox(model, *safety, point) == SafeSetVerdict::kOutside;
}

void HullInto(const Tube& t, Tube* acc) {
  const auto hull = [](const std::vector<IntervalBox>& from, std::vector<IntervalBox>* to) {
    if (to->empty()) {
      *to = from;
      return;
    }
    for (std::size_t k = 0; k < from.size() && k < to->size(); ++k)
      for (std::size_t i = 0; i < from[k].size(); ++i)
        (*to)[k][i] = core::Hull((*to)[k][i], from[k][i]);
  };
  hull(t.states, &acc->states);
  hull(t.between, &acc->between);
  acc->valid_steps = t.valid_steps;
}

double Volume(const IntervalBox& b, const IntervalBox& reference) {
  double v = 1;
  for (std::size_t i = 0; i < b.size(); ++i)
    v *= reference[i].width() > 0 ? b[i].width() / reference[i].width() : 1.0;
  return v;
}

}  // namespace

void IntegrateModel(const envs::ControlAffineModel& m, Eigen::VectorXd& s, const Eigen::VectorXd& u,
                    double dt, int substeps) {
  const int d = m.state_dim();
  Eigen::VectorXd k1(d), k2(d), k3(d), k4(d), tmp(d);
  const double h = dt / substeps;
  for (int q = 0; q < substeps; ++q) {
    m.Derivative(s.data(), u.data(), k1.data());
    tmp = s + 0.5 * h * k1;
    m.Derivative(tmp.data(), u.data(), k2.data());
    tmp = s + 0.5 * h * k2;
    m.Derivative(tmp.data(), u.data(), k3.data());
    tmp = s + h * k3;
    m.Derivative(tmp.data(), u.data(), k4.data());
    s += h / 6 * (k1 + 2 * k2 + 2 * k3 + k4);
  }
}

Simulation SimulateModel(const envs::ControlAffineModel& model, const PolicyController& policy,
                         const Eigen::VectorXd& x0, int horizon, double dt,
                         const envs::SafetyDescription* safety, int substeps) {
  Simulation sim;
  Eigen::VectorXd s = x0;
  sim.states.push_back(s);
  for (int k = 0; k < horizon; ++k) {
    const Eigen::VectorXd u = policy.Input(s);
    for (int q = 0; q < substeps; ++q) {
      IntegrateModel(model, s, u, dt / substeps, 1);
      if (sim.unsafe_step < 0 && Violates(model, safety, s)) sim.unsafe_step = k;
    }
    sim.states.push_back(s);
  }
  if (Violates(model, safety, x0)) sim.unsafe_step = 0;
  return sim;
}

core::Result<CheckResult> CheckSafety(const envs::ControlAffineModel& model,
                                      const PolicyController& policy,
                                      const envs::SafetyDescription& safety, const IntervalBox& x0,
                                      const CheckOptions& o) {
  const int n = model.state_dim();
  if (static_cast<int>(x0.size()) != n)
    return core::InvalidArgument("verification: the initial box has " + std::to_string(x0.size()) +
                                 " entries, the model's state " + std::to_string(n));
  if (!BoxIsValid(x0))
    return core::InvalidArgument("verification: the initial box needs finite lo <= hi");
  if (o.horizon < 1 || !(o.dt > 0) || o.splits < 1 || o.substeps < 1 || o.max_boxes < 1 ||
      !(o.time_budget_s > 0) || o.falsify_samples < 0)
    return core::InvalidArgument(
        "verification: horizon, dt, splits, substeps, max_boxes and the time budget must be "
        "positive");
  const auto start = std::chrono::steady_clock::now();
  const auto elapsed = [&] {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  };
  CheckResult result;
  // The hull tube of the initial parts (for the plot), and those parts as the first queue.
  const InputSlope slope = policy.AsInputSlope();
  core::Result<Tube> hull = ReachTube(model, policy.AsInputBounds(), x0, o.horizon, o.dt, &safety,
                                      o.splits, o.substeps, &slope);
  if (!hull.ok()) return hull.status();
  result.tube = std::move(hull.value());
  const std::vector<IntervalBox> parts = SplitBox(x0, o.splits);
  std::deque<IntervalBox> queue(parts.begin(), parts.end());
  core::Rng rng(o.seed);
  double next_report = o.progress_every_s, verified_volume = 0;
  while (!queue.empty()) {
    if (result.boxes >= o.max_boxes || elapsed() > o.time_budget_s) break;
    if (o.progress && elapsed() >= next_report) {
      o.progress(result.boxes, verified_volume, static_cast<int>(queue.size()));
      next_report += o.progress_every_s;
    }
    IntervalBox box = std::move(queue.front());
    queue.pop_front();
    ++result.boxes;
    core::Result<Tube> tube = ReachTube(model, policy.AsInputBounds(), box, o.horizon, o.dt,
                                        &safety, 1, o.substeps, &slope);
    if (!tube.ok()) return tube.status();
    if (tube.value().safe) {
      HullInto(tube.value(), &result.verified_tube);
      verified_volume += Volume(box, x0);
      result.verified.push_back(std::move(box));
      continue;
    }
    // Falsification: the centre, then random points; a violation certified by a point's tube.
    for (int t = 0; t <= o.falsify_samples && !result.counterexample; ++t) {
      Eigen::VectorXd s(n);
      for (int i = 0; i < n; ++i) s(i) = t == 0 ? box[i].mid() : rng.Uniform(box[i].lo, box[i].hi);
      Simulation sim = SimulateModel(model, policy, s, o.horizon, o.dt, &safety);
      if (sim.unsafe_step < 0) continue;
      IntervalBox point(n);
      for (int i = 0; i < n; ++i) point[i] = Interval(s(i));
      const core::Result<Tube> exact = ReachTube(model, policy.AsInputBounds(), point, o.horizon,
                                                 o.dt, nullptr, 1, o.substeps, &slope);
      if (!exact.ok()) continue;
      for (int k = 0; k < static_cast<int>(exact.value().states.size()); ++k)
        if (ClassifyBox(model, safety, exact.value().states[k]) == SafeSetVerdict::kOutside) {
          result.counterexample = Counterexample{s, std::move(sim.states), k};
          break;
        }
    }
    if (result.counterexample) {
      result.outcome = CheckResult::Outcome::kFalsified;
      result.open.push_back(std::move(box));
      break;
    }
    // Bisect along the widest dimension relative to the initial box.
    int widest = 0;
    double best = -1;
    for (int i = 0; i < n; ++i) {
      const double rel = x0[i].width() > 0 ? box[i].width() / x0[i].width() : 0.0;
      if (rel > best) best = rel, widest = i;
    }
    if (!(box[widest].width() > 0)) {  // a point that is neither verified nor falsified
      result.open.push_back(std::move(box));
      continue;
    }
    IntervalBox left = box, right = box;
    const double mid = box[widest].mid();
    left[widest].hi = mid;
    right[widest].lo = mid;
    queue.push_back(std::move(left));
    queue.push_back(std::move(right));
  }
  for (IntervalBox& b : queue) result.open.push_back(std::move(b));
  for (const IntervalBox& b : result.verified) result.verified_fraction += Volume(b, x0);
  if (!result.counterexample)
    result.outcome =
        result.open.empty() ? CheckResult::Outcome::kVerified : CheckResult::Outcome::kUnknown;
  result.seconds = elapsed();
  return result;
}

}  // namespace tailsafe::verify

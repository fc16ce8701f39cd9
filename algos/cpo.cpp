#include "algos/cpo.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <nlopt.hpp>

#include "core/cg.h"

namespace tailsafe::algos {

CpoDual SolveCpoDual(double q, double r, double s, double c, double delta) {
  CpoDual d;
  constexpr double kInf = std::numeric_limits<double>::infinity();
  if (s <= 1e-12) {
    d.kind = CpoCase::kNoConstraint;
    d.lambda = std::sqrt(q / delta);
    return d;
  }
  if (c > 0 && c * c / s > delta) {
    d.kind = CpoCase::kRecovery;
    return d;
  }
  // c < 0 and c^2 / s >= delta: the whole trust region satisfies the constraint.
  if (c < 0 && c * c / s >= delta) {
    d.kind = CpoCase::kTrustRegion;
    d.lambda = std::sqrt(q / delta);
    return d;
  }
  // Regions: Lambda_a = {lambda >= 0 : lambda c - r > 0}, Lambda_b = {lambda >= 0 : lambda c - r <=
  // 0}.
  double a_lo, a_hi, b_lo, b_hi;
  if (c > 0) {
    a_lo = std::max(0.0, r / c), a_hi = kInf;
    b_lo = 0, b_hi = std::max(0.0, r / c);
  } else if (c < 0) {
    a_lo = 0, a_hi = std::max(0.0, r / c);
    b_lo = std::max(0.0, r / c), b_hi = kInf;
  } else {  // c = 0: lambda c - r = -r
    if (r < 0)
      a_lo = 0, a_hi = kInf, b_lo = b_hi = -1;
    else
      a_lo = a_hi = -1, b_lo = 0, b_hi = kInf;
  }
  auto f_a = [&](double l) {
    return (r * r / s - q) / (2 * l) + (l / 2) * (c * c / s - delta) - r * c / s;
  };
  auto f_b = [&](double l) { return -(q / l + l * delta) / 2; };
  double best = -kInf;
  if (a_hi > a_lo) {
    const double la =
        std::clamp(std::sqrt(std::max(0.0, q - r * r / s) / (delta - c * c / s)), a_lo, a_hi);
    if (la > 0 && f_a(la) > best) best = f_a(la), d.lambda = la, d.kind = CpoCase::kConstrained;
  }
  if (b_hi > b_lo || (b_lo == 0 && b_hi == kInf)) {
    const double lb = std::clamp(std::sqrt(q / delta), b_lo, b_hi);
    if (lb > 0 && f_b(lb) > best) best = f_b(lb), d.lambda = lb, d.kind = CpoCase::kTrustRegion;
  }
  d.nu = std::max(0.0, (d.lambda * c - r) / s);
  if (d.nu == 0) d.kind = CpoCase::kTrustRegion;
  return d;
}

core::Vector<double> CpoStep(const CpoDual& d, const core::Vector<double>& h_inv_g,
                             const core::Vector<double>& h_inv_b, double s, double delta) {
  if (d.kind == CpoCase::kRecovery) return -std::sqrt(delta / s) * h_inv_b;
  return -(h_inv_g + d.nu * h_inv_b) / d.lambda;
}

namespace {
struct DualData {
  double q, delta;
  const core::Vector<double>* r;
  const core::Matrix<double>* S;
  const core::Vector<double>* c;
};

// Negated dual (NLopt minimises); v = (lambda, nu_1..nu_K). No exceptions cross this callback.
double NegDual(unsigned n, const double* v, double* grad, void* data) {
  const auto* d = static_cast<const DualData*>(data);
  const int k = static_cast<int>(n) - 1;
  const double lambda = v[0];
  const Eigen::Map<const core::Vector<double>> nu(v + 1, k);
  const core::Vector<double> snu = (*d->S) * nu;
  const double quad = d->q + 2 * nu.dot(*d->r) + nu.dot(snu);
  const double value = -quad / (2 * lambda) + nu.dot(*d->c) - lambda * d->delta / 2;
  if (grad) {
    grad[0] = -(quad / (2 * lambda * lambda) - d->delta / 2);
    for (int i = 0; i < k; ++i) grad[1 + i] = -(-((*d->r)(i) + snu(i)) / lambda + (*d->c)(i));
  }
  return -value;
}
}  // namespace

core::Result<CpoMultiDual> SolveCpoDualNlopt(double q, const core::Vector<double>& r,
                                             const core::Matrix<double>& S,
                                             const core::Vector<double>& c, double delta) {
  const int k = static_cast<int>(r.size());
  if (S.rows() != k || S.cols() != k || c.size() != k || k < 1)
    return core::InvalidArgument("SolveCpoDualNlopt: inconsistent sizes");
  CpoMultiDual out;
  out.nu = core::Vector<double>::Zero(k);
  // Feasibility of the linearised constraints inside the trust region: for each constraint
  // separately c_k^2 / s_k > delta with c_k > 0 already rules it out (a cheap sufficient test).
  for (int i = 0; i < k; ++i)
    if (c(i) > 0 && S(i, i) > 0 && c(i) * c(i) / S(i, i) > delta) {
      out.feasible = false;
      return out;
    }
  DualData data{q, delta, &r, &S, &c};
  nlopt::opt opt(nlopt::LD_MMA, static_cast<unsigned>(k + 1));
  std::vector<double> lo(k + 1, 0.0), hi(k + 1, 1e6);
  lo[0] = 1e-8;
  opt.set_lower_bounds(lo);
  opt.set_upper_bounds(hi);
  opt.set_min_objective(NegDual, &data);
  opt.set_xtol_rel(1e-12);
  opt.set_ftol_rel(1e-14);
  opt.set_maxeval(5000);
  // Start inside the bounds: the unconstrained lambda, nu = 0.
  std::vector<double> v(k + 1, 0.0);
  v[0] = std::clamp(std::sqrt(std::max(q, 1e-12) / delta), 1e-8, 1e6);
  double f = 0;
  try {
    opt.optimize(v, f);
  } catch (const nlopt::roundoff_limited&) {
    // x holds the last iterate, usually usable: it is re-checked by the caller's primal test.
  } catch (const std::exception& e) {
    return core::NumericalError(std::string("CPO dual (NLopt) failed: ") + e.what());
  }
  out.lambda = v[0];
  for (int i = 0; i < k; ++i) out.nu(i) = v[1 + i];
  out.dual_value = -NegDual(static_cast<unsigned>(k + 1), v.data(), nullptr, &data);
  return out;
}

core::Status CpoOptions::Validate() const {
  if (!(target_kl > 0)) return core::InvalidArgument("cpo.target_kl must be positive");
  if (!(cg_damping >= 0)) return core::InvalidArgument("cpo.cg_damping must be >= 0");
  if (cg_iters < 1) return core::InvalidArgument("cpo.cg_iters must be >= 1");
  if (!(backtrack > 0 && backtrack < 1))
    return core::InvalidArgument("cpo.backtrack must lie in (0, 1)");
  if (line_search_steps < 1) return core::InvalidArgument("cpo.line_search_steps must be >= 1");
  return core::Status::Ok();
}

CpoUpdater::CpoUpdater(const core::Policy<float>& policy, int batch, int num_costs,
                       const CpoOptions& options)
    : pi_(policy), options_(options), ws_(policy.MakeWorkspace(batch)) {
  const core::Status s = options.Validate();
  TS_CHECK(s.ok()) << s.ToString();
  const int n = policy.num_params();
  adv_r_ = weights_ = logp_ = kl_ = core::RowVector<float>::Zero(batch);
  adv_c_ = core::Matrix<float>::Zero(num_costs, batch);
  grad_ = g_ = x_ = r_ = p_ = hp_ = fvp_ = theta_old_ = h_inv_g_ = core::Vector<float>::Zero(n);
  b_.assign(num_costs, core::Vector<float>::Zero(n));
  h_inv_b_.assign(num_costs, core::Vector<float>::Zero(n));
}

void CpoUpdater::Evaluate(const core::Vector<float>& params, const core::RolloutBuffer& rollout,
                          double* reward, core::Vector<double>* cost, double* kl) {
  pi_.Forward(params.data(), rollout.obs, ws_);
  pi_.LogProb(params.data(), ws_, rollout.raw_actions, logp_);
  pi_.Kl(params.data(), ws_, rollout.old_dist, kl_);
  const auto rho = (logp_ - rollout.logp).array().exp();
  *reward = (rho * adv_r_.array()).cast<double>().mean();
  for (Eigen::Index k = 0; k < adv_c_.rows(); ++k)
    (*cost)(k) = (rho * adv_c_.row(k).array()).cast<double>().mean();
  *kl = kl_.cast<double>().mean();
}

CpoDualInputs CpoUpdater::Linearise(const core::Vector<float>& params,
                                    const core::RolloutBuffer& rollout) {
  const int batch = rollout.size(), k = static_cast<int>(adv_c_.rows());
  TS_CHECK_EQ(batch, adv_r_.size());
  CpoDualInputs in;
  in.cost_adv_std = core::Vector<double>::Zero(k);
  // Reward advantages standardised; cost advantages only centred (their scale must match c).
  adv_r_ = rollout.advantages;
  core::NormalizeAdvantages(adv_r_, false);
  adv_c_ = rollout.cost_advantages;
  for (int j = 0; j < k; ++j) {
    core::NormalizeAdvantages(adv_c_.row(j), true);
    in.cost_adv_std(j) = std::sqrt(adv_c_.row(j).cast<double>().squaredNorm() / batch);
  }
  // Gradients at theta_old, where grad rho = grad log pi: g = -grad mean(rho A_r) (minimise form).
  pi_.Forward(params.data(), rollout.obs, ws_);
  weights_ = adv_r_ / static_cast<float>(batch);
  pi_.BackwardLogProb(params.data(), ws_, rollout.raw_actions, weights_, 0.0f, grad_.data());
  g_ = -grad_;
  for (int j = 0; j < k; ++j) {
    weights_ = adv_c_.row(j) / static_cast<float>(batch);
    pi_.BackwardLogProb(params.data(), ws_, rollout.raw_actions, weights_, 0.0f, b_[j].data());
  }
  // H^-1 g and H^-1 b_k with H the damped Fisher matrix (ws_ holds the batch at theta_old).
  const float damping = static_cast<float>(options_.cg_damping);
  auto hvp = [&](const core::Vector<float>& v, core::Vector<float>& out) {
    pi_.FisherVectorProduct(params.data(), ws_, v.data(), out.data());
    out += damping * v;
  };
  core::ConjugateGradient<float>(hvp, g_, h_inv_g_, options_.cg_iters, 1e-10, r_, p_, hp_);
  for (int j = 0; j < k; ++j)
    core::ConjugateGradient<float>(hvp, b_[j], h_inv_b_[j], options_.cg_iters, 1e-10, r_, p_, hp_);
  in.q = g_.cast<double>().dot(h_inv_g_.cast<double>());
  in.r = core::Vector<double>(k);
  in.S = core::Matrix<double>(k, k);
  for (int i = 0; i < k; ++i) {
    in.r(i) = g_.cast<double>().dot(h_inv_b_[i].cast<double>());
    for (int j = 0; j < k; ++j) in.S(i, j) = b_[i].cast<double>().dot(h_inv_b_[j].cast<double>());
  }
  return in;
}

CpoStepStats CpoUpdater::Step(core::Vector<float>& params, const core::RolloutBuffer& rollout,
                              const core::Vector<double>& c) {
  const int k = static_cast<int>(adv_c_.rows());
  TS_CHECK_EQ(c.size(), k);
  CpoStepStats stats;
  theta_old_ = params;
  const CpoDualInputs in = Linearise(params, rollout);
  const double q = in.q;
  const double delta = 2 * options_.target_kl;  // (1/2) x^T H x <= delta_KL
  // The step direction in double precision.
  core::Vector<double> x;
  const core::Vector<double> hg = h_inv_g_.cast<double>();
  if (k == 0) {
    x = -std::sqrt(delta / std::max(q, 1e-12)) * hg;
  } else if (k == 1) {
    const core::Vector<double> hb = h_inv_b_[0].cast<double>();
    const double s = in.S(0, 0);
    const CpoDual d = SolveCpoDual(q, in.r(0), s, c(0), delta);
    stats.kind = d.kind, stats.lambda = d.lambda, stats.nu = d.nu;
    x = CpoStep(d, hg, hb, s, delta);
  } else {
    const auto dual = SolveCpoDualMulti(q, in.r, in.S, c, delta, options_.dual_solver);
    bool recover = !dual.ok() || !dual.value().feasible;
    if (!recover) {
      x = hg;
      for (int i = 0; i < k; ++i) x += dual.value().nu(i) * h_inv_b_[i].cast<double>();
      x *= -1.0 / dual.value().lambda;
      // Re-check the primal step: every linearised constraint and the trust region.
      for (int i = 0; i < k; ++i)
        recover = recover || b_[i].cast<double>().dot(x) + c(i) > 1e-6 * (1 + std::abs(c(i)));
      stats.kind = CpoCase::kConstrained;
      stats.lambda = dual.value().lambda;
    }
    if (recover) {
      // Recovery along the sum of the violated constraints' gradients.
      core::Vector<double> hb = core::Vector<double>::Zero(g_.size()), bsum = hb;
      for (int i = 0; i < k; ++i)
        if (c(i) > 0) hb += h_inv_b_[i].cast<double>(), bsum += b_[i].cast<double>();
      const double s = bsum.dot(hb);
      x = s > 1e-12 ? core::Vector<double>(-std::sqrt(delta / s) * hb)
                    : core::Vector<double>::Zero(g_.size());
      stats.kind = CpoCase::kRecovery;
    }
  }
  // Backtracking line search on the true surrogates and KL.
  double reward_old, kl_old;
  core::Vector<double> cost_old(k), cost_new(k);
  Evaluate(theta_old_, rollout, &reward_old, &cost_old, &kl_old);
  x_ = x.cast<float>();
  // While a constraint is violated (c_k > 0) the step may trade reward for feasibility, so only
  // the KL and the costs are checked, as in the reference implementation's "feasible recovery"
  // (Achiam et al. 2017, optimisation case 1); otherwise the reward surrogate must not fall.
  const bool violated = (c.array() > 0).any();
  double scale = 1.0;
  for (int it = 0; it < options_.line_search_steps; ++it, scale *= options_.backtrack) {
    params = theta_old_ + static_cast<float>(scale) * x_;
    double reward_new, kl;
    Evaluate(params, rollout, &reward_new, &cost_new, &kl);
    bool ok = std::isfinite(kl) && kl <= options_.target_kl;
    if (ok && stats.kind == CpoCase::kRecovery) {
      ok = (cost_new - cost_old).sum() < 0;
    } else if (ok) {
      ok = violated || reward_new >= reward_old;
      for (int j = 0; j < k; ++j) ok = ok && cost_new(j) - cost_old(j) <= std::max(-c(j), 0.0);
    }
    if (ok) {
      stats.accepted = it;
      stats.kl = kl;
      stats.reward_improvement = reward_new - reward_old;
      stats.cost_change = (cost_new - cost_old).sum();
      return stats;
    }
  }
  params = theta_old_;  // no acceptable step
  return stats;
}

Cpo::Cpo(std::vector<std::unique_ptr<envs::Env>> envs, const OnPolicyOptions& options,
         const CpoOptions& cpo, std::uint64_t seed)
    : OnPolicyTrainer(std::move(envs), options, seed),
      updater_(ac_.policy(), rollout_.size(), num_costs(), CheckedOptions(cpo)) {}

OnPolicyTrainer::UpdateStats Cpo::Update(const core::Vector<double>& estimate) {
  // c_k = (J_c,k - d) / L. Before any episode has ended, J_c,k / L is the rollout's mean cost
  // per step and L the time limit.
  const core::Vector<double> c = ConstraintPerStep(estimate);
  UpdateStats u;
  u.updates = 1;
  // Critic regression on update_epochs shuffles of the rollout, drawn in order up front: the
  // policy step reads only the rollout, so with two threads the critics' steps run beside it
  // (PpoActorCritic::FitCriticsAlongside, the same numbers). The value losses' mean over all
  // minibatches goes to the log.
  const int batch = options_.minibatch_size;
  const int per_epoch = static_cast<int>(perm_.size()) / batch;
  const int count = options_.update_epochs * per_epoch;
  critic_indices_.resize(static_cast<std::size_t>(count) * batch);
  for (int epoch = 0; epoch < options_.update_epochs; ++epoch) {
    Shuffle();
    std::copy(perm_.begin(), perm_.begin() + static_cast<std::ptrdiff_t>(per_epoch) * batch,
              critic_indices_.begin() + static_cast<std::ptrdiff_t>(epoch) * per_epoch * batch);
  }
  const auto policy_step = [&] { u.kl_sum = updater_.Step(ac_.policy_params(), rollout_, c).kl; };
  if (count > 0) {
    critic_losses_.resize(count);
    ac_.FitCriticsAlongside(rollout_, critic_indices_.data(), count, batch, options_.update,
                            &update_pool_, policy_step, policy_step_seconds_,
                            critic_losses_.data());
    for (double loss : critic_losses_) u.value_loss += loss;
  } else {
    policy_step();
  }
  u.value_loss *=
      static_cast<double>(options_.minibatch_size) / (options_.update_epochs * rollout_.size());
  return u;
}

}  // namespace tailsafe::algos

#include "core/policy.h"

#include <cmath>

#include "core/stable_math.h"

namespace tailsafe::core {

// ---------------------------------------------------------------------------------------------
// GaussianPolicy

template <typename S>
GaussianPolicy<S>::GaussianPolicy(int obs_dim, int act_dim, const PolicyOptions& options)
    : act_dim_(act_dim),
      options_(options),
      net_(MlpSpec{obs_dim, options.hidden, act_dim, options.activation,
                   options.tanh_mean ? Activation::kTanh : Activation::kIdentity}) {
  TS_CHECK(act_dim > 0);
}

template <typename S>
void GaussianPolicy<S>::Init(VectorRef<S> params, Rng& rng) const {
  TS_CHECK_EQ(params.size(), num_params());
  net_.Init(params.head(net_.num_params()), rng, options_.init);
  params.tail(act_dim_).setConstant(static_cast<S>(options_.init_log_std));
}

template <typename S>
PolicyWorkspace<S> GaussianPolicy<S>::MakeWorkspace(int max_batch) const {
  return {net_.MakeWorkspace(max_batch), net_.MakeWorkspace(max_batch),
          Matrix<S>::Zero(dist_dim(), max_batch), Matrix<S>::Zero(act_dim_, max_batch)};
}

template <typename S>
void GaussianPolicy<S>::Forward(const S* params, ConstMatrixRef<S> obs,
                                PolicyWorkspace<S>& ws) const {
  net_.Forward(params, obs, ws.net);
}

template <typename S>
void GaussianPolicy<S>::Sample(const S* params, PolicyWorkspace<S>& ws, Rng& rng, MatrixRef<S> raw,
                               MatrixRef<S> action, RowVectorRef<S> logp) const {
  const auto mean = ws.net.output();
  const auto log_std = LogStd(params);
  const int batch = ws.batch();
  for (int i = 0; i < batch; ++i) {
    S lp = 0;
    for (int j = 0; j < act_dim_; ++j) {
      const S eps = static_cast<S>(rng.Normal());
      const S u = mean(j, i) + std::exp(log_std(j)) * eps;
      raw(j, i) = u;
      action(j, i) = options_.squash ? std::tanh(u) : u;
      lp += S(-0.5) * eps * eps - log_std(j) - S(kHalfLog2Pi);
      if (options_.squash) lp -= LogOneMinusTanhSq(u);
    }
    logp(i) = lp;
  }
}

template <typename S>
void GaussianPolicy<S>::Mode(const S*, PolicyWorkspace<S>& ws, MatrixRef<S> action) const {
  const auto mean = ws.net.output();
  if (options_.squash)
    action = mean.array().tanh().matrix();
  else
    action = mean;
}

template <typename S>
void GaussianPolicy<S>::LogProb(const S* params, PolicyWorkspace<S>& ws, ConstMatrixRef<S> raw,
                                RowVectorRef<S> logp) const {
  const auto mean = ws.net.output();
  const auto log_std = LogStd(params);
  for (int i = 0; i < ws.batch(); ++i) {
    S lp = 0;
    for (int j = 0; j < act_dim_; ++j) {
      const S z = (raw(j, i) - mean(j, i)) * std::exp(-log_std(j));
      lp += S(-0.5) * z * z - log_std(j) - S(kHalfLog2Pi);
      if (options_.squash) lp -= LogOneMinusTanhSq(raw(j, i));
    }
    logp(i) = lp;
  }
}

template <typename S>
void GaussianPolicy<S>::Entropy(const S* params, PolicyWorkspace<S>& ws,
                                RowVectorRef<S> entropy) const {
  const S h = LogStd(params).sum() + act_dim_ * S(0.5 + kHalfLog2Pi);
  entropy.head(ws.batch()).setConstant(h);
}

template <typename S>
void GaussianPolicy<S>::BackwardLogProb(const S* params, PolicyWorkspace<S>& ws,
                                        ConstMatrixRef<S> raw, ConstRowVectorRef<S> weight,
                                        S entropy_coef, S* grad) const {
  const auto mean = ws.net.output();
  const auto log_std = LogStd(params);
  const int batch = ws.batch();
  Eigen::Map<Vector<S>> g_log_std(grad + net_.num_params(), act_dim_);
  // d log pi / d mu = (u - mu) / sigma^2 ; d log pi / d log sigma = z^2 - 1 ; dH / d log sigma = 1
  g_log_std.setConstant(entropy_coef * batch);
  for (int i = 0; i < batch; ++i) {
    for (int j = 0; j < act_dim_; ++j) {
      const S inv_std = std::exp(-log_std(j));
      const S z = (raw(j, i) - mean(j, i)) * inv_std;
      ws.d_out(j, i) = weight(i) * z * inv_std;
      g_log_std(j) += weight(i) * (z * z - S(1));
    }
  }
  net_.Backward(params, ws.d_out.leftCols(batch), ws.net, grad);
}

template <typename S>
void GaussianPolicy<S>::DistParams(const S* params, PolicyWorkspace<S>& ws,
                                   MatrixRef<S> out) const {
  out.topRows(act_dim_) = ws.net.output();
  out.bottomRows(act_dim_).colwise() = LogStd(params);
}

template <typename S>
void GaussianPolicy<S>::Kl(const S* params, PolicyWorkspace<S>& ws, ConstMatrixRef<S> old_dist,
                           RowVectorRef<S> kl) const {
  // KL(N0 || N1) = sum_j log s1 - log s0 + (s0^2 + (m0 - m1)^2) / (2 s1^2) - 1/2
  const auto mean = ws.net.output();
  const auto log_std = LogStd(params);
  for (int i = 0; i < ws.batch(); ++i) {
    S total = 0;
    for (int j = 0; j < act_dim_; ++j) {
      const S ls0 = old_dist(act_dim_ + j, i), d = old_dist(j, i) - mean(j, i);
      const S var1 = std::exp(S(2) * log_std(j));
      total += log_std(j) - ls0 + (std::exp(S(2) * ls0) + d * d) / (S(2) * var1) - S(0.5);
    }
    kl(i) = total;
  }
}

template <typename S>
void GaussianPolicy<S>::BackwardKl(const S* params, PolicyWorkspace<S>& ws,
                                   ConstMatrixRef<S> old_dist, S weight, S* grad) const {
  const auto mean = ws.net.output();
  const auto log_std = LogStd(params);
  const int batch = ws.batch();
  Eigen::Map<Vector<S>> g_log_std(grad + net_.num_params(), act_dim_);
  g_log_std.setZero();
  for (int i = 0; i < batch; ++i) {
    for (int j = 0; j < act_dim_; ++j) {
      const S ls0 = old_dist(act_dim_ + j, i), d = old_dist(j, i) - mean(j, i);
      const S inv_var1 = std::exp(S(-2) * log_std(j));
      ws.d_out(j, i) = -weight * d * inv_var1;
      g_log_std(j) += weight * (S(1) - (std::exp(S(2) * ls0) + d * d) * inv_var1);
    }
  }
  net_.Backward(params, ws.d_out.leftCols(batch), ws.net, grad);
}

template <typename S>
void GaussianPolicy<S>::FisherVectorProduct(const S* params, PolicyWorkspace<S>& ws, const S* v,
                                            S* out) const {
  // Fisher of N(mu, sigma) in (mu, log sigma): diag(1 / sigma^2, 2).
  const int batch = ws.batch();
  net_.Jvp(params, v, ws.net, ws.tangent);
  const auto log_std = LogStd(params);
  const auto jv = ws.tangent.act.back().leftCols(batch);
  for (int j = 0; j < act_dim_; ++j)
    ws.d_out.row(j).head(batch) = jv.row(j) * (std::exp(S(-2) * log_std(j)) / batch);
  net_.Backward(params, ws.d_out.leftCols(batch), ws.net, out);
  const int n = net_.num_params();
  for (int j = 0; j < act_dim_; ++j) out[n + j] = S(2) * v[n + j];
}

template <typename S>
void GaussianPolicy<S>::SampleReparam(const S* params, PolicyWorkspace<S>& ws,
                                      ConstMatrixRef<S> eps, MatrixRef<S> action,
                                      RowVectorRef<S> logp) const {
  const auto mean = ws.net.output();
  const auto log_std = LogStd(params);
  for (int i = 0; i < ws.batch(); ++i) {
    S lp = 0;
    for (int j = 0; j < act_dim_; ++j) {
      const S u = mean(j, i) + std::exp(log_std(j)) * eps(j, i);
      action(j, i) = options_.squash ? std::tanh(u) : u;
      lp += S(-0.5) * eps(j, i) * eps(j, i) - log_std(j) - S(kHalfLog2Pi);
      if (options_.squash) lp -= LogOneMinusTanhSq(u);
    }
    logp(i) = lp;
  }
}

template <typename S>
void GaussianPolicy<S>::BackwardReparam(const S* params, PolicyWorkspace<S>& ws,
                                        ConstMatrixRef<S> eps, ConstMatrixRef<S> d_action,
                                        ConstRowVectorRef<S> d_logp, S* grad) const {
  const auto mean = ws.net.output();
  const auto log_std = LogStd(params);
  const int batch = ws.batch();
  Eigen::Map<Vector<S>> g_log_std(grad + net_.num_params(), act_dim_);
  g_log_std.setZero();
  for (int i = 0; i < batch; ++i) {
    for (int j = 0; j < act_dim_; ++j) {
      const S std_j = std::exp(log_std(j));
      const S u = mean(j, i) + std_j * eps(j, i);
      // dL/du: through the action, and through -log(1 - tanh^2 u), whose derivative is 2 tanh u.
      S d_u = d_action(j, i);
      if (options_.squash) {
        const S a = std::tanh(u);
        d_u = d_action(j, i) * (S(1) - a * a) + d_logp(i) * S(2) * a;
      }
      ws.d_out(j, i) = d_u;
      // u depends on log sigma through sigma eps; logp has the explicit -log sigma term.
      g_log_std(j) += d_u * std_j * eps(j, i) - d_logp(i);
    }
  }
  net_.Backward(params, ws.d_out.leftCols(batch), ws.net, grad);
}

// ---------------------------------------------------------------------------------------------
// CategoricalPolicy

template <typename S>
CategoricalPolicy<S>::CategoricalPolicy(int obs_dim, int num_actions, const PolicyOptions& options)
    : num_actions_(num_actions),
      options_(options),
      net_(MlpSpec{obs_dim, options.hidden, num_actions, options.activation,
                   Activation::kIdentity}) {
  TS_CHECK(num_actions >= 2);
}

template <typename S>
void CategoricalPolicy<S>::Init(VectorRef<S> params, Rng& rng) const {
  net_.Init(params, rng, options_.init);
}

template <typename S>
PolicyWorkspace<S> CategoricalPolicy<S>::MakeWorkspace(int max_batch) const {
  return {net_.MakeWorkspace(max_batch), net_.MakeWorkspace(max_batch),
          Matrix<S>::Zero(num_actions_, max_batch), Matrix<S>::Zero(num_actions_, max_batch)};
}

template <typename S>
void CategoricalPolicy<S>::Forward(const S* params, ConstMatrixRef<S> obs,
                                   PolicyWorkspace<S>& ws) const {
  net_.Forward(params, obs, ws.net);
  // log-softmax, shifted by the column maximum.
  const auto logits = ws.net.output();
  for (int i = 0; i < ws.batch(); ++i) {
    ws.dist.col(i) = (logits.col(i).array() - LogSumExp(logits.col(i))).matrix();
  }
}

template <typename S>
void CategoricalPolicy<S>::Sample(const S*, PolicyWorkspace<S>& ws, Rng& rng, MatrixRef<S> raw,
                                  MatrixRef<S> action, RowVectorRef<S> logp) const {
  for (int i = 0; i < ws.batch(); ++i) {
    const double u = rng.Uniform();
    double cumulative = 0;
    int k = 0;
    for (; k < num_actions_ - 1; ++k) {
      cumulative += std::exp(static_cast<double>(ws.dist(k, i)));
      if (u < cumulative) break;
    }
    raw(0, i) = action(0, i) = static_cast<S>(k);
    logp(i) = ws.dist(k, i);
  }
}

template <typename S>
void CategoricalPolicy<S>::Mode(const S*, PolicyWorkspace<S>& ws, MatrixRef<S> action) const {
  for (int i = 0; i < ws.batch(); ++i) {
    Eigen::Index k;
    ws.dist.col(i).maxCoeff(&k);
    action(0, i) = static_cast<S>(k);
  }
}

namespace {
template <typename S>
int ActionIndex(S raw, int num_actions) {
  const int k = static_cast<int>(raw);
  TS_CHECK(k >= 0 && k < num_actions && static_cast<S>(k) == raw)
      << "categorical action " << raw << " is not an index below " << num_actions;
  return k;
}
}  // namespace

template <typename S>
void CategoricalPolicy<S>::LogProb(const S*, PolicyWorkspace<S>& ws, ConstMatrixRef<S> raw,
                                   RowVectorRef<S> logp) const {
  for (int i = 0; i < ws.batch(); ++i) logp(i) = ws.dist(ActionIndex(raw(0, i), num_actions_), i);
}

template <typename S>
void CategoricalPolicy<S>::Entropy(const S*, PolicyWorkspace<S>& ws,
                                   RowVectorRef<S> entropy) const {
  for (int i = 0; i < ws.batch(); ++i)
    entropy(i) = -(ws.dist.col(i).array().exp() * ws.dist.col(i).array()).sum();
}

template <typename S>
void CategoricalPolicy<S>::BackwardLogProb(const S* params, PolicyWorkspace<S>& ws,
                                           ConstMatrixRef<S> raw, ConstRowVectorRef<S> weight,
                                           S entropy_coef, S* grad) const {
  // d log p_a / dz_k = 1[k = a] - p_k ; dH / dz_k = -p_k (log p_k + H)
  const int batch = ws.batch();
  for (int i = 0; i < batch; ++i) {
    const auto log_p = ws.dist.col(i).array();
    const auto p = log_p.exp();
    const S h = -(p * log_p).sum();
    ws.d_out.col(i) = (-weight(i) * p - entropy_coef * p * (log_p + h)).matrix();
    ws.d_out(ActionIndex(raw(0, i), num_actions_), i) += weight(i);
  }
  net_.Backward(params, ws.d_out.leftCols(batch), ws.net, grad);
}

template <typename S>
void CategoricalPolicy<S>::DistParams(const S*, PolicyWorkspace<S>& ws, MatrixRef<S> out) const {
  out = ws.dist.leftCols(ws.batch());
}

template <typename S>
void CategoricalPolicy<S>::Kl(const S*, PolicyWorkspace<S>& ws, ConstMatrixRef<S> old_dist,
                              RowVectorRef<S> kl) const {
  // KL(p0 || p1) = sum_k p0_k (log p0_k - log p1_k)
  for (int i = 0; i < ws.batch(); ++i)
    kl(i) = (old_dist.col(i).array().exp() * (old_dist.col(i) - ws.dist.col(i)).array()).sum();
}

template <typename S>
void CategoricalPolicy<S>::BackwardKl(const S* params, PolicyWorkspace<S>& ws,
                                      ConstMatrixRef<S> old_dist, S weight, S* grad) const {
  // d KL / dz1_k = p1_k - p0_k
  const int batch = ws.batch();
  ws.d_out.leftCols(batch) =
      weight * (ws.dist.leftCols(batch).array().exp() - old_dist.array().exp()).matrix();
  net_.Backward(params, ws.d_out.leftCols(batch), ws.net, grad);
}

template <typename S>
void CategoricalPolicy<S>::FisherVectorProduct(const S* params, PolicyWorkspace<S>& ws, const S* v,
                                               S* out) const {
  // Fisher of softmax(z) in z: diag(p) - p p^T.
  const int batch = ws.batch();
  net_.Jvp(params, v, ws.net, ws.tangent);
  const auto jv = ws.tangent.act.back().leftCols(batch);
  for (int i = 0; i < batch; ++i) {
    const auto p = ws.dist.col(i).array().exp();
    const S pt = (p * jv.col(i).array()).sum();
    ws.d_out.col(i) = ((p * (jv.col(i).array() - pt)) / S(batch)).matrix();
  }
  net_.Backward(params, ws.d_out.leftCols(batch), ws.net, out);
}

template class GaussianPolicy<float>;
template class GaussianPolicy<double>;
template class CategoricalPolicy<float>;
template class CategoricalPolicy<double>;

}  // namespace tailsafe::core

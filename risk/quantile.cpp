#include "risk/quantile.h"

#include <algorithm>
#include <cmath>

namespace tailsafe::risk {

void QuantileMidpoints(int n, double* tau) {
  for (int i = 0; i < n; ++i) tau[i] = (2.0 * i + 1.0) / (2.0 * n);
}

template <typename S>
double QuantileHuberLoss(ConstMatrixRef<S> theta, ConstMatrixRef<S> targets, S kappa,
                         MatrixRef<S> grad) {
  const Eigen::Index n = theta.rows(), batch = theta.cols(), m = targets.rows();
  TS_CHECK_EQ(targets.cols(), batch);
  TS_CHECK(kappa >= 0);
  const S inv_m = S(1) / static_cast<S>(m), inv_b = S(1) / static_cast<S>(batch);
  double loss = 0;
  if (kappa > 0) {
    // Vectorised over the atoms i with one accumulator per atom (no horizontal sums in the inner
    // loop): with u = y_j - theta_i, a = |u|, c = min(a, kappa), w = tau_i for u >= 0 and
    // 1 - tau_i for u < 0,
    //   w H(u) / kappa = w c (a - c / 2) / kappa,   w dH/du / kappa = w clamp(u / kappa, -1, 1).
    constexpr Eigen::Index kChunk = 64;
    const S inv_kappa = S(1) / kappa, inv_2n = S(1) / static_cast<S>(2 * n);
    for (Eigen::Index b = 0; b < batch; ++b) {
      const S* y = targets.col(b).data();
      const S* th = theta.col(b).data();
      S* g = grad.col(b).data();
      for (Eigen::Index i0 = 0; i0 < n; i0 += kChunk) {
        const Eigen::Index len = std::min(kChunk, n - i0);
        S l[kChunk], gs[kChunk], tau[kChunk];
        for (Eigen::Index i = 0; i < len; ++i) {
          l[i] = gs[i] = S(0);
          tau[i] = static_cast<S>(2 * (i0 + i) + 1) * inv_2n;
        }
        for (Eigen::Index j = 0; j < m; ++j) {
          const S yj = y[j];
          for (Eigen::Index i = 0; i < len; ++i) {
            const S u = yj - th[i0 + i];
            const S abs_u = std::abs(u);
            const S c = std::min(abs_u, kappa);
            const S w = u < S(0) ? S(1) - tau[i] : tau[i];
            l[i] += w * c * (abs_u - S(0.5) * c);
            gs[i] += w * std::clamp(u * inv_kappa, S(-1), S(1));
          }
        }
        S chunk_loss = 0;
        for (Eigen::Index i = 0; i < len; ++i) {
          chunk_loss += l[i];
          g[i0 + i] = -gs[i] * inv_m * inv_b;
        }
        loss += static_cast<double>(chunk_loss) * inv_kappa * inv_m;
      }
    }
    return loss / static_cast<double>(batch);
  }
  for (Eigen::Index b = 0; b < batch; ++b) {
    const auto y = targets.col(b).array();
    for (Eigen::Index i = 0; i < n; ++i) {
      const S tau = static_cast<S>((2.0 * i + 1.0) / (2.0 * n));
      // Pinball loss.
      const auto u = y - theta(i, b);
      S l = 0, g = 0;
      for (Eigen::Index j = 0; j < m; ++j) {
        const S uj = u(j);
        l += uj >= 0 ? tau * uj : (tau - S(1)) * uj;
        g -= uj > 0 ? tau : uj < 0 ? tau - S(1) : S(0);
      }
      loss += static_cast<double>(l) * inv_m;
      grad(i, b) = g * inv_m * inv_b;
    }
  }
  return loss / static_cast<double>(batch);
}

template double QuantileHuberLoss<float>(ConstMatrixRef<float>, ConstMatrixRef<float>, float,
                                         MatrixRef<float>);
template double QuantileHuberLoss<double>(ConstMatrixRef<double>, ConstMatrixRef<double>, double,
                                          MatrixRef<double>);

core::Status QuantileCriticOptions::Validate() const {
  if (num_quantiles < 1) return core::InvalidArgument("critic.num_quantiles must be >= 1");
  for (int h : hidden)
    if (h <= 0) return core::InvalidArgument("critic.hidden widths must be positive");
  return core::Status::Ok();
}

template <typename S>
QuantileCritic<S>::QuantileCritic(int input_dim, const QuantileCriticOptions& options)
    : n_(options.num_quantiles),
      net_(core::MlpSpec{input_dim, options.hidden, options.num_quantiles, options.activation,
                         core::Activation::kIdentity}) {
  const core::Status s = options.Validate();
  TS_CHECK(s.ok()) << s.ToString();
}

template <typename S>
void QuantileCritic<S>::Init(core::VectorRef<S> params, core::Rng& rng) const {
  net_.Init(params, rng, {core::InitScheme::kOrthogonal, 1.4142135623730951, 1.0});
}

template <typename S>
QuantileCriticWorkspace<S> QuantileCritic<S>::MakeWorkspace(int max_batch) const {
  return {net_.MakeWorkspace(max_batch), Matrix<S>::Zero(n_, max_batch),
          Matrix<S>::Zero(n_, max_batch)};
}

template <typename S>
void QuantileCritic<S>::Forward(const S* params, ConstMatrixRef<S> input,
                                QuantileCriticWorkspace<S>& ws) const {
  net_.Forward(params, input, ws.net);
  const int batch = ws.batch();
  const auto z = ws.net.output();
  // softplus(z) = max(z, 0) + log1p(exp(-|z|)), vectorised, then a prefix sum down each column.
  auto q = ws.quantiles.leftCols(batch);
  q.array() = z.array().max(S(0)) + (-z.array().abs()).exp().log1p();
  q.row(0) = z.row(0);
  for (int b = 0; b < batch; ++b) {
    S* col = q.col(b).data();
    for (int i = 1; i < n_; ++i) col[i] += col[i - 1];
  }
}

template <typename S>
void QuantileCritic<S>::Backward(const S* params, ConstMatrixRef<S> d_quantiles,
                                 QuantileCriticWorkspace<S>& ws, S* grad, bool input_grad) const {
  const auto z = ws.net.output();
  const int batch = ws.batch();
  auto d_z = ws.d_z.leftCols(batch);
  // Suffix sums sum_{k >= i} dL/dq_k, then times sigmoid(z_i) for i > 0.
  for (int b = 0; b < batch; ++b) {
    S suffix = 0;
    for (int i = n_ - 1; i >= 0; --i) {
      suffix += d_quantiles(i, b);
      d_z(i, b) = suffix;
    }
  }
  if (n_ > 1) {
    auto tail = d_z.bottomRows(n_ - 1);
    tail.array() *= (S(1) + (-z.bottomRows(n_ - 1).array()).exp()).inverse();
  }
  net_.Backward(params, d_z, ws.net, grad, false, input_grad);
}

template <typename S>
void TdTargets(const Eigen::Ref<const core::RowVector<S>>& rewards,
               const Eigen::Ref<const core::RowVector<S>>& terminated,
               ConstMatrixRef<S> next_quantiles, S gamma, MatrixRef<S> targets) {
  for (Eigen::Index b = 0; b < next_quantiles.cols(); ++b) {
    const S discount = terminated(b) > S(0.5) ? S(0) : gamma;
    targets.col(b) = (rewards(b) + discount * next_quantiles.col(b).array()).matrix();
  }
}

template void TdTargets<float>(const Eigen::Ref<const core::RowVector<float>>&,
                               const Eigen::Ref<const core::RowVector<float>>&,
                               ConstMatrixRef<float>, float, MatrixRef<float>);
template void TdTargets<double>(const Eigen::Ref<const core::RowVector<double>>&,
                                const Eigen::Ref<const core::RowVector<double>>&,
                                ConstMatrixRef<double>, double, MatrixRef<double>);

void QuantileLambdaReturns(const QuantileRolloutInput& in, float gamma, float lambda,
                           Matrix<float>* targets) {
  const int e_count = in.num_envs, n = static_cast<int>(in.atoms->rows());
  TS_CHECK_EQ(targets->rows(), n);
  TS_CHECK_EQ(targets->cols(), in.num_steps * e_count);
  for (int e = 0; e < e_count; ++e) {
    for (int t = in.num_steps - 1; t >= 0; --t) {
      const int i = t * e_count + e;
      const bool last = t == in.num_steps - 1;
      auto g = targets->col(i);
      if (in.terminated[i]) {
        g.setConstant(in.rewards[i]);
      } else if (in.truncated[i]) {
        g = (in.rewards[i] + gamma * in.bootstrap_atoms->col(i).array()).matrix();
      } else if (last) {
        g = (in.rewards[i] + gamma * in.last_atoms->col(e).array()).matrix();
      } else {
        // Mix the next state's atoms with the next lambda-return, atom by atom.
        g = (in.rewards[i] + gamma * ((1 - lambda) * in.atoms->col(i + e_count).array() +
                                      lambda * targets->col(i + e_count).array()))
                .matrix();
      }
    }
  }
}

template class QuantileCritic<float>;
template class QuantileCritic<double>;

}  // namespace tailsafe::risk

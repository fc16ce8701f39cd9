#include "algos/smoothness.h"

#include <algorithm>
#include <cmath>

#include "core/check.h"
#include "core/stable_math.h"

namespace tailsafe::algos {

using core::Matrix;
using core::Vector;

SmoothnessRegularizer::SmoothnessRegularizer(const core::Policy<float>& pi, int max_batch)
    : pi_(pi), ws_(pi.net().MakeWorkspace(max_batch)) {
  const int out = pi.net().output_dim(), in = pi.obs_dim();
  clean_ = probs_ = d_out_ = Matrix<float>::Zero(out, max_batch);
  delta_ = x_ = Matrix<float>::Zero(in, max_batch);
  inv_var_ = Vector<float>::Ones(out);
}

void SmoothnessRegularizer::SetClean(const float* params, core::ConstMatrixRef<float> x) {
  batch_ = static_cast<int>(x.cols());
  pi_.net().Forward(params, x, ws_);
  clean_.leftCols(batch_) = ws_.output();
  if (pi_.discrete()) {
    for (int i = 0; i < batch_; ++i) {
      auto z = clean_.col(i);
      z.array() -= core::LogSumExp(z);  // log p
      probs_.col(i) = z.array().exp().matrix();
    }
  } else {
    // Detached sigma: 1 / sigma_j^2 from the log std that follows the net's parameters.
    const auto log_std = static_cast<const core::GaussianPolicy<float>&>(pi_).LogStd(params);
    inv_var_ = (-2.0f * log_std.array()).exp().matrix();
  }
}

double SmoothnessRegularizer::Kl(const float* params, core::ConstMatrixRef<float> x,
                                 core::ConstMatrixRef<float> delta, bool input_grad) {
  TS_CHECK_EQ(x.cols(), batch_);
  x_.leftCols(batch_) = x + delta;
  pi_.net().Forward(params, x_.leftCols(batch_), ws_);
  const auto out = ws_.output();
  double kl = 0;
  for (int i = 0; i < batch_; ++i) {
    if (pi_.discrete()) {
      const auto z = out.col(i);
      const float lse = core::LogSumExp(z);
      // KL(p || q) = sum p (log p - z + lse); d/dz = q - p.
      for (Eigen::Index a = 0; a < z.size(); ++a) {
        const float q = std::exp(z(a) - lse);
        kl += probs_(a, i) * (clean_(a, i) - (z(a) - lse));
        d_out_(a, i) = q - probs_(a, i);
      }
    } else {
      const auto diff = out.col(i) - clean_.col(i);
      kl += 0.5 * diff.cwiseAbs2().dot(inv_var_);
      d_out_.col(i) = diff.cwiseProduct(inv_var_);
    }
  }
  if (input_grad) pi_.net().Backward(params, d_out_.leftCols(batch_), ws_, nullptr, false, true);
  return kl / batch_;
}

void SmoothnessRegularizer::BackwardParams(const float* params, float coef, float* grad) {
  d_out_.leftCols(batch_) *= coef / static_cast<float>(batch_);
  pi_.net().Backward(params, d_out_.leftCols(batch_), ws_, grad, /*accumulate=*/true);
}

double SmoothnessRegularizer::AddGradient(const float* params, core::ConstMatrixRef<float> x,
                                          const Vector<float>& radius, float coef, int steps,
                                          core::Rng& rng, float* grad) {
  SetClean(params, x);
  auto delta = delta_.leftCols(batch_);
  for (int i = 0; i < batch_; ++i)
    for (Eigen::Index j = 0; j < radius.size(); ++j)
      delta(j, i) = static_cast<float>(rng.Uniform(-radius(j), radius(j)));
  for (int k = 0; k < steps; ++k) {
    Kl(params, x, delta, true);
    const auto g = input_gradient();
    for (int i = 0; i < batch_; ++i)
      for (Eigen::Index j = 0; j < radius.size(); ++j) {
        const float step = 2.5f * radius(j) / static_cast<float>(steps);
        const float s = g(j, i) > 0 ? step : (g(j, i) < 0 ? -step : 0.0f);
        delta(j, i) = std::clamp(delta(j, i) + s, -radius(j), radius(j));
      }
  }
  const double kl = Kl(params, x, delta, false);
  BackwardParams(params, coef, grad);
  return kl;
}

}  // namespace tailsafe::algos

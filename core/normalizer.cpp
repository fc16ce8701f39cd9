#include "core/normalizer.h"

#include <algorithm>
#include <cmath>

namespace tailsafe::core {
namespace {

template <typename Derived>
void MergeBatch(const Eigen::MatrixBase<Derived>& batch, Vector<double>& mean, Vector<double>& var,
                double& count) {
  const double n_b = static_cast<double>(batch.cols());
  if (n_b == 0) return;
  TS_CHECK_EQ(batch.rows(), mean.size());
  for (Eigen::Index r = 0; r < batch.rows(); ++r) {
    double m_b = 0, m2_b = 0;
    for (Eigen::Index c = 0; c < batch.cols(); ++c) m_b += batch(r, c);
    m_b /= n_b;
    for (Eigen::Index c = 0; c < batch.cols(); ++c) {
      const double d = batch(r, c) - m_b;
      m2_b += d * d;
    }
    // Chan et al. (1979), eq. 2.1b: M2 = M2_a + M2_b + delta^2 n_a n_b / n.
    const double n = count + n_b, delta = m_b - mean(r);
    const double m2 = var(r) * count + m2_b + delta * delta * count * n_b / n;
    mean(r) += delta * n_b / n;
    var(r) = m2 / n;
  }
  count += n_b;
}

}  // namespace

RunningMeanStd::RunningMeanStd(int dim)
    : mean_(Vector<double>::Zero(dim)), var_(Vector<double>::Ones(dim)) {}

void RunningMeanStd::Update(ConstMatrixRef<float> batch) { MergeBatch(batch, mean_, var_, count_); }
void RunningMeanStd::UpdateWith(const Eigen::Ref<const RowVector<double>>& samples) {
  MergeBatch(samples, mean_, var_, count_);
}
void RunningMeanStd::Update(ConstMatrixRef<double> batch) {
  MergeBatch(batch, mean_, var_, count_);
}

void RunningMeanStd::AppendTensors(const std::string& prefix, std::vector<TensorRef>* out) {
  out->push_back(TensorRef::F64(prefix + "/mean", mean_.data(), mean_.size()));
  out->push_back(TensorRef::F64(prefix + "/var", var_.data(), var_.size()));
  out->push_back(TensorRef::F64(prefix + "/count", &count_, 1));
}

ObsNormalizer::ObsNormalizer(int dim, const NormalizerOptions& options)
    : options_(options),
      stats_(dim),
      scratch_mean_(Vector<float>::Zero(dim)),
      scratch_inv_std_(Vector<float>::Ones(dim)) {}

void ObsNormalizer::Normalize(MatrixRef<float> obs, bool update) {
  if (update) stats_.Update(Eigen::Ref<const Matrix<float>>(obs));
  scratch_mean_ = stats_.mean().cast<float>();
  scratch_inv_std_ = (stats_.var().array() + options_.eps).rsqrt().cast<float>();
  const float clip = static_cast<float>(options_.clip);
  obs.colwise() -= scratch_mean_;
  obs = (obs.array().colwise() * scratch_inv_std_.array()).cwiseMax(-clip).cwiseMin(clip).matrix();
}

void ObsNormalizer::Backward(ConstVectorRef<float> obs, ConstVectorRef<float> d_x,
                             VectorRef<float> d_obs) const {
  for (Eigen::Index i = 0; i < obs.size(); ++i) {
    const double inv_std = 1.0 / std::sqrt(stats_.var()(i) + options_.eps);
    const double z = (obs(i) - stats_.mean()(i)) * inv_std;
    d_obs(i) = std::abs(z) < options_.clip ? static_cast<float>(d_x(i) * inv_std) : 0.0f;
  }
}

ReturnScaler::ReturnScaler(int num_envs, double gamma, const NormalizerOptions& options)
    : gamma_(gamma),
      options_(options),
      stats_(1),
      running_return_(Vector<double>::Zero(num_envs)) {}

void ReturnScaler::Scale(RowVectorRef<float> rewards, const unsigned char* done, bool update) {
  TS_CHECK_EQ(rewards.size(), running_return_.size());
  running_return_ = gamma_ * running_return_ + rewards.transpose().cast<double>();
  if (update) stats_.UpdateWith(running_return_.transpose());
  const double scale = 1.0 / std::sqrt(stats_.var()(0) + options_.eps);
  for (Eigen::Index e = 0; e < rewards.size(); ++e) {
    const double r = std::clamp(rewards(e) * scale, -options_.clip, options_.clip);
    rewards(e) = static_cast<float>(r);
    if (done[e]) running_return_(e) = 0;
  }
}

}  // namespace tailsafe::core

// Running mean / variance of a stream of vectors, and the observation / return normalisers built
// on it (as in the PPO implementations: Engstrom et al. 2020, "Implementation Matters").
#ifndef TAILSAFE_CORE_NORMALIZER_H_
#define TAILSAFE_CORE_NORMALIZER_H_

#include <string>
#include <vector>

#include "core/checkpoint.h"
#include "core/types.h"

namespace tailsafe::core {

// Mean and (population) variance by the parallel update of Chan, Golub & LeVeque (1979): a batch
// with mean m_b, variance v_b and n_b samples is merged exactly, in double precision.
class RunningMeanStd {
 public:
  explicit RunningMeanStd(int dim);

  // Each column of batch (dim x n) is one sample.
  void Update(ConstMatrixRef<float> batch);
  void Update(ConstMatrixRef<double> batch);
  // A one-dimensional stream: each entry is one sample (dim() must be 1).
  void UpdateWith(const Eigen::Ref<const RowVector<double>>& samples);

  int dim() const { return static_cast<int>(mean_.size()); }
  double count() const { return count_; }
  const Vector<double>& mean() const { return mean_; }
  const Vector<double>& var() const { return var_; }

  void AppendTensors(const std::string& prefix, std::vector<TensorRef>* out);

 private:
  Vector<double> mean_, var_;
  double count_ = 0;

 public:
  template <typename Archive>
  void State(Archive& a) {  // core/state.h
    a(mean_, var_, count_);
  }
};

// x <- clip((x - mean) / sqrt(var + eps), -clip, clip), column by column.
struct NormalizerOptions {
  double eps = 1e-8;
  double clip = 10.0;  // as in OpenAI baselines' VecNormalize
};

class ObsNormalizer {
 public:
  ObsNormalizer(int dim, const NormalizerOptions& options = {});
  // Updates the statistics with the raw batch (unless frozen), then normalises it in place.
  void Normalize(MatrixRef<float> obs, bool update);
  RunningMeanStd& stats() { return stats_; }
  const RunningMeanStd& stats() const { return stats_; }
  const NormalizerOptions& options() const { return options_; }
  // d_obs = (dx/dobs)' d_x for x = Normalize(obs) without an update: d_x / sqrt(var + eps)
  // where obs is inside the clip range, 0 where it is clipped.
  void Backward(ConstVectorRef<float> obs, ConstVectorRef<float> d_x, VectorRef<float> d_obs) const;
  void AppendTensors(const std::string& prefix, std::vector<TensorRef>* out) {
    stats_.AppendTensors(prefix, out);
  }

 private:
  NormalizerOptions options_;
  RunningMeanStd stats_;

 public:
  template <typename Archive>
  void State(Archive& a) {
    a(stats_);
  }

 private:
  Vector<float> scratch_mean_, scratch_inv_std_;
};

// Scales rewards (or one cost channel) by the running std of the discounted return, per
// environment (baselines' VecNormalize ret_rms): r <- clip(r / sqrt(var(R) + eps)), with
// R <- gamma R + r reset at episode ends.
class ReturnScaler {
 public:
  ReturnScaler(int num_envs, double gamma, const NormalizerOptions& options = {});
  // rewards: one entry per env; done: episode ended after this step.
  void Scale(RowVectorRef<float> rewards, const unsigned char* done, bool update);
  void AppendTensors(const std::string& prefix, std::vector<TensorRef>* out) {
    stats_.AppendTensors(prefix, out);
  }

 private:
  double gamma_;
  NormalizerOptions options_;
  RunningMeanStd stats_;
  Vector<double> running_return_;
};

}  // namespace tailsafe::core

#endif  // TAILSAFE_CORE_NORMALIZER_H_

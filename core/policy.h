// Stochastic policies: a diagonal Gaussian (optionally tanh-squashed) and a categorical.
//
// Both are an MLP plus a distribution head, behind one small interface so that PPO, CPO and the
// collectors do not care which one they hold. Parameters live in one flat vector per policy
// (for the Gaussian: [mean-net parameters | log_std (act_dim)]), workspaces are preallocated, and
// no method allocates.
//
// "raw" actions are what the log-probability is a function of: the pre-squash Gaussian sample u
// (so log pi is exact even where tanh(u) rounds to +-1) or the categorical index stored as a
// Scalar. "action" is what goes to the environment: u, tanh(u) in [-1, 1], or the index.
// Environments rescale [-1, 1] to their bounds.
//
// Gradients are of sums over the batch (not means): callers fold 1/B into the weights.
#ifndef TAILSAFE_CORE_POLICY_H_
#define TAILSAFE_CORE_POLICY_H_

#include <memory>

#include "core/mlp.h"

namespace tailsafe::core {

template <typename S>
struct PolicyWorkspace {
  MlpWorkspace<S> net;
  MlpWorkspace<S> tangent;  // forward-mode scratch for Fisher-vector products
  Matrix<S> dist;           // (dist_dim x max_batch): log-probabilities (categorical)
  Matrix<S> d_out;          // (net output x max_batch): dLoss/dnet-output
  int batch() const { return net.batch; }
};

struct PolicyOptions {
  std::vector<int> hidden = {64, 64};
  Activation activation = Activation::kTanh;
  InitOptions init = {InitScheme::kOrthogonal, 1.4142135623730951, 0.01};  // CleanRL actor init
  double init_log_std = 0.0;  // Gaussian only: initial log sigma (CleanRL: 0)
  bool squash = false;        // Gaussian only: a = tanh(u) with the log-det correction
  // Gaussian only: the mean is tanh of the network output, so it stays inside the action box
  // [-1, 1] and clipped samples never all coincide (a mean far outside the box makes every
  // clipped action equal and the policy gradient zero, a trap from which learning cannot leave).
  bool tanh_mean = false;
};

template <typename S>
class Policy {
 public:
  virtual ~Policy() = default;

  virtual int obs_dim() const = 0;
  virtual int action_dim() const = 0;  // rows of raw and env actions
  virtual int dist_dim() const = 0;    // rows of DistParams
  virtual int num_params() const = 0;
  virtual bool discrete() const = 0;
  virtual const Mlp<S>& net() const = 0;

  virtual void Init(VectorRef<S> params, Rng& rng) const = 0;
  virtual PolicyWorkspace<S> MakeWorkspace(int max_batch) const = 0;

  // Evaluates the network on obs (obs_dim x B); every method below refers to this batch.
  virtual void Forward(const S* params, ConstMatrixRef<S> obs, PolicyWorkspace<S>& ws) const = 0;
  virtual void Sample(const S* params, PolicyWorkspace<S>& ws, Rng& rng, MatrixRef<S> raw,
                      MatrixRef<S> action, RowVectorRef<S> logp) const = 0;
  // The deterministic action: the mean (squashed) or the most probable index.
  virtual void Mode(const S* params, PolicyWorkspace<S>& ws, MatrixRef<S> action) const = 0;
  virtual void LogProb(const S* params, PolicyWorkspace<S>& ws, ConstMatrixRef<S> raw,
                       RowVectorRef<S> logp) const = 0;
  virtual void Entropy(const S* params, PolicyWorkspace<S>& ws, RowVectorRef<S> entropy) const = 0;
  // grad = d/dparams [ sum_i weight_i log pi(raw_i | s_i) + entropy_coef sum_i H(pi(.|s_i)) ].
  virtual void BackwardLogProb(const S* params, PolicyWorkspace<S>& ws, ConstMatrixRef<S> raw,
                               ConstRowVectorRef<S> weight, S entropy_coef, S* grad) const = 0;

  // Per-sample distribution parameters, kept as the "old" policy for KL terms.
  virtual void DistParams(const S* params, PolicyWorkspace<S>& ws, MatrixRef<S> out) const = 0;
  // kl_i = KL(old_i || pi(.|s_i)), analytic.
  virtual void Kl(const S* params, PolicyWorkspace<S>& ws, ConstMatrixRef<S> old_dist,
                  RowVectorRef<S> kl) const = 0;
  // grad = d/dparams [ weight * sum_i kl_i ].
  virtual void BackwardKl(const S* params, PolicyWorkspace<S>& ws, ConstMatrixRef<S> old_dist,
                          S weight, S* grad) const = 0;
  // out = F v with F = (1/B) sum_i J_i^T M_i J_i, the Fisher information of the batch (the
  // Hessian of the mean KL at old = new), computed analytically: forward-mode J v through the
  // net, the distribution's Fisher M in its own parameters, then a backward pass.
  virtual void FisherVectorProduct(const S* params, PolicyWorkspace<S>& ws, const S* v,
                                   S* out) const = 0;
};

template <typename S>
class GaussianPolicy final : public Policy<S> {
 public:
  GaussianPolicy(int obs_dim, int act_dim, const PolicyOptions& options);

  int obs_dim() const override { return net_.input_dim(); }
  int action_dim() const override { return act_dim_; }
  int dist_dim() const override { return 2 * act_dim_; }  // [mean; log_std]
  int num_params() const override { return net_.num_params() + act_dim_; }
  bool discrete() const override { return false; }
  bool squash() const { return options_.squash; }
  const Mlp<S>& net() const override { return net_; }
  // View of log_std inside params.
  Eigen::Map<const Vector<S>> LogStd(const S* params) const {
    return {params + net_.num_params(), act_dim_};
  }

  void Init(VectorRef<S> params, Rng& rng) const override;
  PolicyWorkspace<S> MakeWorkspace(int max_batch) const override;
  void Forward(const S* params, ConstMatrixRef<S> obs, PolicyWorkspace<S>& ws) const override;
  void Sample(const S* params, PolicyWorkspace<S>& ws, Rng& rng, MatrixRef<S> raw,
              MatrixRef<S> action, RowVectorRef<S> logp) const override;
  void Mode(const S* params, PolicyWorkspace<S>& ws, MatrixRef<S> action) const override;
  void LogProb(const S* params, PolicyWorkspace<S>& ws, ConstMatrixRef<S> raw,
               RowVectorRef<S> logp) const override;
  // Entropy of the base Gaussian, sum_j (log sigma_j + (1 + log 2 pi) / 2). With squashing the
  // entropy of tanh(u) has no closed form; the base entropy is what the bonus uses then.
  void Entropy(const S* params, PolicyWorkspace<S>& ws, RowVectorRef<S> entropy) const override;
  void BackwardLogProb(const S* params, PolicyWorkspace<S>& ws, ConstMatrixRef<S> raw,
                       ConstRowVectorRef<S> weight, S entropy_coef, S* grad) const override;
  void DistParams(const S* params, PolicyWorkspace<S>& ws, MatrixRef<S> out) const override;
  // KL of the base Gaussians; tanh is a bijection, so this is also the KL of the squashed laws.
  void Kl(const S* params, PolicyWorkspace<S>& ws, ConstMatrixRef<S> old_dist,
          RowVectorRef<S> kl) const override;
  void BackwardKl(const S* params, PolicyWorkspace<S>& ws, ConstMatrixRef<S> old_dist, S weight,
                  S* grad) const override;
  void FisherVectorProduct(const S* params, PolicyWorkspace<S>& ws, const S* v,
                           S* out) const override;

  // Reparameterised sample (for SAC-style actors): u = mean + sigma * eps, action = tanh(u) or u,
  // logp = log pi(action) including the squashing correction.
  void SampleReparam(const S* params, PolicyWorkspace<S>& ws, ConstMatrixRef<S> eps,
                     MatrixRef<S> action, RowVectorRef<S> logp) const;
  // grad = d/dparams [ sum_ij d_action_ij action_ij + sum_i d_logp_i logp_i ] along the
  // reparameterised path of SampleReparam with the same eps.
  void BackwardReparam(const S* params, PolicyWorkspace<S>& ws, ConstMatrixRef<S> eps,
                       ConstMatrixRef<S> d_action, ConstRowVectorRef<S> d_logp, S* grad) const;

 private:
  int act_dim_;
  PolicyOptions options_;
  Mlp<S> net_;
};

template <typename S>
class CategoricalPolicy final : public Policy<S> {
 public:
  CategoricalPolicy(int obs_dim, int num_actions, const PolicyOptions& options);

  int obs_dim() const override { return net_.input_dim(); }
  int action_dim() const override { return 1; }
  int dist_dim() const override { return num_actions_; }  // log-probabilities
  int num_actions() const { return num_actions_; }
  int num_params() const override { return net_.num_params(); }
  bool discrete() const override { return true; }
  const Mlp<S>& net() const override { return net_; }

  void Init(VectorRef<S> params, Rng& rng) const override;
  PolicyWorkspace<S> MakeWorkspace(int max_batch) const override;
  // Also computes the log-softmax into ws.dist.
  void Forward(const S* params, ConstMatrixRef<S> obs, PolicyWorkspace<S>& ws) const override;
  void Sample(const S* params, PolicyWorkspace<S>& ws, Rng& rng, MatrixRef<S> raw,
              MatrixRef<S> action, RowVectorRef<S> logp) const override;
  void Mode(const S* params, PolicyWorkspace<S>& ws, MatrixRef<S> action) const override;
  void LogProb(const S* params, PolicyWorkspace<S>& ws, ConstMatrixRef<S> raw,
               RowVectorRef<S> logp) const override;
  void Entropy(const S* params, PolicyWorkspace<S>& ws, RowVectorRef<S> entropy) const override;
  void BackwardLogProb(const S* params, PolicyWorkspace<S>& ws, ConstMatrixRef<S> raw,
                       ConstRowVectorRef<S> weight, S entropy_coef, S* grad) const override;
  void DistParams(const S* params, PolicyWorkspace<S>& ws, MatrixRef<S> out) const override;
  void Kl(const S* params, PolicyWorkspace<S>& ws, ConstMatrixRef<S> old_dist,
          RowVectorRef<S> kl) const override;
  void BackwardKl(const S* params, PolicyWorkspace<S>& ws, ConstMatrixRef<S> old_dist, S weight,
                  S* grad) const override;
  void FisherVectorProduct(const S* params, PolicyWorkspace<S>& ws, const S* v,
                           S* out) const override;

 private:
  int num_actions_;
  PolicyOptions options_;
  Mlp<S> net_;
};

extern template class GaussianPolicy<float>;
extern template class GaussianPolicy<double>;
extern template class CategoricalPolicy<float>;
extern template class CategoricalPolicy<double>;

}  // namespace tailsafe::core

#endif  // TAILSAFE_CORE_POLICY_H_

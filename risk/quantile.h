// Quantile regression pieces: the quantile Huber loss, monotone quantile critics, and
// distributional targets.
//
// Quantile fractions are the midpoints tau_hat_i = (2i + 1) / (2N), i = 0..N-1 (Dabney et al.
// 2018a, QR-DQN, Lemma 2: the minimisers of the 1-Wasserstein distance to a distribution).
//
// Quantile Huber loss (QR-DQN, eq. 10), convention: for estimates theta_i at tau_hat_i and target
// samples y_j, j = 1..M,
//   L = sum_i (1/M) sum_j rho^kappa_{tau_i}(y_j - theta_i),
//   rho^kappa_tau(u) = |tau - 1{u < 0}| H_kappa(u) / kappa,
//   H_kappa(u) = u^2 / 2 if |u| <= kappa, else kappa (|u| - kappa / 2),
// and rho^0_tau(u) = |tau - 1{u < 0}| |u| (the pinball loss) for kappa = 0. Why: the sum over
// atoms makes each atom's gradient that of its own quantile regression, independent of N; the
// mean over targets makes the loss an expectation estimate independent of M; the division by
// kappa makes kappa -> 0 recover the pinball loss continuously (gradient -|tau - 1{u<0}| sign(u)
// outside the quadratic zone for every kappa). Batched losses average over the batch.
//
// Monotone critics: an MLP with N outputs z, turned into sorted quantiles by a cumulative
// softplus, q_1 = z_1, q_i = q_{i-1} + softplus(z_i). This guarantees non-crossing quantiles for
// every input (which risk measures over sorted atoms need) and, unlike sorting the outputs,
// gives every output a smooth gradient (sorting's gradient jumps where outputs cross). The
// gradient of the cumulative map is dL/dz_i = sigmoid(z_i) sum_{k >= i} dL/dq_k (z_1: no sigmoid).
// For V(s) the input is s; for Q(s, a) it is [s; a] (the caller stacks them).
#ifndef TAILSAFE_RISK_QUANTILE_H_
#define TAILSAFE_RISK_QUANTILE_H_

#include <cstdint>

#include "core/mlp.h"

namespace tailsafe::risk {

using core::ConstMatrixRef;
using core::Matrix;
using core::MatrixRef;

// tau_hat_i = (2i + 1) / (2N).
void QuantileMidpoints(int n, double* tau);

// Loss and dL/dtheta (N x B) of estimates theta (N x B) against targets (M x B), column by
// column, averaged over the B columns. kappa >= 0.
template <typename S>
double QuantileHuberLoss(ConstMatrixRef<S> theta, ConstMatrixRef<S> targets, S kappa,
                         MatrixRef<S> grad);

struct QuantileCriticOptions {
  int num_quantiles = 25;
  std::vector<int> hidden = {64, 64};
  core::Activation activation = core::Activation::kTanh;
  core::Status Validate() const;
};

template <typename S>
struct QuantileCriticWorkspace {
  core::MlpWorkspace<S> net;
  Matrix<S> quantiles;  // (N x max_batch), sorted per column
  Matrix<S> d_z;        // (N x max_batch)
  int batch() const { return net.batch; }
  auto output() const { return quantiles.leftCols(net.batch); }
};

template <typename S>
class QuantileCritic {
 public:
  QuantileCritic(int input_dim, const QuantileCriticOptions& options);
  int num_quantiles() const { return n_; }
  int num_params() const { return net_.num_params(); }
  const core::Mlp<S>& net() const { return net_; }
  void Init(core::VectorRef<S> params, core::Rng& rng) const;
  QuantileCriticWorkspace<S> MakeWorkspace(int max_batch) const;
  // Quantiles of input (input_dim x B) into ws.quantiles.
  void Forward(const S* params, ConstMatrixRef<S> input, QuantileCriticWorkspace<S>& ws) const;
  // grad = dL/dparams for dL/dquantiles (N x B) of the last Forward. With input_grad, also
  // dL/dinput into ws.net.d_input (grad may then be nullptr: input gradient only, see Mlp).
  void Backward(const S* params, ConstMatrixRef<S> d_quantiles, QuantileCriticWorkspace<S>& ws,
                S* grad, bool input_grad = false) const;

 private:
  int n_;
  core::Mlp<S> net_;
};

// Distributional Bellman targets (QR-DQN, Algorithm 1): y_ij = r_j + gamma [not terminated_j]
// q_i(s'_j), with next_quantiles (N x B) from the target network at s'_j (for a truncated step,
// the final observation: it bootstraps, only termination stops the return).
template <typename S>
void TdTargets(const Eigen::Ref<const core::RowVector<S>>& rewards,
               const Eigen::Ref<const core::RowVector<S>>& terminated,
               ConstMatrixRef<S> next_quantiles, S gamma, MatrixRef<S> targets);

// On-policy quantile targets: the atom-wise lambda-return over a time-major rollout (T x E),
//   G_t^i = r_t + gamma ((1 - lambda) q^i(s_{t+1}) + lambda G_{t+1}^i),
// with G = r_t after a termination, q^i of the final observation after a truncation and of
// s_T past the rollout's end. lambda = 0 is the one-step TD target of every atom; lambda = 1 puts
// the Monte-Carlo return in every atom (one sample of the return law per state, which the
// quantile loss over a batch of states turns into a distribution). Positive combinations of
// sorted atoms stay sorted. This is the quantile analogue of the lambda-return used by
// distributional PPO variants (e.g. the "distributional GAE" targets of Nam et al. 2021,
// simplified to atom-wise mixing, which is exact at lambda in {0, 1}).
struct QuantileRolloutInput {
  int num_steps = 0, num_envs = 0;
  const float* rewards;                  // (T*E)
  const std::uint8_t* terminated;        // (T*E)
  const std::uint8_t* truncated;         // (T*E)
  const Matrix<float>* atoms;            // (N x T*E) quantiles of V(s_t)
  const Matrix<float>* bootstrap_atoms;  // (N x T*E) quantiles at the final obs, where truncated
  const Matrix<float>* last_atoms;       // (N x E) quantiles at s_T
};
void QuantileLambdaReturns(const QuantileRolloutInput& in, float gamma, float lambda,
                           Matrix<float>* targets);

extern template class QuantileCritic<float>;
extern template class QuantileCritic<double>;

}  // namespace tailsafe::risk

#endif  // TAILSAFE_RISK_QUANTILE_H_

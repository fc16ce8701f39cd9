// The smoothness regulariser of SA-PPO (Zhang et al. 2020, "Robust deep reinforcement learning
// against adversarial perturbations on state observations", NeurIPS; their eq. 5 and
// Algorithm 2): the policy loss gains
//   kappa (1/B) sum_i max_{|delta_ij| <= r_j} KL(pi(.|s_i) || pi(.|s_i + delta_i)),
// which bounds how far an observation attack within the ball can move the action distribution
// (their Theorem 5 bounds the value loss under attack by it). Decision: the clean distribution
// and sigma are held constant (no gradient flows through pi(.|s_i)), so the term pulls the
// perturbed distribution to the clean one rather than moving the clean one; the inner max is
// taken approximately, by projected signed gradient ascent from a uniform start (Madry et al.
// 2018; SA-PPO uses SGLD or a convex relaxation). For the diagonal Gaussian the KL with equal,
// detached standard deviations is sum_j (mu_j(s + delta) - mu_j(s))^2 / (2 sigma_j^2); for the
// categorical it is sum_a p_a (log p_a - log q_a). The ball lives in the network's input space
// (normalised observations): radius r_j = eps / std_j for a ball of eps in observation units.
#ifndef TAILSAFE_ALGOS_SMOOTHNESS_H_
#define TAILSAFE_ALGOS_SMOOTHNESS_H_

#include "core/policy.h"
#include "core/rng.h"

namespace tailsafe::algos {

class SmoothnessRegularizer {
 public:
  SmoothnessRegularizer(const core::Policy<float>& pi, int max_batch);
  // The inner max for the batch x (obs_dim x B, the network's inputs) within radius (obs_dim),
  // `steps` signed steps of 2.5 r / steps from a uniform start drawn from rng; then adds
  // coef / B times the parameter gradient of the KL at the found delta into grad. Returns the
  // mean KL there. Does not allocate.
  double AddGradient(const float* params, core::ConstMatrixRef<float> x,
                     const core::Vector<float>& radius, float coef, int steps, core::Rng& rng,
                     float* grad);
  // The KL of each column at x + delta against the clean outputs of the last SetClean, and
  // (with d_input) its input gradient; for tests and the inner loop.
  void SetClean(const float* params, core::ConstMatrixRef<float> x);
  double Kl(const float* params, core::ConstMatrixRef<float> x, core::ConstMatrixRef<float> delta,
            bool input_grad);
  // After Kl(..., true): d KL_i / d delta_i (obs_dim x B).
  auto input_gradient() const { return ws_.d_input.leftCols(batch_); }
  // After Kl: adds coef / B d (sum_i KL_i) / d params into grad.
  void BackwardParams(const float* params, float coef, float* grad);

 private:
  const core::Policy<float>& pi_;
  core::MlpWorkspace<float> ws_;
  core::Matrix<float> clean_, probs_, d_out_, delta_, x_;
  core::Vector<float> inv_var_;
  int batch_ = 0;
};

}  // namespace tailsafe::algos

#endif  // TAILSAFE_ALGOS_SMOOTHNESS_H_

// First-order optimisers over flat parameter vectors, and gradient clipping.
#ifndef TAILSAFE_CORE_OPTIM_H_
#define TAILSAFE_CORE_OPTIM_H_

#include <cstdint>
#include <string>
#include <vector>

#include "core/checkpoint.h"
#include "core/status.h"
#include "core/types.h"

namespace tailsafe::core {

// Adam (Kingma & Ba 2015, Algorithm 1). Defaults are the paper's except lr, which follows the
// PPO implementations (3e-4).
struct AdamOptions {
  double lr = 3e-4;      // step size alpha
  double beta1 = 0.9;    // decay of the first-moment estimate
  double beta2 = 0.999;  // decay of the second-moment estimate
  double eps = 1e-8;     // added to sqrt(v_hat); PPO implementations often use 1e-5
  Status Validate() const;
};

template <typename S>
class Adam {
 public:
  Adam(int num_params, const AdamOptions& options);

  // theta -= lr * m_hat / (sqrt(v_hat) + eps), with bias-corrected moments (Algorithm 1).
  void Step(VectorRef<S> params, ConstVectorRef<S> grad);
  void Reset();

  AdamOptions& options() { return options_; }
  std::int64_t steps() const { return t_; }
  const Vector<S>& m() const { return m_; }
  const Vector<S>& v() const { return v_; }
  // Appends the state (m, v, t) for checkpoints, named prefix + "/m" etc.
  void AppendTensors(const std::string& prefix, std::vector<TensorRef>* out);
  // The same state for resumable runs (core/state.h); lr is an option, not state.
  template <typename Archive>
  void State(Archive& a) {
    a(m_, v_, t_);
  }

 private:
  AdamOptions options_;
  Vector<S> m_, v_;
  std::int64_t t_ = 0;
};

// Stochastic gradient descent with heavy-ball momentum: u = mu u + g; theta -= lr u.
struct SgdOptions {
  double lr = 1e-2;
  double momentum = 0.0;
  Status Validate() const;
};

template <typename S>
class Sgd {
 public:
  Sgd(int num_params, const SgdOptions& options);
  void Step(VectorRef<S> params, ConstVectorRef<S> grad);
  void AppendTensors(const std::string& prefix, std::vector<TensorRef>* out);

 private:
  SgdOptions options_;
  Vector<S> velocity_;
};

// Scales grad so that its Euclidean norm is at most max_norm (Pascanu et al. 2013); returns the
// norm before clipping. max_norm <= 0 disables clipping.
template <typename S>
S ClipGradNorm(VectorRef<S> grad, S max_norm);

extern template class Adam<float>;
extern template class Adam<double>;
extern template class Sgd<float>;
extern template class Sgd<double>;

}  // namespace tailsafe::core

#endif  // TAILSAFE_CORE_OPTIM_H_

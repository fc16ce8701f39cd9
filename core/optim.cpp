#include "core/optim.h"

#include <cmath>
#include <type_traits>

namespace tailsafe::core {
namespace {

template <typename S>
TensorRef Tensor(std::string name, Vector<S>& v) {
  if constexpr (std::is_same_v<S, float>)
    return TensorRef::F32(std::move(name), v.data(), v.size());
  else
    return TensorRef::F64(std::move(name), v.data(), v.size());
}

}  // namespace

Status AdamOptions::Validate() const {
  if (!(lr > 0) || !std::isfinite(lr)) return InvalidArgument("adam lr must be positive");
  if (!(beta1 >= 0 && beta1 < 1)) return InvalidArgument("adam beta1 must lie in [0, 1)");
  if (!(beta2 >= 0 && beta2 < 1)) return InvalidArgument("adam beta2 must lie in [0, 1)");
  if (!(eps > 0)) return InvalidArgument("adam eps must be positive");
  return Status::Ok();
}

template <typename S>
Adam<S>::Adam(int num_params, const AdamOptions& options)
    : options_(options), m_(Vector<S>::Zero(num_params)), v_(Vector<S>::Zero(num_params)) {
  const Status s = options.Validate();
  TS_CHECK(s.ok()) << s.ToString();
}

template <typename S>
void Adam<S>::Step(VectorRef<S> params, ConstVectorRef<S> grad) {
  TS_CHECK_EQ(params.size(), m_.size());
  TS_CHECK_EQ(grad.size(), m_.size());
  ++t_;
  const S b1 = static_cast<S>(options_.beta1), b2 = static_cast<S>(options_.beta2);
  m_ = b1 * m_ + (S(1) - b1) * grad;
  v_ = b2 * v_ + (S(1) - b2) * grad.cwiseAbs2();
  // Bias corrections 1 - beta^t, computed in double.
  const S c1 = static_cast<S>(1.0 - std::pow(options_.beta1, static_cast<double>(t_)));
  const S c2 = static_cast<S>(1.0 - std::pow(options_.beta2, static_cast<double>(t_)));
  const S lr = static_cast<S>(options_.lr), eps = static_cast<S>(options_.eps);
  params.array() -= lr * (m_.array() / c1) / ((v_.array() / c2).sqrt() + eps);
}

template <typename S>
void Adam<S>::Reset() {
  m_.setZero();
  v_.setZero();
  t_ = 0;
}

template <typename S>
void Adam<S>::AppendTensors(const std::string& prefix, std::vector<TensorRef>* out) {
  out->push_back(Tensor(prefix + "/m", m_));
  out->push_back(Tensor(prefix + "/v", v_));
  out->push_back(TensorRef::I64(prefix + "/t", &t_, 1));
}

Status SgdOptions::Validate() const {
  if (!(lr > 0) || !std::isfinite(lr)) return InvalidArgument("sgd lr must be positive");
  if (!(momentum >= 0 && momentum < 1)) return InvalidArgument("sgd momentum must lie in [0, 1)");
  return Status::Ok();
}

template <typename S>
Sgd<S>::Sgd(int num_params, const SgdOptions& options)
    : options_(options), velocity_(Vector<S>::Zero(num_params)) {
  const Status s = options.Validate();
  TS_CHECK(s.ok()) << s.ToString();
}

template <typename S>
void Sgd<S>::Step(VectorRef<S> params, ConstVectorRef<S> grad) {
  TS_CHECK_EQ(params.size(), velocity_.size());
  velocity_ = static_cast<S>(options_.momentum) * velocity_ + grad;
  params -= static_cast<S>(options_.lr) * velocity_;
}

template <typename S>
void Sgd<S>::AppendTensors(const std::string& prefix, std::vector<TensorRef>* out) {
  out->push_back(Tensor(prefix + "/velocity", velocity_));
}

template <typename S>
S ClipGradNorm(VectorRef<S> grad, S max_norm) {
  const S norm = grad.norm();
  if (max_norm > 0 && norm > max_norm) grad *= max_norm / norm;
  return norm;
}

template class Adam<float>;
template class Adam<double>;
template class Sgd<float>;
template class Sgd<double>;
template float ClipGradNorm<float>(VectorRef<float>, float);
template double ClipGradNorm<double>(VectorRef<double>, double);

}  // namespace tailsafe::core

// Multilayer perceptron on Eigen with a hand-written backward pass.
//
// Params vs state: an Mlp holds only the architecture and the layout of its parameters inside
// one flat vector (per layer: W (out x in), column-major, then b (out)). The parameters live in a
// caller-owned contiguous vector, so CPO, Adam, checkpoints and Polyak averaging work on one flat
// vector, and several networks (a policy's mean net and its log-std) can share one buffer. The
// activations cached for the backward pass live in an MlpWorkspace preallocated for a maximum
// batch; Forward and Backward do not allocate.
//
// Batches are (features x batch), one sample per column. Scalar is float for training speed and
// double for exact finite-difference gradient checks; both are instantiated in mlp.cpp.
#ifndef TAILSAFE_CORE_MLP_H_
#define TAILSAFE_CORE_MLP_H_

#include <string>
#include <utility>
#include <vector>

#include "core/rng.h"
#include "core/status.h"
#include "core/types.h"

namespace tailsafe::core {

enum class Activation { kIdentity, kTanh, kRelu };

// Parses "tanh", "relu", "identity"; the name of an Activation.
Result<Activation> ParseActivation(const std::string& name);
const char* ActivationName(Activation a);
// For option readers: tanh, relu (the hidden-layer choices).
std::vector<std::pair<const char*, Activation>> OptionChoices(Activation);

struct MlpSpec {
  int input_dim = 0;
  std::vector<int> hidden = {64, 64};  // widths of the hidden layers
  int output_dim = 0;
  Activation hidden_activation = Activation::kTanh;
  Activation output_activation = Activation::kIdentity;

  Status Validate() const;
};

enum class InitScheme {
  // Orthogonal weights scaled by a gain, zero biases (Saxe et al. 2014); the scheme of the
  // common PPO implementations (OpenAI baselines, CleanRL): hidden gain sqrt(2), policy output
  // 0.01, value output 1.
  kOrthogonal,
  // Uniform in +-gain * sqrt(6 / (fan_in + fan_out)) (Glorot & Bengio 2010), zero biases.
  kGlorotUniform,
  // Weights and biases uniform in +-1 / sqrt(fan_in), the gains ignored: PyTorch's nn.Linear
  // default (Kaiming uniform with a = sqrt(5)), which RLtools also uses (its legacy
  // KaimingUniform).
  kUniformFanIn,
};
// For option readers: orthogonal, uniform_fan_in.
std::vector<std::pair<const char*, InitScheme>> OptionChoices(InitScheme);

struct InitOptions {
  InitScheme scheme = InitScheme::kOrthogonal;
  double hidden_gain = 1.4142135623730951;  // sqrt(2)
  double output_gain = 1.0;
};

// Cached activations and back-propagated errors for batches of up to max_batch columns.
template <typename S>
struct MlpWorkspace {
  int max_batch = 0;
  int batch = 0;                 // columns of the last Forward
  std::vector<Matrix<S>> act;    // act[0] = input, act[l+1] = output of layer l (width x max_batch)
  std::vector<Matrix<S>> delta;  // scratch: dLoss/dz of layer l for one chunk of Backward
  Matrix<S> d_input;             // dLoss/dinput (input_dim x max_batch)
  std::vector<S> weight_t;       // scratch: one layer's W^T for the float GEMM kernel (core/gemm.h)

  // Output of the last Forward (output_dim x batch).
  auto output() const { return act.back().leftCols(batch); }
};

template <typename S>
class Mlp {
 public:
  struct Layer {
    int in = 0;
    int out = 0;
    int w_offset = 0;  // into the flat parameter vector
    int b_offset = 0;
    Activation activation = Activation::kIdentity;
  };

  explicit Mlp(const MlpSpec& spec);  // spec must Validate()

  const MlpSpec& spec() const { return spec_; }
  int input_dim() const { return spec_.input_dim; }
  int output_dim() const { return spec_.output_dim; }
  int num_params() const { return num_params_; }
  int num_layers() const { return static_cast<int>(layers_.size()); }
  const Layer& layer(int l) const { return layers_[l]; }
  // Multiply-add FLOPs (2 per multiply-add) of one sample's forward pass.
  double ForwardFlopsPerSample() const;

  // Per-layer views into a flat parameter (or gradient) vector.
  Eigen::Map<Matrix<S>> Weight(S* params, int l) const;
  Eigen::Map<const Matrix<S>> Weight(const S* params, int l) const;
  Eigen::Map<Vector<S>> Bias(S* params, int l) const;
  Eigen::Map<const Vector<S>> Bias(const S* params, int l) const;

  // Writes initial parameters into params (size num_params()).
  void Init(VectorRef<S> params, Rng& rng, const InitOptions& options) const;

  MlpWorkspace<S> MakeWorkspace(int max_batch) const;

  // Forward pass of input (input_dim x B), B <= ws.max_batch; caches activations in ws and
  // returns ws.output().
  void Forward(const S* params, ConstMatrixRef<S> input, MlpWorkspace<S>& ws) const;

  // Backward pass for the last Forward: given dLoss/doutput (output_dim x B), writes (or adds,
  // with accumulate) dLoss/dparams into grad (num_params). With input_grad, also computes
  // dLoss/dinput into ws.d_input. grad may be nullptr with input_grad: only dLoss/dinput is
  // computed (a critic differentiated with respect to its action input, e.g. a SAC actor step).
  void Backward(const S* params, ConstMatrixRef<S> d_output, MlpWorkspace<S>& ws, S* grad,
                bool accumulate = false, bool input_grad = false) const;

  // Forward-mode derivative (Jacobian-vector product) for the last Forward: the change of the
  // output (output_dim x B) along a direction v in parameter space. Used by Fisher-vector
  // products. `tangent` is scratch of the same shapes as ws.act (see MakeWorkspace).
  void Jvp(const S* params, const S* v, MlpWorkspace<S>& ws, MlpWorkspace<S>& tangent) const;

 private:
  MlpSpec spec_;
  std::vector<Layer> layers_;
  int num_params_ = 0;
};

extern template class Mlp<float>;
extern template class Mlp<double>;

}  // namespace tailsafe::core

#endif  // TAILSAFE_CORE_MLP_H_

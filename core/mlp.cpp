#include "core/mlp.h"

#include <Eigen/QR>
#include <algorithm>
#include <cmath>
#include <type_traits>

#include "core/gemm.h"

namespace tailsafe::core {
namespace {

// f(z) applied in place.
template <typename Block>
void ApplyActivation(Activation a, Block&& x) {
  using S = typename std::decay_t<Block>::Scalar;
  switch (a) {
    case Activation::kIdentity:
      break;
    case Activation::kTanh:
      x.array() = x.array().tanh();
      break;
    case Activation::kRelu:
      x.array() = x.array().max(S(0));
      break;
  }
}

// x *= f'(z), with f' written in terms of the cached output y = f(z).
template <typename Block, typename YBlock>
void MultiplyByDerivative(Activation a, const YBlock& y, Block&& x) {
  using S = typename std::decay_t<Block>::Scalar;
  switch (a) {
    case Activation::kIdentity:
      break;
    case Activation::kTanh:
      x.array() *= S(1) - y.array().square();
      break;
    case Activation::kRelu: {
      // f' = [y > 0]. A plain loop, which the compiler turns into masked vector moves; Eigen's
      // bool mask cast to S is scalar code (it took 15% of a ReLU PPO run).
      const S* yp = y.data();
      S* xp = x.data();
      for (Eigen::Index i = 0, n = x.size(); i < n; ++i) xp[i] = yp[i] > S(0) ? xp[i] : S(0);
      break;
    }
  }
}

// Orthogonal (out x in) matrix: Q of the QR decomposition of a Gaussian matrix, with the signs
// of R's diagonal folded in so the distribution is uniform (Mezzadri 2007).
Matrix<double> Orthogonal(int out, int in, Rng& rng) {
  const int rows = std::max(out, in), cols = std::min(out, in);
  Matrix<double> a(rows, cols);
  for (int j = 0; j < cols; ++j)
    for (int i = 0; i < rows; ++i) a(i, j) = rng.Normal();
  Eigen::HouseholderQR<Matrix<double>> qr(a);
  Matrix<double> q = qr.householderQ() * Matrix<double>::Identity(rows, cols);
  const Matrix<double> r = qr.matrixQR().topRows(cols).template triangularView<Eigen::Upper>();
  for (int j = 0; j < cols; ++j)
    if (r(j, j) < 0) q.col(j) *= -1.0;
  if (out >= in) return q;
  return q.transpose();
}

}  // namespace

Result<Activation> ParseActivation(const std::string& name) {
  if (name == "tanh") return Activation::kTanh;
  if (name == "relu") return Activation::kRelu;
  if (name == "identity") return Activation::kIdentity;
  return InvalidArgument("unknown activation '" + name + "' (expected tanh, relu or identity)");
}

std::vector<std::pair<const char*, Activation>> OptionChoices(Activation) {
  return {{"tanh", Activation::kTanh}, {"relu", Activation::kRelu}};
}

std::vector<std::pair<const char*, InitScheme>> OptionChoices(InitScheme) {
  return {{"orthogonal", InitScheme::kOrthogonal}, {"uniform_fan_in", InitScheme::kUniformFanIn}};
}

const char* ActivationName(Activation a) {
  switch (a) {
    case Activation::kIdentity:
      return "identity";
    case Activation::kTanh:
      return "tanh";
    case Activation::kRelu:
      return "relu";
  }
  return "?";
}

Status MlpSpec::Validate() const {
  if (input_dim <= 0)
    return InvalidArgument("mlp input_dim must be positive, got " + std::to_string(input_dim));
  if (output_dim <= 0)
    return InvalidArgument("mlp output_dim must be positive, got " + std::to_string(output_dim));
  for (int h : hidden)
    if (h <= 0)
      return InvalidArgument("mlp hidden widths must be positive, got " + std::to_string(h));
  return Status::Ok();
}

template <typename S>
Mlp<S>::Mlp(const MlpSpec& spec) : spec_(spec) {
  const Status s = spec.Validate();
  TS_CHECK(s.ok()) << s.ToString();
  int in = spec.input_dim;
  const int n_layers = static_cast<int>(spec.hidden.size()) + 1;
  for (int l = 0; l < n_layers; ++l) {
    const bool last = l == n_layers - 1;
    Layer layer;
    layer.in = in;
    layer.out = last ? spec.output_dim : spec.hidden[l];
    layer.activation = last ? spec.output_activation : spec.hidden_activation;
    layer.w_offset = num_params_;
    layer.b_offset = num_params_ + layer.in * layer.out;
    num_params_ = layer.b_offset + layer.out;
    layers_.push_back(layer);
    in = layer.out;
  }
}

template <typename S>
double Mlp<S>::ForwardFlopsPerSample() const {
  double flops = 0;
  for (const Layer& l : layers_) flops += 2.0 * l.in * l.out;
  return flops;
}

template <typename S>
Eigen::Map<Matrix<S>> Mlp<S>::Weight(S* params, int l) const {
  return {params + layers_[l].w_offset, layers_[l].out, layers_[l].in};
}
template <typename S>
Eigen::Map<const Matrix<S>> Mlp<S>::Weight(const S* params, int l) const {
  return {params + layers_[l].w_offset, layers_[l].out, layers_[l].in};
}
template <typename S>
Eigen::Map<Vector<S>> Mlp<S>::Bias(S* params, int l) const {
  return {params + layers_[l].b_offset, layers_[l].out};
}
template <typename S>
Eigen::Map<const Vector<S>> Mlp<S>::Bias(const S* params, int l) const {
  return {params + layers_[l].b_offset, layers_[l].out};
}

template <typename S>
void Mlp<S>::Init(VectorRef<S> params, Rng& rng, const InitOptions& options) const {
  TS_CHECK_EQ(params.size(), num_params_);
  // Drawn in double so float and double networks get the same weights from the same seed.
  for (int l = 0; l < num_layers(); ++l) {
    const Layer& layer = layers_[l];
    const double gain = l == num_layers() - 1 ? options.output_gain : options.hidden_gain;
    Matrix<double> w(layer.out, layer.in);
    Vector<double> b = Vector<double>::Zero(layer.out);
    if (options.scheme == InitScheme::kOrthogonal) {
      w = gain * Orthogonal(layer.out, layer.in, rng);
    } else {
      const double limit = options.scheme == InitScheme::kUniformFanIn
                               ? 1.0 / std::sqrt(static_cast<double>(layer.in))
                               : gain * std::sqrt(6.0 / (layer.in + layer.out));
      for (int j = 0; j < layer.in; ++j)
        for (int i = 0; i < layer.out; ++i) w(i, j) = rng.Uniform(-limit, limit);
      if (options.scheme == InitScheme::kUniformFanIn)
        for (int i = 0; i < layer.out; ++i) b(i) = rng.Uniform(-limit, limit);
    }
    Weight(params.data(), l) = w.cast<S>();
    Bias(params.data(), l) = b.cast<S>();
  }
}

// Batches are processed in chunks of columns: every GEMM then fits Eigen's stack-allocated
// blocking buffers (no heap allocation at any batch size) and a chunk's activations stay in
// cache from one layer to the next.
constexpr int kChunk = 256;

template <typename S>
MlpWorkspace<S> Mlp<S>::MakeWorkspace(int max_batch) const {
  TS_CHECK(max_batch > 0);
  MlpWorkspace<S> ws;
  ws.max_batch = max_batch;
  ws.act.emplace_back(Matrix<S>::Zero(spec_.input_dim, max_batch));
  for (const Layer& l : layers_) {
    ws.act.emplace_back(Matrix<S>::Zero(l.out, max_batch));
    ws.delta.emplace_back(Matrix<S>::Zero(l.out, std::min(max_batch, kChunk)));  // one chunk's
  }
  ws.d_input = Matrix<S>::Zero(spec_.input_dim, max_batch);
  int largest = 0;
  for (const Layer& l : layers_) largest = std::max(largest, l.in * l.out);
  ws.weight_t.assign(largest, S(0));
  return ws;
}

// Columns [c0, c0 + n) of a column-major matrix as a plain Map: every product below then has
// the same operand types, which keeps the number of GEMM instantiations (and compile time) low.
template <typename S>
Eigen::Map<Matrix<S>> Cols(Matrix<S>& m, int c0, int n) {
  return {m.data() + static_cast<Eigen::Index>(c0) * m.rows(), m.rows(), n};
}
template <typename S>
Eigen::Map<const Matrix<S>> ConstCols(const Matrix<S>& m, int c0, int n) {
  return {m.data() + static_cast<Eigen::Index>(c0) * m.rows(), m.rows(), n};
}

// C (=, or += with accumulate) A B through core/gemm.h's kernel where it takes the shapes, with
// the epilogue's elementwise steps: A column-major (m x k, leading dimension lda), B(p, j) =
// b[p * b_row + j * b_col]. Its results are bit-identical to the Eigen expressions beside each
// call, which compute the other cases (and every double network).
template <typename S>
struct Epilogue {  // GemmEpilogue for either scalar type
  const S* bias = nullptr;
  bool relu = false;
  bool tanh = false;
  const S* mask = nullptr;
  const S* tanh_of = nullptr;
  int ld_mask = 0;
};

template <typename S>
bool KernelProduct(int m, int n, int k, const S* a, int lda, const S* b, int b_row, int b_col, S* c,
                   int ldc, bool accumulate, const Epilogue<S>& e = {}) {
  if constexpr (std::is_same_v<S, float>) {
    const GemmEpilogue epilogue{e.bias, e.relu, e.tanh, e.mask, e.tanh_of, e.ld_mask};
    return GemmF32(m, n, k, a, lda, b, b_row, b_col, c, ldc, accumulate, epilogue);
  } else {
    return false;
  }
}

// W^T (in x out, column-major) of a layer in ws.weight_t, for the kernel's W^T delta; nullptr
// where the kernel cannot take the product anyway (rows of W^T not a multiple of 16, doubles).
template <typename S>
const S* TransposedWeight(const Eigen::Map<const Matrix<S>>& w, MlpWorkspace<S>& ws) {
  if (!std::is_same_v<S, float> || w.cols() % 16 != 0) return nullptr;
  Eigen::Map<Matrix<S>>(ws.weight_t.data(), w.cols(), w.rows()) = w.transpose();
  return ws.weight_t.data();
}

template <typename S>
void Mlp<S>::Forward(const S* params, ConstMatrixRef<S> input, MlpWorkspace<S>& ws) const {
  const int batch = static_cast<int>(input.cols());
  TS_CHECK_EQ(input.rows(), spec_.input_dim);
  TS_CHECK_LE(batch, ws.max_batch);
  ws.batch = batch;
  ws.act[0].leftCols(batch) = input;
  // Columns are independent, so the chunks' order is free: last to first leaves the first
  // chunks, where Backward starts, the most recently written (in cache for a large batch).
  for (int c0 = batch > 0 ? (batch - 1) / kChunk * kChunk : 0; c0 >= 0; c0 -= kChunk) {
    const int n = std::min(kChunk, batch - c0);
    for (int l = 0; l < num_layers(); ++l) {
      // act[l+1] = f(W act[l] + b)
      const Layer& layer = layers_[l];
      auto out = Cols(ws.act[l + 1], c0, n);
      const auto in = ConstCols(ws.act[l], c0, n);
      Epilogue<S> epilogue;
      epilogue.bias = params + layer.b_offset;
      epilogue.relu = layer.activation == Activation::kRelu;
      epilogue.tanh = layer.activation == Activation::kTanh;
      if (!KernelProduct(layer.out, n, layer.in, params + layer.w_offset, layer.out, in.data(), 1,
                         layer.in, out.data(), layer.out, false, epilogue)) {
        out.noalias() = Weight(params, l) * in;
        out.colwise() += Bias(params, l);
        ApplyActivation(layer.activation, out);
      }
    }
  }
}

template <typename S>
void Mlp<S>::Backward(const S* params, ConstMatrixRef<S> d_output, MlpWorkspace<S>& ws, S* grad,
                      bool accumulate, bool input_grad) const {
  const int batch = ws.batch;
  const int last = num_layers() - 1;
  TS_CHECK_EQ(d_output.rows(), spec_.output_dim);
  TS_CHECK_EQ(d_output.cols(), batch);
  TS_CHECK(grad != nullptr || input_grad) << "Backward with neither parameter nor input gradients";
  for (int c0 = 0; c0 < batch; c0 += kChunk) {
    const int n = std::min(kChunk, batch - c0);
    const bool add = accumulate || c0 > 0;
    // Each chunk's errors go into the same columns [0, n) of ws.delta, which stay in cache.
    // delta_L = dL/dy * f'(z_L)
    Cols(ws.delta[last], 0, n) = d_output.middleCols(c0, n);
    MultiplyByDerivative(layers_[last].activation, ConstCols(ws.act[last + 1], c0, n),
                         Cols(ws.delta[last], 0, n));
    for (int l = last; l >= 0; --l) {
      const auto delta = ConstCols(ws.delta[l], 0, n);
      const auto input = ConstCols(ws.act[l], c0, n);
      // dL/dW = delta act^T, dL/db = delta 1
      const Layer& layer = layers_[l];
      if (grad != nullptr) {
        auto g_w = Weight(grad, l);
        auto g_b = Bias(grad, l);
        // delta (out x n) times input^T: B(p, j) = input(j, p).
        const bool done = KernelProduct(layer.out, layer.in, n, delta.data(), layer.out,
                                        input.data(), layer.in, 1, g_w.data(), layer.out, add);
        if (add) {
          if (!done) g_w.noalias() += delta * input.transpose();
          g_b += delta.rowwise().sum();
        } else {
          if (!done) g_w.noalias() = delta * input.transpose();
          g_b = delta.rowwise().sum();
        }
      }
      // delta_{l-1} = (W^T delta_l) * f'(z_{l-1})
      if (l > 0 || input_grad) {
        auto prev = l > 0 ? Cols(ws.delta[l - 1], 0, n) : Cols(ws.d_input, c0, n);
        const auto w = Weight(params, l);
        const S* w_t = TransposedWeight(w, ws);
        // The activation's derivative goes into the kernel's epilogue.
        Epilogue<S> epilogue;
        if (l > 0) {
          const Activation a = layers_[l - 1].activation;
          epilogue.mask = a == Activation::kRelu ? input.data() : nullptr;
          epilogue.tanh_of = a == Activation::kTanh ? input.data() : nullptr;
          epilogue.ld_mask = layer.in;
        }
        if (w_t == nullptr || !KernelProduct(layer.in, n, layer.out, w_t, layer.in, delta.data(), 1,
                                             layer.out, prev.data(), layer.in, false, epilogue)) {
          prev.noalias() = w.transpose() * delta;
          if (l > 0) MultiplyByDerivative(layers_[l - 1].activation, input, prev);
        }
      }
    }
  }
}

template <typename S>
void Mlp<S>::Jvp(const S* params, const S* v, MlpWorkspace<S>& ws, MlpWorkspace<S>& tangent) const {
  const int batch = ws.batch;
  TS_CHECK_LE(batch, tangent.max_batch);
  tangent.batch = batch;
  for (int c0 = 0; c0 < batch; c0 += kChunk) {
    const int n = std::min(kChunk, batch - c0);
    for (int l = 0; l < num_layers(); ++l) {
      // dz = W t_l + dW act_l + db ; t_{l+1} = f'(z) dz  (t_0 = 0: the input is fixed)
      const Layer& layer = layers_[l];
      auto t_out = Cols(tangent.act[l + 1], c0, n);
      const auto in = ConstCols(ws.act[l], c0, n);
      if (!KernelProduct(layer.out, n, layer.in, v + layer.w_offset, layer.out, in.data(), 1,
                         layer.in, t_out.data(), layer.out, false))
        t_out.noalias() = Weight(v, l) * in;
      if (l > 0) {
        const auto t_in = ConstCols(tangent.act[l], c0, n);
        if (!KernelProduct(layer.out, n, layer.in, params + layer.w_offset, layer.out, t_in.data(),
                           1, layer.in, t_out.data(), layer.out, true))
          t_out.noalias() += Weight(params, l) * t_in;
      }
      t_out.colwise() += Bias(v, l);
      MultiplyByDerivative(layers_[l].activation, ConstCols(ws.act[l + 1], c0, n), t_out);
    }
  }
}

template class Mlp<float>;
template class Mlp<double>;

}  // namespace tailsafe::core

#include "verify/bounds.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "core/check.h"
#include "core/interval.h"

namespace tailsafe::verify {

using core::Activation;
using Eigen::MatrixXd;
using Eigen::VectorXd;

namespace {

template <typename S>
std::vector<Network::Layer> LayersOf(const core::Mlp<S>& mlp, const S* params) {
  std::vector<Network::Layer> layers;
  for (int l = 0; l < mlp.num_layers(); ++l) {
    Network::Layer layer;
    layer.w = mlp.Weight(params, l).template cast<double>();
    layer.b = mlp.Bias(params, l).template cast<double>();
    layer.act = mlp.layer(l).activation;
    layers.push_back(std::move(layer));
  }
  return layers;
}

// The margin CROWN's bounds are widened by (see the header).
double Margin(double bound) { return 1e-9 * (1 + std::abs(bound)); }

// Lines s_L z + b_L <= act(z) <= s_U z + b_U on [l, u]; alpha_lower is the ReLU lower slope of an
// unstable neuron (l < 0 < u).
struct Lines {
  double s_lower = 1, b_lower = 0, s_upper = 1, b_upper = 0;
  bool unstable_relu = false;
};

Lines Relax(Activation act, double l, double u, double alpha_lower) {
  Lines r;
  switch (act) {
    case Activation::kIdentity:
      return r;
    case Activation::kRelu:
      if (u <= 0) {
        r.s_lower = r.s_upper = 0;
      } else if (l < 0) {
        r.unstable_relu = true;
        r.s_upper = u / (u - l);
        r.b_upper = -r.s_upper * l;
        r.s_lower = alpha_lower;
      }
      return r;
    case Activation::kTanh: {
      const double tl = std::tanh(l), tu = std::tanh(u);
      double s;
      if (u - l > 1e-9) {
        s = (tu - tl) / (u - l);
      } else {
        const double t = std::tanh(0.5 * (l + u));
        s = 1 - t * t;
      }
      s = std::clamp(s, 0.0, 1.0);
      // g(z) = tanh(z) - s z at the ends and its stationary points +-atanh(sqrt(1 - s)).
      double lo = std::min(tl - s * l, tu - s * u), hi = std::max(tl - s * l, tu - s * u);
      if (s < 1) {
        const double z = std::atanh(std::sqrt(1 - s));
        for (double c : {-z, z})
          if (c > l && c < u) {
            const double g = std::tanh(c) - s * c;
            lo = std::min(lo, g);
            hi = std::max(hi, g);
          }
      }
      r.s_lower = r.s_upper = s;
      r.b_lower = lo - 1e-12;
      r.b_upper = hi + 1e-12;
      return r;
    }
  }
  return r;
}

double AdaptiveSlope(double l, double u) { return u >= -l ? 1.0 : 0.0; }

}  // namespace

Network::Network(const core::Mlp<float>& mlp, const float* params)
    : layers_(LayersOf(mlp, params)) {}
Network::Network(const core::Mlp<double>& mlp, const double* params)
    : layers_(LayersOf(mlp, params)) {}
Network::Network(std::vector<Layer> layers) : layers_(std::move(layers)) {
  TS_CHECK(!layers_.empty());
}

VectorXd Network::Forward(const VectorXd& x) const {
  VectorXd a = x;
  for (const Layer& layer : layers_) {
    a = layer.w * a + layer.b;
    if (layer.act == Activation::kRelu) a = a.cwiseMax(0.0);
    if (layer.act == Activation::kTanh) a = a.array().tanh().matrix();
  }
  return a;
}

core::Result<BoundMethod> ParseBoundMethod(const std::string& name) {
  if (name == "ibp") return BoundMethod::kIbp;
  if (name == "crown") return BoundMethod::kCrown;
  if (name == "alpha-crown") return BoundMethod::kAlphaCrown;
  return core::InvalidArgument("unknown bound method '" + name + "' (ibp, crown, alpha-crown)");
}

const char* BoundMethodName(BoundMethod m) {
  switch (m) {
    case BoundMethod::kIbp:
      return "ibp";
    case BoundMethod::kCrown:
      return "crown";
    case BoundMethod::kAlphaCrown:
      return "alpha-crown";
  }
  return "?";
}

std::vector<Box> IntervalBounds(const Network& net, const Box& input) {
  std::vector<Box> out;
  Box a = input;
  for (const Network::Layer& layer : net.layers()) {
    Box z;
    const Eigen::Index n = layer.w.rows();
    z.lo.resize(n);
    z.hi.resize(n);
    for (Eigen::Index i = 0; i < n; ++i) {
      double lo = layer.b(i), hi = layer.b(i);
      for (Eigen::Index j = 0; j < layer.w.cols(); ++j) {
        const double w = layer.w(i, j);
        const double t_lo = w >= 0 ? w * a.lo(j) : w * a.hi(j);
        const double t_hi = w >= 0 ? w * a.hi(j) : w * a.lo(j);
        lo = core::RoundDown(lo + core::RoundDown(t_lo));
        hi = core::RoundUp(hi + core::RoundUp(t_hi));
      }
      z.lo(i) = lo;
      z.hi(i) = hi;
    }
    out.push_back(z);
    a = z;
    if (layer.act == Activation::kRelu) {
      a.lo = a.lo.cwiseMax(0.0);
      a.hi = a.hi.cwiseMax(0.0);
    } else if (layer.act == Activation::kTanh) {
      for (Eigen::Index i = 0; i < n; ++i) {
        a.lo(i) = std::max(-1.0, core::RoundDown(std::tanh(a.lo(i)), 4));
        a.hi(i) = std::min(1.0, core::RoundUp(std::tanh(a.hi(i)), 4));
      }
    }
  }
  out.push_back(a);
  return out;
}

Crown::Crown(const Network& net, const Box& input) : net_(net), input_(input) {
  const std::vector<Box> ibp = IntervalBounds(net, input);
  const int layers = static_cast<int>(net.layers().size());
  for (int k = 0; k < layers; ++k) {
    const Eigen::Index n = net.layers()[k].w.rows();
    const MatrixXd eye = MatrixXd::Identity(n, n);
    VectorXd lo = Backward(k, eye), hi = -Backward(k, -eye);
    for (Eigen::Index i = 0; i < n; ++i) {
      lo(i) = std::max(lo(i) - Margin(lo(i)), ibp[k].lo(i));
      hi(i) = std::min(hi(i) + Margin(hi(i)), ibp[k].hi(i));
    }
    pre_.push_back({lo, hi});
  }
}

VectorXd Crown::Backward(int layer, MatrixXd lambda) const {
  MatrixXd m;
  VectorXd cst;
  BackwardLinear(layer, std::move(lambda), &m, &cst);
  cst += m.cwiseMax(0.0) * input_.lo + m.cwiseMin(0.0) * input_.hi;
  return cst;
}

void Crown::LinearLowerBounds(const MatrixXd& lambda, MatrixXd* a, VectorXd* b) const {
  BackwardLinear(static_cast<int>(net_.layers().size()) - 1, lambda, a, b);
}

void Crown::BackwardLinear(int layer, MatrixXd lambda, MatrixXd* m_out, VectorXd* cst_out) const {
  const auto& layers = net_.layers();
  VectorXd cst = lambda * layers[layer].b;
  MatrixXd m = lambda * layers[layer].w;  // on a_{layer-1}
  for (int l = layer - 1; l >= 0; --l) {
    const Eigen::Index n = layers[l].w.rows();
    VectorXd sl(n), bl(n), su(n), bu(n);
    for (Eigen::Index j = 0; j < n; ++j) {
      const double lo = pre_[l].lo(j), hi = pre_[l].hi(j);
      const Lines r = Relax(layers[l].act, lo, hi, AdaptiveSlope(lo, hi));
      sl(j) = r.s_lower;
      bl(j) = r.b_lower;
      su(j) = r.s_upper;
      bu(j) = r.b_upper;
    }
    const MatrixXd pos = m.cwiseMax(0.0), neg = m.cwiseMin(0.0);
    cst += pos * bl + neg * bu;
    lambda = pos * sl.asDiagonal() + neg * su.asDiagonal();  // on z_l
    cst += lambda * layers[l].b;
    m = lambda * layers[l].w;
  }
  *m_out = std::move(m);
  *cst_out = std::move(cst);
}

std::vector<VectorXd> Crown::AdaptiveAlpha() const {
  std::vector<VectorXd> alpha;
  for (const Box& b : pre_) {
    VectorXd a(b.size());
    for (int j = 0; j < b.size(); ++j) a(j) = AdaptiveSlope(b.lo(j), b.hi(j));
    alpha.push_back(a);
  }
  return alpha;
}

double Crown::LowerBound(const VectorXd& c, const std::vector<VectorXd>& alpha,
                         std::vector<VectorXd>* d_alpha) const {
  const auto& layers = net_.layers();
  const int L = static_cast<int>(layers.size());
  // The forward sweep from the output: mu_l on a_l, the chosen lines, lambda_l on z_l.
  std::vector<VectorXd> mu(L), slope(L), intercept(L), lambda(L);
  std::vector<std::vector<bool>> relu_lower(L);
  VectorXd coef = c;
  double cst = 0;
  for (int l = L - 1; l >= 0; --l) {
    const Eigen::Index n = layers[l].w.rows();
    mu[l] = coef;
    slope[l].resize(n);
    intercept[l].resize(n);
    relu_lower[l].assign(n, false);
    for (Eigen::Index j = 0; j < n; ++j) {
      const double lo = pre_[l].lo(j), hi = pre_[l].hi(j);
      const double a = std::isnan(alpha[l](j)) ? AdaptiveSlope(lo, hi) : alpha[l](j);
      const Lines r = Relax(layers[l].act, lo, hi, a);
      const bool lower = coef(j) >= 0;
      slope[l](j) = lower ? r.s_lower : r.s_upper;
      intercept[l](j) = lower ? r.b_lower : r.b_upper;
      relu_lower[l][j] = lower && r.unstable_relu;
    }
    cst += coef.dot(intercept[l]);
    lambda[l] = coef.cwiseProduct(slope[l]);
    cst += lambda[l].dot(layers[l].b);
    coef = layers[l].w.transpose() * lambda[l];  // on a_{l-1}
  }
  double bound = cst;
  for (Eigen::Index i = 0; i < coef.size(); ++i)
    bound += coef(i) >= 0 ? coef(i) * input_.lo(i) : coef(i) * input_.hi(i);
  if (d_alpha) {
    // Reverse sweep (the choice of line is piecewise constant in alpha).
    d_alpha->assign(L, VectorXd());
    VectorXd g_coef(coef.size());
    for (Eigen::Index i = 0; i < coef.size(); ++i)
      g_coef(i) = coef(i) >= 0 ? input_.lo(i) : input_.hi(i);
    for (int l = 0; l < L; ++l) {
      const VectorXd g_lambda = layers[l].w * g_coef + layers[l].b;
      (*d_alpha)[l] = VectorXd::Zero(layers[l].w.rows());
      for (Eigen::Index j = 0; j < g_lambda.size(); ++j)
        if (relu_lower[l][j]) (*d_alpha)[l](j) = g_lambda(j) * mu[l](j);
      // d bound / d mu_l: through lambda = mu s and the intercept term mu . b.
      g_coef = g_lambda.cwiseProduct(slope[l]) + intercept[l];
    }
  }
  return bound;
}

double Crown::OptimisedLowerBound(const VectorXd& c, const AlphaOptions& o) const {
  std::vector<VectorXd> alpha = AdaptiveAlpha(), grad;
  double best = LowerBound(c, alpha, &grad), step = o.step;
  for (int it = 0; it < o.iterations; ++it, step *= o.decay) {
    double norm = 0;
    for (const VectorXd& g : grad) norm = std::max(norm, g.cwiseAbs().maxCoeff());
    if (norm == 0) break;
    for (std::size_t l = 0; l < alpha.size(); ++l)
      alpha[l] = (alpha[l] + (step / norm) * grad[l]).cwiseMax(0.0).cwiseMin(1.0);
    best = std::max(best, LowerBound(c, alpha, &grad));
  }
  return best;
}

Box OutputBounds(const Network& net, const Box& input, BoundMethod method,
                 const AlphaOptions& alpha) {
  TS_CHECK_EQ(input.size(), net.input_dim());
  TS_CHECK((input.lo.array() <= input.hi.array()).all() && input.lo.allFinite() &&
           input.hi.allFinite());
  const std::vector<Box> ibp = IntervalBounds(net, input);
  if (method == BoundMethod::kIbp) return ibp.back();
  const Crown crown(net, input);
  const int m = net.output_dim();
  Box out{VectorXd(m), VectorXd(m)};
  const std::vector<VectorXd> adaptive = crown.AdaptiveAlpha();
  for (int k = 0; k < m; ++k) {
    const VectorXd e = VectorXd::Unit(m, k);
    double lo, hi;
    if (method == BoundMethod::kAlphaCrown) {
      lo = crown.OptimisedLowerBound(e, alpha);
      hi = -crown.OptimisedLowerBound(-e, alpha);
    } else {
      lo = crown.LowerBound(e, adaptive, nullptr);
      hi = -crown.LowerBound(-e, adaptive, nullptr);
    }
    out.lo(k) = std::max(lo - Margin(lo), ibp.back().lo(k));
    out.hi(k) = std::min(hi + Margin(hi), ibp.back().hi(k));
  }
  return out;
}

}  // namespace tailsafe::verify

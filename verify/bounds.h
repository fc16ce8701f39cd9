// Bounds on the outputs of an MLP (core/mlp.h) over a box of inputs (report eq. 36): interval
// bound propagation, CROWN and alpha-CROWN.
//
// Layers l = 0 .. L-1: z_l = W_l a_{l-1} + b_l, a_l = act_l(z_l), a_{-1} = x, f(x) = a_{L-1}, with
// act identity, ReLU or tanh (every activation core::Mlp has, hidden and output).
//
//   ibp    interval arithmetic layer by layer (Gowal et al. 2018), in double with outward
//          rounding: every sum and product is computed to nearest and its lower (upper) end moved
//          one ulp down (up), which contains the exact result since round-to-nearest errs by at
//          most half an ulp; tanh's ends move 4 ulp, beyond glibc's documented 2-ulp error. (Not
//          Boost.Interval's rounding-mode switching, which GCC may reorder without
//          -frounding-math.) Sound in floating point.
//   crown  backward linear bounds (Zhang et al. 2018, "Efficient neural network robustness
//          certification with general activation functions", NeurIPS): each activation on its
//          pre-activation interval [l, u] is sandwiched by two lines, s_L z + b_L <= act(z) <=
//          s_U z + b_U, and c' f is bounded by substituting, from the output back to x, the line
//          that keeps the inequality for the sign of each coefficient, then minimising the linear
//          function of x over the box. ReLU with l < 0 < u: upper chord u (z - l) / (u - l), lower
//          alpha z with the adaptive alpha = 1[u >= -l]. tanh: both lines have the chord's slope
//          and the exact extreme intercepts of tanh(z) - s z on [l, u] (its stationary points are
//          +-atanh(sqrt(1 - s))), a sandwich for every interval, convex, concave or mixed. Every
//          layer's pre-activation bounds come from the same backward pass from that layer,
//          intersected with IBP's; the output bounds are intersected with IBP's too, so CROWN is
//          never looser than IBP.
//   alpha-crown  the ReLU lower slopes alpha in [0, 1] of the output bound, one set per output
//          bound, maximised by projected gradient ascent with the exact gradient of the bound
//          (Xu et al. 2021, "Fast and complete", ICLR); intermediate bounds stay CROWN's.
// CROWN's arithmetic is double to nearest; its bounds are widened by 1e-9 (1 + |bound|), far
// above the rounding of these sums (about 1e-15 relative per layer) - a margin, not a proof
// (the sampling tests check it).
#ifndef TAILSAFE_VERIFY_BOUNDS_H_
#define TAILSAFE_VERIFY_BOUNDS_H_

#include <string>
#include <vector>

#include "core/mlp.h"
#include "core/status.h"

namespace tailsafe::verify {

struct Box {
  Eigen::VectorXd lo, hi;
  int size() const { return static_cast<int>(lo.size()); }
  Eigen::VectorXd width() const { return hi - lo; }
};

// The network to bound, in double (float parameters convert exactly).
class Network {
 public:
  struct Layer {
    Eigen::MatrixXd w;
    Eigen::VectorXd b;
    core::Activation act = core::Activation::kIdentity;
  };
  Network(const core::Mlp<float>& mlp, const float* params);
  Network(const core::Mlp<double>& mlp, const double* params);
  explicit Network(std::vector<Layer> layers);
  const std::vector<Layer>& layers() const { return layers_; }
  int input_dim() const { return static_cast<int>(layers_.front().w.cols()); }
  int output_dim() const { return static_cast<int>(layers_.back().w.rows()); }
  Eigen::VectorXd Forward(const Eigen::VectorXd& x) const;

 private:
  std::vector<Layer> layers_;
};

enum class BoundMethod { kIbp, kCrown, kAlphaCrown };
core::Result<BoundMethod> ParseBoundMethod(const std::string& name);
const char* BoundMethodName(BoundMethod m);

struct AlphaOptions {
  int iterations = 100;
  double step = 0.5;    // initial step of the normalised gradient ascent
  double decay = 0.96;  // per iteration
};

// IBP: the boxes of every layer's pre-activation z_l and, last, of the output.
std::vector<Box> IntervalBounds(const Network& net, const Box& input);
// The output box by the method (input.lo <= input.hi, finite).
Box OutputBounds(const Network& net, const Box& input, BoundMethod method,
                 const AlphaOptions& alpha = {});

// CROWN's machinery, exposed for tests: pre-activation bounds of every layer, and the lower bound
// of c' f(x) over the box given the ReLU lower slopes of the last backward pass (one per neuron
// of every layer; NaN entries take the adaptive choice), with its gradient in those slopes.
class Crown {
 public:
  Crown(const Network& net, const Box& input);
  const std::vector<Box>& pre_activation() const { return pre_; }
  // alpha: per layer, per neuron (sizes of the layers' outputs).
  double LowerBound(const Eigen::VectorXd& c, const std::vector<Eigen::VectorXd>& alpha,
                    std::vector<Eigen::VectorXd>* d_alpha) const;
  // Linear lower bounds of the rows of lambda' z_{L-1} (the last layer's pre-activation) in the
  // input: lambda' z_{L-1}(x) >= a x + b over the box (CROWN's backward pass before its
  // minimisation over the box; upper bounds from -lambda).
  void LinearLowerBounds(const Eigen::MatrixXd& lambda, Eigen::MatrixXd* a,
                         Eigen::VectorXd* b) const;
  // The adaptive slopes (CROWN's alpha).
  std::vector<Eigen::VectorXd> AdaptiveAlpha() const;
  // max over alpha in [0, 1] by projected ascent from the adaptive slopes (alpha-CROWN).
  double OptimisedLowerBound(const Eigen::VectorXd& c, const AlphaOptions& o) const;

 private:
  // Lower bounds of the rows of lambda' z_layer over the box (relaxing layers below `layer`).
  Eigen::VectorXd Backward(int layer, Eigen::MatrixXd lambda) const;
  // The same before the minimisation: lambda' z_layer >= m x + cst.
  void BackwardLinear(int layer, Eigen::MatrixXd lambda, Eigen::MatrixXd* m,
                      Eigen::VectorXd* cst) const;
  const Network& net_;
  Box input_;
  std::vector<Box> pre_;  // pre-activation bounds z_l
};

}  // namespace tailsafe::verify

#endif  // TAILSAFE_VERIFY_BOUNDS_H_

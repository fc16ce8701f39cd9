#include "core/gemm.h"

#include <gtest/gtest.h>

#include <cstring>
#include <vector>

#include "core/mlp.h"
#include "core/rng.h"
#include "core/types.h"
#include "tests/testing/sanitizer.h"

// The kernel's reference is Eigen's own product of the same operands (and the Eigen expressions
// of the epilogue): equal bit for bit, so that no training result changes with the kernel.
namespace tailsafe::core {
namespace {

using MapF = Eigen::Map<Matrix<float>>;
using ConstMapF = Eigen::Map<const Matrix<float>>;

// Tests of the kernel's exactness need it compiled (AVX-512); elsewhere it declines every shape.

Matrix<float> Random(int rows, int cols, Rng& rng) {
  Matrix<float> m(rows, cols);
  for (Eigen::Index i = 0; i < m.size(); ++i) m.data()[i] = static_cast<float>(rng.Normal());
  return m;
}

template <typename A, typename B>
bool SameBits(const A& a_expr, const B& b_expr) {
  const Matrix<float> a = a_expr, b = b_expr;
  return a.rows() == b.rows() && a.cols() == b.cols() &&
         std::memcmp(a.data(), b.data(), sizeof(float) * a.size()) == 0;
}

enum class Form { kAB, kABt, kAtB };  // W x, delta x^T, W^T delta

// Runs C (=|+=) A B with Eigen and with GemmF32 on the same operands; A is m x k, B k x n.
void ExpectSameAsEigen(int m, int n, int k, Form form, bool accumulate, Rng& rng) {
  const Matrix<float> a = Random(m, k, rng), b = Random(k, n, rng);
  const Matrix<float> a_t = a.transpose(), b_t = b.transpose();
  const Matrix<float> c0 = Random(m, n, rng);
  Matrix<float> eigen = c0, kernel = c0;
  MapF ce(eigen.data(), m, n);
  const ConstMapF am(a.data(), m, k), bm(b.data(), k, n), atm(a_t.data(), k, m),
      btm(b_t.data(), n, k);
  bool applied = false;
  switch (form) {
    case Form::kAB:
      accumulate ? ce.noalias() += am * bm : ce.noalias() = am * bm;
      applied = GemmF32(m, n, k, a.data(), m, b.data(), 1, k, kernel.data(), m, accumulate);
      break;
    case Form::kABt:
      accumulate ? ce.noalias() += am * btm.transpose() : ce.noalias() = am * btm.transpose();
      applied = GemmF32(m, n, k, a.data(), m, b_t.data(), n, 1, kernel.data(), m, accumulate);
      break;
    case Form::kAtB:
      accumulate ? ce.noalias() += atm.transpose() * bm : ce.noalias() = atm.transpose() * bm;
      applied = GemmF32(m, n, k, a.data(), m, b.data(), 1, k, kernel.data(), m, accumulate);
      break;
  }
  ASSERT_EQ(applied, GemmF32Applies(m, n, k));
  if (!applied) {
    EXPECT_TRUE(SameBits(kernel, c0)) << "C touched where the kernel does not apply";
    return;
  }
  EXPECT_TRUE(SameBits(eigen, kernel))
      << "m=" << m << " n=" << n << " k=" << k << " form=" << static_cast<int>(form)
      << " accumulate=" << accumulate << " max diff " << (eigen - kernel).cwiseAbs().maxCoeff();
}

#if defined(__AVX512F__)

TEST(GemmF32, EqualsEigensProductBitForBitOnRandomShapes) {
  Rng rng(11);
  const int rows[] = {16, 32, 48, 64, 80, 96, 112, 128, 256};
  int applied = 0;
  const int trials = testing::Trials(600);
  for (int trial = 0; trial < trials; ++trial) {
    const int m = rows[rng.UniformInt(9)];
    const int n = 2 + static_cast<int>(rng.UniformInt(300));
    const int k = 1 + static_cast<int>(rng.UniformInt(300));
    const Form form = static_cast<Form>(rng.UniformInt(3));
    ExpectSameAsEigen(m, n, k, form, rng.UniformInt(2) == 1, rng);
    applied += GemmF32Applies(m, n, k);
    if (HasFailure()) return;
  }
  EXPECT_GT(applied, trials * 5 / 6);
}

// Depths beyond Eigen's kc (blocks summed into C one after another), columns beyond its nc,
// rows beyond its mc, and the column remainders of the single-packet rows' groups of 4.
TEST(GemmF32, EqualsEigenWhereEigenBlocksTheProduct) {
  Rng rng(12);
  if (testing::UnderSanitizer()) {  // -O0: one blocked depth and the column remainders
    ExpectSameAsEigen(64, 64, 500, Form::kABt, true, rng);
    for (int n = 2; n <= 13; ++n) ExpectSameAsEigen(16, n, 64, Form::kAB, false, rng);
    return;
  }
  for (int k : {232, 233, 500, 1100})
    for (Form form : {Form::kAB, Form::kABt, Form::kAtB})
      ExpectSameAsEigen(64, 256, k, form, true, rng);
  ExpectSameAsEigen(64, 5000, 64, Form::kAB, false, rng);
  ExpectSameAsEigen(1024, 300, 200, Form::kAB, false, rng);
  for (int n = 2; n <= 13; ++n) ExpectSameAsEigen(16, n, 64, Form::kAB, false, rng);
}

TEST(GemmF32, EpilogueEqualsTheEigenExpressionsItReplaces) {
  Rng rng(13);
  for (int n : {3, 64, 257}) {
    const int m = 64, k = 64;
    const Matrix<float> w = Random(m, k, rng), x = Random(k, n, rng), y = Random(m, n, rng);
    const Vector<float> bias = Random(m, 1, rng);
    const ConstMapF wm(w.data(), m, k), xm(x.data(), k, n);
    // A zero and a -0 among the ReLU mask's entries.
    Matrix<float> mask = y;
    mask(0, 0) = 0.0f;
    mask(1, 0) = -0.0f;
    // f(W x + b) with f = ReLU, as Mlp's Forward wrote it in Eigen.
    Matrix<float> eigen(m, n), kernel(m, n);
    MapF(eigen.data(), m, n).noalias() = wm * xm;
    eigen.colwise() += bias;
    eigen = eigen.array().max(0.0f);
    GemmEpilogue relu;
    relu.bias = bias.data();
    relu.relu = true;
    ASSERT_TRUE(GemmF32(m, n, k, w.data(), m, x.data(), 1, k, kernel.data(), m, false, relu));
    EXPECT_TRUE(SameBits(eigen, kernel)) << "bias + relu, n=" << n;
    // (W x) * [mask > 0], the ReLU derivative.
    MapF(eigen.data(), m, n).noalias() = wm * xm;
    for (Eigen::Index i = 0; i < eigen.size(); ++i)
      if (!(mask.data()[i] > 0.0f)) eigen.data()[i] = 0.0f;
    GemmEpilogue derivative;
    derivative.mask = mask.data();
    derivative.ld_mask = m;
    ASSERT_TRUE(GemmF32(m, n, k, w.data(), m, x.data(), 1, k, kernel.data(), m, false, derivative));
    EXPECT_TRUE(SameBits(eigen, kernel)) << "relu derivative, n=" << n;
    // tanh(W x + b) and (W x) * (1 - y^2), as Mlp wrote them in Eigen.
    MapF(eigen.data(), m, n).noalias() = wm * xm;
    eigen.colwise() += bias;
    eigen = eigen.array().tanh();
    GemmEpilogue tanh;
    tanh.bias = bias.data();
    tanh.tanh = true;
    ASSERT_TRUE(GemmF32(m, n, k, w.data(), m, x.data(), 1, k, kernel.data(), m, false, tanh));
    EXPECT_TRUE(SameBits(eigen, kernel)) << "bias + tanh, n=" << n;
    const Matrix<float> t = y.array().tanh();
    MapF(eigen.data(), m, n).noalias() = wm * xm;
    eigen.array() *= 1.0f - t.array().square();
    GemmEpilogue tanh_derivative;
    tanh_derivative.tanh_of = t.data();
    tanh_derivative.ld_mask = m;
    ASSERT_TRUE(
        GemmF32(m, n, k, w.data(), m, x.data(), 1, k, kernel.data(), m, false, tanh_derivative));
    EXPECT_TRUE(SameBits(eigen, kernel)) << "tanh derivative, n=" << n;
  }
}

// An epilogue over several depth blocks is applied once, to the whole sum.
TEST(GemmF32, EpilogueAppliesAfterTheLastDepthBlock) {
  Rng rng(14);
  const int m = 32, n = 40, k = 900;
  const Matrix<float> a = Random(m, k, rng), b = Random(k, n, rng);
  const Vector<float> bias = Random(m, 1, rng);
  Matrix<float> eigen(m, n), kernel(m, n);
  MapF(eigen.data(), m, n).noalias() = ConstMapF(a.data(), m, k) * ConstMapF(b.data(), k, n);
  eigen.colwise() += bias;
  GemmEpilogue e;
  e.bias = bias.data();
  ASSERT_TRUE(GemmF32(m, n, k, a.data(), m, b.data(), 1, k, kernel.data(), m, false, e));
  EXPECT_TRUE(SameBits(eigen, kernel));
}

#endif  // __AVX512F__

TEST(GemmF32, LeavesToEigenTheShapesItDoesNotTake) {
  EXPECT_FALSE(GemmF32Applies(63, 64, 64));  // rows not whole packets
  EXPECT_FALSE(GemmF32Applies(1, 64, 64));
  EXPECT_FALSE(GemmF32Applies(64, 1, 64));  // a matrix-vector product
  EXPECT_FALSE(GemmF32Applies(16, 2, 1));   // Eigen's coefficient-based small product
  Rng rng(15);
  ExpectSameAsEigen(63, 64, 64, Form::kAB, false, rng);
  ExpectSameAsEigen(64, 1, 64, Form::kAB, true, rng);
}

// The networks' float passes with the kernel equal the plain Eigen expressions of the layers
// (forward, parameter and input gradients, accumulation, Jvp), over batches beyond one chunk.
struct Reference {
  const Mlp<float>& mlp;
  std::vector<Matrix<float>> act;
  void Forward(const float* p, const Matrix<float>& x) {
    act = {x};
    for (int l = 0; l < mlp.num_layers(); ++l) {
      Matrix<float> z(mlp.layer(l).out, x.cols());
      for (Eigen::Index c0 = 0; c0 < x.cols(); c0 += 256) {
        const Eigen::Index n = std::min<Eigen::Index>(256, x.cols() - c0);
        MapF zc(z.data() + c0 * z.rows(), z.rows(), n);
        zc.noalias() =
            mlp.Weight(p, l) * ConstMapF(act[l].data() + c0 * act[l].rows(), act[l].rows(), n);
        zc.colwise() += mlp.Bias(p, l);
      }
      switch (mlp.layer(l).activation) {
        case Activation::kTanh:
          z = z.array().tanh();
          break;
        case Activation::kRelu:
          z = z.array().max(0.0f);
          break;
        case Activation::kIdentity:
          break;
      }
      act.push_back(z);
    }
  }
  // Tangent of the output along v, for one chunk: t_{l+1} = f'(z_l) (V_l act_l + W_l t_l + c_l).
  Matrix<float> Jvp(const float* p, const float* v) const {
    Matrix<float> t;
    for (int l = 0; l < mlp.num_layers(); ++l) {
      Matrix<float> out(mlp.layer(l).out, act[l].cols());
      MapF om(out.data(), out.rows(), out.cols());
      om.noalias() = mlp.Weight(v, l) * ConstMapF(act[l].data(), act[l].rows(), act[l].cols());
      if (l > 0) om.noalias() += mlp.Weight(p, l) * ConstMapF(t.data(), t.rows(), t.cols());
      om.colwise() += mlp.Bias(v, l);
      if (mlp.layer(l).activation == Activation::kTanh)
        out.array() *= 1.0f - act[l + 1].array().square();
      if (mlp.layer(l).activation == Activation::kRelu)
        for (Eigen::Index i = 0; i < out.size(); ++i)
          if (!(act[l + 1].data()[i] > 0.0f)) out.data()[i] = 0.0f;
      t = out;
    }
    return t;
  }
  // Gradients of one chunk (batch <= 256) into grad, dL/dinput into d_input.
  void Backward(const float* p, const Matrix<float>& dy, float* grad, Matrix<float>* d_input) {
    Matrix<float> delta = dy;
    for (int l = mlp.num_layers() - 1; l >= 0; --l) {
      const ConstMapF dm(delta.data(), delta.rows(), delta.cols());
      const ConstMapF in(act[l].data(), act[l].rows(), act[l].cols());
      mlp.Weight(grad, l).noalias() = dm * in.transpose();
      mlp.Bias(grad, l) = dm.rowwise().sum();
      Matrix<float> prev(mlp.layer(l).in, delta.cols());
      MapF(prev.data(), prev.rows(), prev.cols()).noalias() = mlp.Weight(p, l).transpose() * dm;
      if (l > 0) {
        if (mlp.layer(l - 1).activation == Activation::kTanh)
          prev.array() *= 1.0f - act[l].array().square();
        if (mlp.layer(l - 1).activation == Activation::kRelu)
          for (Eigen::Index i = 0; i < prev.size(); ++i)
            if (!(act[l].data()[i] > 0.0f)) prev.data()[i] = 0.0f;
      } else {
        *d_input = prev;
      }
      delta = prev;
    }
  }
};

TEST(Mlp, FloatPassesWithTheKernelEqualThePlainEigenLayers) {
  for (Activation activation : {Activation::kTanh, Activation::kRelu}) {
    const Mlp<float> mlp(MlpSpec{5, {64, 48}, 16, activation, Activation::kIdentity});
    Vector<float> p(mlp.num_params());
    Rng rng(21);
    mlp.Init(p, rng, {InitScheme::kUniformFanIn, 1, 1});
    for (int batch : {2, 100, 600}) {
      const Matrix<float> x = Random(5, batch, rng);
      auto ws = mlp.MakeWorkspace(batch);
      mlp.Forward(p.data(), x, ws);
      Reference ref{mlp, {}};
      ref.Forward(p.data(), x);
      EXPECT_TRUE(SameBits(ws.output(), ref.act.back())) << "forward, batch " << batch;
      if (batch > 256) continue;  // the reference's backward is one chunk
      const Matrix<float> dy = Random(16, batch, rng);
      Vector<float> grad(mlp.num_params()), ref_grad(mlp.num_params());
      Matrix<float> ref_d_input;
      mlp.Backward(p.data(), dy, ws, grad.data(), false, true);
      ref.Backward(p.data(), dy, ref_grad.data(), &ref_d_input);
      EXPECT_TRUE(SameBits(grad, ref_grad)) << "gradients, batch " << batch;
      EXPECT_TRUE(SameBits(ws.d_input.leftCols(batch), ref_d_input)) << "input gradient";
      const Vector<float> v = Random(mlp.num_params(), 1, rng);
      auto tangent = mlp.MakeWorkspace(batch);
      mlp.Jvp(p.data(), v.data(), ws, tangent);
      EXPECT_TRUE(SameBits(tangent.output(), ref.Jvp(p.data(), v.data()))) << "jvp";
    }
  }
}

}  // namespace
}  // namespace tailsafe::core

// Conjugate gradient for H x = b with H symmetric positive definite, given only products H v
// (Hestenes & Stiefel 1952; the TRPO / CPO step direction, Schulman et al. 2015, appendix C).
#ifndef TAILSAFE_CORE_CG_H_
#define TAILSAFE_CORE_CG_H_

#include <cmath>
#include <functional>

#include "core/types.h"

namespace tailsafe::core {

struct CgResult {
  int iterations = 0;
  double residual_norm = 0;  // ||b - H x||
};

// hvp(v, out) writes H v. Starts from x = 0; stops after max_iters or when ||r|| <= tol.
// Scratch vectors are the caller's (size n each) so repeated solves do not allocate.
template <typename S>
CgResult ConjugateGradient(const std::function<void(const Vector<S>&, Vector<S>&)>& hvp,
                           const Vector<S>& b, Vector<S>& x, int max_iters, double tol,
                           Vector<S>& r, Vector<S>& p, Vector<S>& hp) {
  x.setZero();
  r = b;
  p = b;
  double rr = static_cast<double>(r.squaredNorm());
  CgResult out;
  for (int i = 0; i < max_iters && std::sqrt(rr) > tol; ++i) {
    hvp(p, hp);
    const double php = static_cast<double>(p.dot(hp));
    if (!(php > 0)) break;  // not positive definite along p: stop with the current iterate
    const S alpha = static_cast<S>(rr / php);
    x += alpha * p;
    r -= alpha * hp;
    const double rr_new = static_cast<double>(r.squaredNorm());
    p = r + static_cast<S>(rr_new / rr) * p;
    rr = rr_new;
    out.iterations = i + 1;
  }
  out.residual_norm = std::sqrt(rr);
  return out;
}

}  // namespace tailsafe::core

#endif  // TAILSAFE_CORE_CG_H_

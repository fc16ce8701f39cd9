// The members of envs::TemplatedModel (envs/env.h): each instantiates the model's templated
// expression. Included only by a model's .cpp, before `template class TemplatedModel<Model>;`.
#ifndef TAILSAFE_ENVS_TEMPLATED_MODEL_H_
#define TAILSAFE_ENVS_TEMPLATED_MODEL_H_

#include "envs/env.h"

namespace tailsafe::envs {

template <typename Derived>
void TemplatedModel<Derived>::Drift(const double* s, double* f) const {
  static_cast<const Derived&>(*this).DriftOf(s, f);
}
template <typename Derived>
void TemplatedModel<Derived>::InputMatrix(const double* s, double* g) const {
  static_cast<const Derived&>(*this).InputMatrixOf(s, g);
}
template <typename Derived>
bool TemplatedModel<Derived>::DriftBox(const core::Interval* s, core::Interval* f) const {
  static_cast<const Derived&>(*this).DriftOf(s, f);
  return true;
}
template <typename Derived>
bool TemplatedModel<Derived>::InputMatrixBox(const core::Interval* s, core::Interval* g) const {
  static_cast<const Derived&>(*this).InputMatrixOf(s, g);
  return true;
}
template <typename Derived>
bool TemplatedModel<Derived>::DriftDual(const core::IntervalDual* s, core::IntervalDual* f) const {
  static_cast<const Derived&>(*this).DriftOf(s, f);
  return true;
}
template <typename Derived>
bool TemplatedModel<Derived>::InputMatrixDual(const core::IntervalDual* s,
                                              core::IntervalDual* g) const {
  static_cast<const Derived&>(*this).InputMatrixOf(s, g);
  return true;
}

}  // namespace tailsafe::envs

#endif  // TAILSAFE_ENVS_TEMPLATED_MODEL_H_

// Under the `sanitize` test setup (an -O0 AddressSanitizer/UBSan build, TAILSAFE_SANITIZE=1),
// randomised tests run fewer trials and long learning tests are skipped: they run in full in
// the optimised default setup, and the sanitizer run is about memory and undefined behaviour.
#ifndef TAILSAFE_TESTS_TESTING_SANITIZER_H_
#define TAILSAFE_TESTS_TESTING_SANITIZER_H_

#include <algorithm>
#include <cstdlib>

namespace tailsafe::testing {

inline bool UnderSanitizer() {
  const char* v = std::getenv("TAILSAFE_SANITIZE");
  return v != nullptr && v[0] == '1';
}

// n normally, n / divisor (at least 1) under the sanitizers.
inline int Trials(int n, int divisor = 20) {
  return UnderSanitizer() ? std::max(1, n / divisor) : n;
}

}  // namespace tailsafe::testing

#endif  // TAILSAFE_TESTS_TESTING_SANITIZER_H_

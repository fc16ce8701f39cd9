// The tailsafe executable: every error that reaches here is reported in one line; exit code 3
// for a diverged run, 2 for everything else.
#include <cstdio>
#include <exception>

#include "experiments/cli/cli.h"
#include "experiments/runner/errors.h"

int main(int argc, char** argv) {
  try {
    return tailsafe::experiments::RunCli(argc, argv);
  } catch (const tailsafe::experiments::RunDiverged& e) {
    std::fprintf(stderr, "%s\n", e.what());
    return tailsafe::experiments::kExitDiverged;
  } catch (const tailsafe::experiments::UsageError& e) {
    std::fprintf(stderr, "%s\n", e.what());
  } catch (const std::exception& e) {
    std::fprintf(stderr, "tailsafe: error: %s\n", e.what());
  }
  return 2;
}

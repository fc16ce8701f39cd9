// The tailsafe executable: every error that reaches here is reported in one line, exit code 2.
#include <cstdio>
#include <exception>

#include "experiments/cli.h"

int main(int argc, char** argv) {
  try {
    return tailsafe::experiments::RunCli(argc, argv);
  } catch (const tailsafe::experiments::UsageError& e) {
    std::fprintf(stderr, "%s\n", e.what());
  } catch (const std::exception& e) {
    std::fprintf(stderr, "tailsafe: error: %s\n", e.what());
  }
  return 2;
}

cli_integration_tests = executable('cli_integration_tests',
  'cli_test.cpp',
  dependencies: [gtest_dep, core_dep, json_dep])
test('cli', cli_integration_tests, suite: 'integration', protocol: 'gtest', timeout: 450,
  args: ['--gtest_filter=-CliRun.Resume*:CliRun.Fuzz*'],
  env: ['TAILSAFE_BIN=' + tailsafe_exe.full_path()], depends: [tailsafe_exe])
# Resumption after SIGKILL and the fuzzed readers: many processes (about 1 s each under the
# sanitizers), so a test of their own that runs beside the rest.
test('cli-resume', cli_integration_tests, suite: 'integration', protocol: 'gtest', timeout: 600,
  args: ['--gtest_filter=CliRun.Resume*:CliRun.Fuzz*'],
  env: ['TAILSAFE_BIN=' + tailsafe_exe.full_path()], depends: [tailsafe_exe])

learning_integration_tests = executable('learning_integration_tests',
  'distributional_learning_test.cpp',
  'learning_test.cpp',
  'multi_objective_learning_test.cpp',
  'off_policy_learning_test.cpp',
  dependencies: [algos_dep, eigen_dep, gtest_dep])
test('learning', learning_integration_tests, suite: ['integration', 'learning'], protocol: 'gtest',
  timeout: 900)

slow_tests = executable('slow_tests',
  'tail_test.cpp',
  dependencies: [algos_dep, eigen_dep, gtest_dep])
test('slow', slow_tests, suite: ['slow'], protocol: 'gtest', timeout: 1800)

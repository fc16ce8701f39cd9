gtest_dep = dependency('gtest', main: true, required: true, include_type: 'system')

# Suites: `unit` (seconds) and `integration` (CLI, short runs) run by default; `slow` only with
# `meson test --setup slow` (or --suite slow). `sanitize` is for a build configured with
# -Db_sanitize=address,undefined (scripts/test.sh --sanitize).
add_test_setup('default', exclude_suites: ['slow'], is_default: true)
add_test_setup('slow')
add_test_setup('sanitize', exclude_suites: ['slow'],
  env: ['ASAN_OPTIONS=detect_leaks=1:abort_on_error=1:halt_on_error=1',
        'UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1'])

subdir('unit')
subdir('integration')

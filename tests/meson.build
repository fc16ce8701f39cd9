gtest_dep = dependency('gtest', main: true, required: true, include_type: 'system')

# Suites: `unit` (seconds) and `integration` (CLI, short runs) run by default; `slow` only with
# `meson test --setup slow` (or --suite slow). `sanitize` is for the -O0 build configured with
# -Db_sanitize=address,undefined (scripts/test.sh runs it after the default setup): randomised
# tests run fewer trials there and learning tests are skipped (tests/testing/sanitizer.h), as are
# the checks of Debian's libraries (deps) and of the tree's formatting; scripts/test.sh builds only
# the executables of the tests this setup runs.
add_test_setup('default', exclude_suites: ['slow'], is_default: true)
add_test_setup('slow')
# The -O0 sanitizer build runs a few times slower than the default one: the timeouts stretch.
add_test_setup('sanitize', exclude_suites: ['slow', 'learning', 'format', 'deps'],
  timeout_multiplier: 3,
  env: ['TAILSAFE_SANITIZE=1', 'ASAN_OPTIONS=detect_leaks=1:abort_on_error=1:halt_on_error=1',
        'UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1'])

# The tree stays formatted (.clang-format, clang-format 14 from Debian 12).
test('clang-format', find_program('bash'),
  args: [meson.project_source_root() / 'scripts' / 'check_format.sh', meson.project_source_root()],
  suite: 'format', timeout: 120)
# The README's option tables are the declarations' (scripts/option_tables.sh regenerates them).
test('options-doc', find_program('bash'),
  args: [meson.project_source_root() / 'scripts' / 'option_tables.sh', '--check',
         tailsafe_exe.full_path()],
  suite: 'format', depends: [tailsafe_exe], timeout: 60)

# The README's Table 1 is paper/'s (scripts/table1_readme.sh copies it).
test('table1-doc', find_program('bash'),
  args: [meson.project_source_root() / 'scripts' / 'table1_readme.sh', '--check'],
  suite: 'format', timeout: 60)

# The README's fronts, threshold and qp tables are paper/'s (the experiment scripts copy them).
foreach block : ['mo_fronts', 'adaptive_threshold', 'qp_multipliers', 'robustness', 'imitation',
                 'case_study', 'irl', 'verify', 'mpi_campaign', 'python_example',
                 'rltools_pendulum', 'profile_ppo', 'thread_scaling',
                 'mujoco_half_cheetah', 'profile_env_step', 'planar_joints']
  test(block + '-doc', find_program('bash'),
    args: [meson.project_source_root() / 'scripts' / 'readme_block.sh', block,
           'paper' / block + '.md', '--check', 'bash experiments/' + block + '.sh --tables'],
    workdir: meson.project_source_root(), suite: 'format', timeout: 60)
endforeach

subdir('unit')
subdir('integration')
subdir('slow')

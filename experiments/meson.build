# runner/: the application layer as a library (training and evaluating run directories, the
# registries, sweeps, tables, plots, benchmarks); cli/: the `tailsafe` front end over it, the
# only code that sees Boost.ProgramOptions.
# `tailsafe sweep --mpi`: optional; without MPI the flag is a clear error.
mpi_dep = dependency('mpi', language: 'cpp', required: get_option('mpi'))
# The C API only: the deprecated C++ bindings' headers do not compile warning-free.
runner_args = mpi_dep.found() ? ['-DTAILSAFE_MPI', '-DOMPI_SKIP_MPICXX', '-DMPICH_SKIP_MPICXX'] : []

runner_lib = static_library('tailsafe_runner',
  'runner/bench.cpp',
  'runner/config.cpp',
  'runner/files.cpp',
  'runner/pareto.cpp',
  'runner/plot.cpp',
  'runner/registry.cpp',
  'runner/adversarial.cpp',
  'runner/demos.cpp',
  'runner/irl.cpp',
  'runner/run.cpp',
  'runner/shielding.cpp',
  'runner/sweep.cpp',
  'runner/stats.cpp',
  'runner/table.cpp',
  'runner/render.cpp',
  'runner/verify.cpp',
  include_directories: top_inc,
  cpp_args: runner_args,
  dependencies: [algos_dep, envs_dep, shields_dep, verify_dep, json_dep, mpi_dep])
runner_dep = declare_dependency(link_with: runner_lib, include_directories: top_inc,
  dependencies: [algos_dep, envs_dep, shields_dep, verify_dep, mpi_dep])

cli_lib = static_library('tailsafe_cli',
  'cli/cli.cpp',
  'cli/commands.cpp',
  include_directories: top_inc,
  cpp_args: ['-DTAILSAFE_VERSION="' + meson.project_version() + '"'],
  dependencies: [runner_dep, boost_dep])

tailsafe_exe = executable('tailsafe', 'cli/main.cpp',
  link_with: cli_lib,
  dependencies: [runner_dep, boost_dep],
  install: true)

# `meson test --benchmark` (or `ninja benchmark`) runs the same figures as `tailsafe bench`.
benchmark('tailsafe-bench', tailsafe_exe, args: ['bench', '--json'], timeout: 600)

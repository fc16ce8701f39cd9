experiments_lib = static_library('tailsafe_experiments',
  'bench.cpp',
  'cli.cpp',
  'config.cpp',
  'plot.cpp',
  'train.cpp',
  'registry.cpp',
  'sweep.cpp',
  'table.cpp',
  include_directories: top_inc,
  cpp_args: ['-DTAILSAFE_VERSION="' + meson.project_version() + '"'],
  dependencies: [algos_dep, envs_dep, shields_dep, boost_dep])
experiments_dep = declare_dependency(link_with: experiments_lib, include_directories: top_inc,
  dependencies: [algos_dep, envs_dep, shields_dep, boost_dep])

tailsafe_exe = executable('tailsafe', 'main.cpp',
  dependencies: [experiments_dep],
  install: true)

# `meson test --benchmark` (or `ninja benchmark`) runs the same figures as `tailsafe bench`.
benchmark('tailsafe-bench', tailsafe_exe, args: ['bench', '--json'], timeout: 600)

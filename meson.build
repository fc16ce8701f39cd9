project('tailsafe', 'cpp',
  version: '0.1.0',
  meson_version: '>=1.0.0',
  license: 'MIT',
  default_options: [
    'cpp_std=c++20',
    'warning_level=2',
    'buildtype=debugoptimized',
    'b_ndebug=if-release',
  ])

cxx = meson.get_compiler('cpp')

# The CPU of the target machines has AVX-512 and FMA; Eigen's float GEMM needs them for the
# benchmark targets.
project_args = ['-DEIGEN_MPL2_ONLY']
if get_option('native')
  # GCC 12 reports false '(maybe) used uninitialized' warnings inside its own AVX-512 intrinsics
  # headers when Eigen's AVX-512 kernels are inlined (GCC bug 105593, fixed in GCC 13).
  project_args += cxx.get_supported_arguments(['-march=native'])
  if cxx.get_id() == 'gcc' and cxx.version().version_compare('<13')
    project_args += ['-Wno-maybe-uninitialized', '-Wno-uninitialized']
  endif
endif
# Lets tests forbid heap allocation inside Eigen (Eigen::internal::set_is_malloc_allowed); the
# check is an eigen_assert, so optimised release builds pay nothing.
if get_option('buildtype') != 'release'
  project_args += ['-DEIGEN_RUNTIME_NO_MALLOC']
endif
add_project_arguments(project_args, language: 'cpp')

# Dependencies: Debian packages only.
eigen_dep = dependency('eigen3', version: '>=3.4', include_type: 'system')
ode_dep = dependency('ode', version: '>=0.16', include_type: 'system')
nlopt_dep = dependency('nlopt', version: '>=2.7', include_type: 'system')
boost_dep = dependency('boost', version: '>=1.74', modules: ['program_options'], include_type: 'system')
thread_dep = dependency('threads')
# nlohmann/json: every JSON file is written and read with it (only in .cpp files: a heavy header).
json_dep = dependency('nlohmann_json', version: '>=3.11', include_type: 'system')
# Ceres ships no pkg-config file and its CMake config links the static library without
# SuiteSparse (undefined cholmod_* at link time); link the shared library directly.
ceres_dep = declare_dependency(dependencies: [
  cxx.find_library('ceres'), dependency('libglog', include_type: 'system'), dependency('gflags', include_type: 'system'), eigen_dep])

top_inc = include_directories('.')

subdir('core')
subdir('risk')
subdir('envs')
subdir('shields')  # core and envs; before algos so that training and evaluation can hold shields
subdir('verify')  # core
subdir('algos')
subdir('experiments')
subdir('python')
if get_option('tests')
  subdir('tests')
endif

summary({
  'native (-march=native)': get_option('native'),
  'tests': get_option('tests'),
  'sanitizers': get_option('b_sanitize'),
  'MPI (sweep --mpi)': mpi_dep.found(),
  'Python module': python_found,
}, section: 'tailsafe')

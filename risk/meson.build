risk_lib = static_library('tailsafe_risk',
  'quantile.cpp',
  'risk_measure.cpp',
  include_directories: top_inc,
  dependencies: [core_dep, boost_dep])
risk_dep = declare_dependency(link_with: risk_lib, include_directories: top_inc,
  dependencies: [core_dep])

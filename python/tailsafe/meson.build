tailsafe_py = py_inst.extension_module('_tailsafe', 'module.cpp',
  include_directories: top_inc,
  dependencies: [runner_dep, pybind11_dep, py_inst.dependency()],
  # pybind11's recommendation: hidden visibility for the module's symbols.
  gnu_symbol_visibility: 'inlineshidden')
fs = import('fs')
tailsafe_py_init = fs.copyfile('__init__.py')

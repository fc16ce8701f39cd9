# The Python module `tailsafe` (pybind11): optional (Meson option python). The package is laid
# out in the build folder as python/tailsafe/{__init__.py, _tailsafe*.so}, so that
# PYTHONPATH=build/python imports it without installing.
pymod = import('python')
# The interpreter whose headers and numpy the tests use: python3 on PATH if it has numpy, else
# Debian's (a pyenv or venv python3 on PATH often lacks numpy).
py_inst = pymod.find_installation('python3', modules: ['numpy'], required: false)
if not py_inst.found()
  py_inst = pymod.find_installation('/usr/bin/python3', modules: ['numpy'], required: false)
endif
pybind11_dep = dependency('pybind11', required: get_option('python'), include_type: 'system')
python_found = pybind11_dep.found() and py_inst.found() and not get_option('python').disabled()
if get_option('python').enabled() and not python_found
  error('python: enabled, but no python3 with numpy and its headers (python3-dev python3-numpy)')
endif

if python_found
  subdir('tailsafe')
  if get_option('tests')
    subdir('tests')
  endif
endif

# The private extension bevstruct._core; `pip install .` (scikit-build-core)
# builds it through this file and installs it into the bevstruct package.
#
# The interpreter is found deliberately: scikit-build-core passes the one that
# runs the build; a plain CMake build takes -DPython_EXECUTABLE=... (or the
# first python3 that FindPython accepts), never whatever an old FindPythonInterp
# or a pyenv shim would pick.
set(PYBIND11_FINDPYTHON ON)
find_package(Python 3.9 REQUIRED COMPONENTS Interpreter Development.Module)
if(NOT DEFINED pybind11_DIR AND NOT SKBUILD)
  # pybind11 from the chosen interpreter's site-packages (pip install pybind11), if it is there.
  execute_process(COMMAND "${Python_EXECUTABLE}" -m pybind11 --cmakedir
                  OUTPUT_VARIABLE _bv_pybind11_dir OUTPUT_STRIP_TRAILING_WHITESPACE
                  RESULT_VARIABLE _bv_rc ERROR_QUIET)
  if(_bv_rc EQUAL 0 AND EXISTS "${_bv_pybind11_dir}")
    set(pybind11_DIR "${_bv_pybind11_dir}")
  endif()
endif()
find_package(pybind11 2.10 REQUIRED CONFIG)
file(GLOB BEVSTRUCT_BIND_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
pybind11_add_module(_core MODULE ${BEVSTRUCT_BIND_SOURCES})
target_link_libraries(_core PRIVATE bevstruct::bevstruct bevstruct_dev_flags)
target_include_directories(_core PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
# The binding files are compiled as two unity batches over one precompiled
# header of pybind11, Eigen and OpenCV: each file used to parse those headers
# and instantiate the library's templates again (a third of the build).
target_precompile_headers(_core PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src/pch.hpp)
set_target_properties(_core PROPERTIES UNITY_BUILD ON UNITY_BUILD_BATCH_SIZE 6)
# bind_sim.cpp uses namespace bevstruct::sim, whose names (VisibilityConfig, …)
# clash with bevstruct's in a shared batch: it is compiled on its own.
set_source_files_properties(${CMAKE_CURRENT_SOURCE_DIR}/src/bind_sim.cpp PROPERTIES SKIP_UNITY_BUILD_INCLUSION ON)
if(SKBUILD)
  install(TARGETS _core LIBRARY DESTINATION bevstruct)
elseif(DEFINED BEVSTRUCT_PYTHON_OUTPUT_DIR)
  set_target_properties(_core PROPERTIES LIBRARY_OUTPUT_DIRECTORY ${BEVSTRUCT_PYTHON_OUTPUT_DIR})
endif()

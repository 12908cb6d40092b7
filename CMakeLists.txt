cmake_minimum_required(VERSION 3.21)

# The one version number lives in include/bevstruct/version.hpp.
file(STRINGS "${CMAKE_CURRENT_SOURCE_DIR}/include/bevstruct/version.hpp" _bv REGEX "^#define BEVSTRUCT_VERSION_(MAJOR|MINOR|PATCH) ")
foreach(_l IN LISTS _bv)
  string(REGEX MATCH "BEVSTRUCT_VERSION_(MAJOR|MINOR|PATCH) ([0-9]+)" _m "${_l}")
  set(_BV_${CMAKE_MATCH_1} ${CMAKE_MATCH_2})
endforeach()
project(bevstruct VERSION ${_BV_MAJOR}.${_BV_MINOR}.${_BV_PATCH} LANGUAGES CXX)

include(GNUInstallDirs)
include(CMakePackageConfigHelpers)

option(BEVSTRUCT_BUILD_TESTS "Build the Catch2 tests" ${PROJECT_IS_TOP_LEVEL})
option(BEVSTRUCT_BUILD_EXAMPLES "Build the examples" ${PROJECT_IS_TOP_LEVEL})
option(BEVSTRUCT_BUILD_BENCHMARKS "Build the benchmarks" ${PROJECT_IS_TOP_LEVEL})
# The Python extension is built by `pip install .` (scikit-build-core sets SKBUILD),
# or on request: a plain C++ configure never looks for a Python.
option(BEVSTRUCT_BUILD_PYTHON "Build the pybind11 module bevstruct._core" ${SKBUILD})
option(BEVSTRUCT_INSTALL "Install and export the header-only target" ${PROJECT_IS_TOP_LEVEL})
option(BEVSTRUCT_SANITIZE "Build our own targets with ASan + UBSan" OFF)
option(BEVSTRUCT_WERROR "Treat warnings as errors on our own targets" ON)

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(OpenCV 4 REQUIRED COMPONENTS core imgproc dnn imgcodecs)
find_package(nlohmann_json 3 REQUIRED)

# --- the header-only library --------------------------------------------------
add_library(bevstruct INTERFACE)
add_library(bevstruct::bevstruct ALIAS bevstruct)
target_compile_features(bevstruct INTERFACE cxx_std_20)
target_include_directories(bevstruct INTERFACE
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(bevstruct INTERFACE Eigen3::Eigen ${OpenCV_LIBS} nlohmann_json::nlohmann_json)

# Flags for the targets this project builds (never for consumers).
add_library(bevstruct_dev_flags INTERFACE)
target_compile_options(bevstruct_dev_flags INTERFACE -Wall -Wextra $<$<BOOL:${BEVSTRUCT_WERROR}>:-Werror>)
if(BEVSTRUCT_SANITIZE)
  # GCC 12 reports false maybe-uninitialized warnings inside libstdc++ under ASan.
  target_compile_options(bevstruct_dev_flags INTERFACE -fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer -Wno-maybe-uninitialized)
  target_link_options(bevstruct_dev_flags INTERFACE -fsanitize=address,undefined)
endif()

# ONNX Runtime's C++ API for the YOLO detector's backend, where the system has
# it (libonnxruntime-dev: Debian 13). Our own targets (tests, benchmarks,
# examples, the Python extension) then define BEVSTRUCT_WITH_ONNXRUNTIME and
# link it; a consumer of the header-only target does both itself. Without it,
# C++ runs the model on OpenCV DNN and the Python extension through the
# onnxruntime package where that is installed.
set(BEVSTRUCT_WITH_ONNXRUNTIME "AUTO" CACHE STRING "Link ONNX Runtime for the YOLO backend: AUTO (where found), ON, OFF")
set_property(CACHE BEVSTRUCT_WITH_ONNXRUNTIME PROPERTY STRINGS AUTO ON OFF)
if(NOT BEVSTRUCT_WITH_ONNXRUNTIME STREQUAL "OFF")
  find_package(onnxruntime CONFIG QUIET)
  if(onnxruntime_FOUND)
    target_link_libraries(bevstruct_dev_flags INTERFACE onnxruntime::onnxruntime)
    target_compile_definitions(bevstruct_dev_flags INTERFACE BEVSTRUCT_WITH_ONNXRUNTIME)
    message(STATUS "bevstruct: ONNX Runtime ${onnxruntime_VERSION} (C++) found: the YOLO backend can use it")
  elseif(BEVSTRUCT_WITH_ONNXRUNTIME STREQUAL "ON")
    message(FATAL_ERROR "BEVSTRUCT_WITH_ONNXRUNTIME=ON, but CMake finds no onnxruntime package "
                        "(Debian 13: apt install libonnxruntime-dev)")
  else()
    message(STATUS "bevstruct: no ONNX Runtime C++ package: YOLO runs on OpenCV DNN in C++, "
                   "through the onnxruntime Python package in the binding where installed")
  endif()
endif()

if(BEVSTRUCT_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(BEVSTRUCT_BUILD_EXAMPLES)
  add_subdirectory(examples)
endif()
if(BEVSTRUCT_BUILD_BENCHMARKS)
  add_subdirectory(benchmarks)
endif()
if(BEVSTRUCT_BUILD_PYTHON)
  add_subdirectory(python)
endif()

# --- install and export ---------------------------------------------------------
if(BEVSTRUCT_INSTALL)
  install(DIRECTORY include/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
  install(TARGETS bevstruct EXPORT bevstructTargets)
  set(BEVSTRUCT_CMAKE_DIR ${CMAKE_INSTALL_DATADIR}/bevstruct/cmake)
  install(EXPORT bevstructTargets NAMESPACE bevstruct:: DESTINATION ${BEVSTRUCT_CMAKE_DIR})
  configure_package_config_file(cmake/bevstruct-config.cmake.in
    ${CMAKE_CURRENT_BINARY_DIR}/bevstruct-config.cmake INSTALL_DESTINATION ${BEVSTRUCT_CMAKE_DIR})
  write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/bevstruct-config-version.cmake
    COMPATIBILITY SameMinorVersion ARCH_INDEPENDENT)
  install(FILES ${CMAKE_CURRENT_BINARY_DIR}/bevstruct-config.cmake
                ${CMAKE_CURRENT_BINARY_DIR}/bevstruct-config-version.cmake DESTINATION ${BEVSTRUCT_CMAKE_DIR})
endif()

# Every benchmarks/bench_*.cpp is one executable (Release builds for numbers).
# They share one precompiled header of the third-party libraries, built once.
file(GLOB BEVSTRUCT_BENCH_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/bench_*.cpp)
set(_bv_pch_owner "")
foreach(src IN LISTS BEVSTRUCT_BENCH_SOURCES)
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name} ${src})
  target_link_libraries(${name} PRIVATE bevstruct::bevstruct bevstruct_dev_flags)
  target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  if(_bv_pch_owner STREQUAL "")
    target_precompile_headers(${name} PRIVATE <Eigen/Dense> <Eigen/Geometry> <opencv2/core.hpp>
                              <opencv2/imgproc.hpp> <nlohmann/json.hpp>)
    set(_bv_pch_owner ${name})
  else()
    target_precompile_headers(${name} REUSE_FROM ${_bv_pch_owner})
  endif()
endforeach()

# The private extension bevstruct._core. setup.py builds it through this file.
find_package(pybind11 2.6 REQUIRED CONFIG)
file(GLOB BEVSTRUCT_BIND_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
pybind11_add_module(_core MODULE ${BEVSTRUCT_BIND_SOURCES})
target_link_libraries(_core PRIVATE bevstruct::bevstruct bevstruct_dev_flags)
target_include_directories(_core PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
if(DEFINED BEVSTRUCT_PYTHON_OUTPUT_DIR)
  set_target_properties(_core PROPERTIES LIBRARY_OUTPUT_DIRECTORY ${BEVSTRUCT_PYTHON_OUTPUT_DIR})
endif()

find_package(Catch2 2 REQUIRED)
include(Catch)

# One Catch2 main, compiled once.
add_library(bevstruct_catch_main OBJECT cpp/catch_main.cpp)
target_link_libraries(bevstruct_catch_main PUBLIC Catch2::Catch2 bevstruct::bevstruct bevstruct_dev_flags)

# Every tests/cpp/test_*.cpp is its own executable, discovered by ctest.
file(GLOB BEVSTRUCT_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/cpp/test_*.cpp)
foreach(src IN LISTS BEVSTRUCT_TEST_SOURCES)
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name} ${src})
  target_link_libraries(${name} PRIVATE bevstruct_catch_main Catch2::Catch2 bevstruct::bevstruct bevstruct_dev_flags)
  target_compile_definitions(${name} PRIVATE
    BEVSTRUCT_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    BEVSTRUCT_SHARED_DATA_DIR="${PROJECT_SOURCE_DIR}/../shared/data")
  catch_discover_tests(${name} TEST_PREFIX "${name}:" PROPERTIES SKIP_RETURN_CODE 4)
endforeach()

if(NOT BEVSTRUCT_SANITIZE)
  add_test(NAME consumer_find_package
    COMMAND ${CMAKE_COMMAND} -DSOURCE_DIR=${PROJECT_SOURCE_DIR} -DWORK_DIR=${CMAKE_CURRENT_BINARY_DIR}/consumer_work
            -P ${CMAKE_CURRENT_SOURCE_DIR}/consumer/run_consumer_test.cmake)
endif()

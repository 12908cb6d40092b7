# Catch2 2.13 (Debian 12: header-only, our own main) or 3.x (Debian 13: a
# compiled library with its own main).
find_package(Catch2 REQUIRED)
include(Catch)
if(Catch2_VERSION VERSION_GREATER_EQUAL 3)
  set(BEVSTRUCT_CATCH_LIBS Catch2::Catch2WithMain)
  set(BEVSTRUCT_CATCH_MAIN)
else()
  set(BEVSTRUCT_CATCH_LIBS Catch2::Catch2)
  set(BEVSTRUCT_CATCH_MAIN cpp/catch_main.cpp)
endif()

# Every tests/cpp/test_*.cpp goes into one executable, bevstruct_tests: its
# files are compiled seven at a time as unity batches (four batches for two cores) over one precompiled
# header of the third-party libraries (Eigen, OpenCV, nlohmann-json, Catch2).
# Each file used to be its own executable that parsed those headers and
# instantiated the library's templates again, twice per test run (Release and
# sanitizers). ctest still runs each TEST_CASE as its own test.
file(GLOB BEVSTRUCT_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/cpp/test_*.cpp)
add_executable(bevstruct_tests ${BEVSTRUCT_TEST_SOURCES} ${BEVSTRUCT_CATCH_MAIN})
target_link_libraries(bevstruct_tests PRIVATE ${BEVSTRUCT_CATCH_LIBS} bevstruct::bevstruct bevstruct_dev_flags)
target_include_directories(bevstruct_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/cpp)
target_precompile_headers(bevstruct_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/cpp/pch.hpp)
set_target_properties(bevstruct_tests PROPERTIES UNITY_BUILD ON UNITY_BUILD_BATCH_SIZE 7)
if(BEVSTRUCT_CATCH_MAIN)
  # Catch2 2's implementation is compiled in this file alone (CATCH_CONFIG_MAIN).
  set_source_files_properties(${BEVSTRUCT_CATCH_MAIN} PROPERTIES SKIP_PRECOMPILE_HEADERS ON SKIP_UNITY_BUILD_INCLUSION ON)
  if(BEVSTRUCT_SANITIZE)
    # The test framework is not ours to check, and instrumenting it cost the
    # sanitizer build 90 s of compile time; our code is still instrumented.
    set_source_files_properties(${BEVSTRUCT_CATCH_MAIN} PROPERTIES COMPILE_OPTIONS "-fno-sanitize=all")
  endif()
endif()
target_compile_definitions(bevstruct_tests PRIVATE
  BEVSTRUCT_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  BEVSTRUCT_SHARED_DATA_DIR="${PROJECT_SOURCE_DIR}/../shared/data")
catch_discover_tests(bevstruct_tests PROPERTIES SKIP_RETURN_CODE 4)

if(NOT BEVSTRUCT_SANITIZE)
  add_test(NAME consumer_find_package
    COMMAND ${CMAKE_COMMAND} -DSOURCE_DIR=${PROJECT_SOURCE_DIR} -DWORK_DIR=${CMAKE_CURRENT_BINARY_DIR}/consumer_work
            -P ${CMAKE_CURRENT_SOURCE_DIR}/consumer/run_consumer_test.cmake)
endif()

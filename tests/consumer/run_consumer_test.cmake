# ctest driver: install bevstruct to a temporary prefix, then configure, build
# and run tests/consumer against it with find_package(bevstruct).
set(prefix "${WORK_DIR}/prefix")
file(REMOVE_RECURSE "${WORK_DIR}")
execute_process(COMMAND ${CMAKE_COMMAND} -S "${SOURCE_DIR}" -B "${WORK_DIR}/lib" -DBEVSTRUCT_BUILD_TESTS=OFF
  -DBEVSTRUCT_BUILD_EXAMPLES=OFF -DBEVSTRUCT_BUILD_BENCHMARKS=OFF -DBEVSTRUCT_BUILD_PYTHON=OFF -DBEVSTRUCT_INSTALL=ON
  -DCMAKE_INSTALL_PREFIX=${prefix} RESULT_VARIABLE rc)
if(rc)
  message(FATAL_ERROR "configuring bevstruct failed")
endif()
execute_process(COMMAND ${CMAKE_COMMAND} --install "${WORK_DIR}/lib" RESULT_VARIABLE rc)
if(rc)
  message(FATAL_ERROR "installing bevstruct failed")
endif()
execute_process(COMMAND ${CMAKE_COMMAND} -S "${SOURCE_DIR}/tests/consumer" -B "${WORK_DIR}/consumer"
  -DCMAKE_PREFIX_PATH=${prefix} RESULT_VARIABLE rc)
if(rc)
  message(FATAL_ERROR "configuring the consumer against the installed bevstruct failed")
endif()
execute_process(COMMAND ${CMAKE_COMMAND} --build "${WORK_DIR}/consumer" RESULT_VARIABLE rc)
if(rc)
  message(FATAL_ERROR "building the consumer failed")
endif()
execute_process(COMMAND "${WORK_DIR}/consumer/consumer" RESULT_VARIABLE rc)
if(rc)
  message(FATAL_ERROR "the consumer ran but failed (rc=${rc})")
endif()

# Every examples/*.cpp is one executable.
file(GLOB BEVSTRUCT_EXAMPLE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
foreach(src IN LISTS BEVSTRUCT_EXAMPLE_SOURCES)
  get_filename_component(name ${src} NAME_WE)
  add_executable(example_${name} ${src})
  target_link_libraries(example_${name} PRIVATE bevstruct::bevstruct bevstruct_dev_flags)
endforeach()

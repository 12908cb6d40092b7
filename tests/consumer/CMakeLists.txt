# A downstream project: finds an installed bevstruct, as a user's would.
cmake_minimum_required(VERSION 3.21)
project(bevstruct_consumer LANGUAGES CXX)
find_package(bevstruct REQUIRED)
add_executable(consumer main.cpp)
target_link_libraries(consumer PRIVATE bevstruct::bevstruct)

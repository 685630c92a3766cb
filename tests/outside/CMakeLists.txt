# An app outside the qbvh16 tree: consumes the installed package as any user would.
cmake_minimum_required(VERSION 3.20)
project(qbvh16_outside LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 17)
find_package(qbvh16 1.0 REQUIRED CONFIG)
add_executable(outside main.cpp)
target_link_libraries(outside PRIVATE qbvh16::runtime_cpu)

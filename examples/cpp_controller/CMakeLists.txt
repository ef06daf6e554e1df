# cmake -S examples/cpp_controller -B build -Dr4_DIR=$PWD/cmake && cmake --build build
# (after `cargo build --release -p r4-ffi`; or point r4_DIR at PREFIX/lib/cmake/r4
# after scripts/install.sh PREFIX)
cmake_minimum_required(VERSION 3.16)
project(cpp_controller CXX)
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
find_package(r4 0.1 CONFIG REQUIRED)
add_executable(cpp_controller main.cpp)
target_link_libraries(cpp_controller PRIVATE r4::r4)

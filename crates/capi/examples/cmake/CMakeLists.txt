# The C example built by CMake against an installed libmca (crates/capi/install.sh PREFIX, then
# cmake -DCMAKE_PREFIX_PATH=PREFIX): what a C or C++ host's build does.
cmake_minimum_required(VERSION 3.16)
project(mca_closed_loop C)
find_package(mca 0.1 REQUIRED)
add_executable(closed_loop ../closed_loop.c)
target_link_libraries(closed_loop PRIVATE mca::mca m)

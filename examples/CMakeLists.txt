# The C and C++ examples of the karman C ABI.
#   cargo build --release            # in the repository root: target/release/libkarman.{so,a}
#   cmake -S examples -B target/examples-cmake && cmake --build target/examples-cmake
#   target/examples-cmake/karman_c_example fmu/resources/small.toml
cmake_minimum_required(VERSION 3.16)
project(karman_examples LANGUAGES C CXX)

get_filename_component(KARMAN_ROOT "${CMAKE_CURRENT_SOURCE_DIR}/.." ABSOLUTE)
set(KARMAN_LIB_DIR "${KARMAN_ROOT}/target/release" CACHE PATH "Directory with libkarman.so and libkarman.a")

# Shared library (libkarman.so).
add_library(karman SHARED IMPORTED)
set_target_properties(karman PROPERTIES
    IMPORTED_LOCATION "${KARMAN_LIB_DIR}/libkarman.so"
    INTERFACE_INCLUDE_DIRECTORIES "${KARMAN_ROOT}/include")

# Static library (libkarman.a) and what the Rust standard library needs from the system.
find_package(Threads REQUIRED)
add_library(karman_static STATIC IMPORTED)
set_target_properties(karman_static PROPERTIES
    IMPORTED_LOCATION "${KARMAN_LIB_DIR}/libkarman.a"
    INTERFACE_INCLUDE_DIRECTORIES "${KARMAN_ROOT}/include"
    INTERFACE_LINK_LIBRARIES "Threads::Threads;${CMAKE_DL_LIBS};m")

add_executable(karman_c_example c/main.c)
set_target_properties(karman_c_example PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON
    BUILD_RPATH "${KARMAN_LIB_DIR}")
target_link_libraries(karman_c_example PRIVATE karman m)

add_executable(karman_cpp_example cpp/main.cpp)
set_target_properties(karman_cpp_example PROPERTIES CXX_STANDARD 17 CXX_STANDARD_REQUIRED ON)
target_include_directories(karman_cpp_example PRIVATE cpp)
target_link_libraries(karman_cpp_example PRIVATE karman_static)

enable_testing()
add_test(NAME c_example COMMAND karman_c_example "${KARMAN_ROOT}/fmu/resources/small.toml")
add_test(NAME cpp_example COMMAND karman_cpp_example "${KARMAN_ROOT}/fmu/resources/small.toml")

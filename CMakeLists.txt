cmake_minimum_required(VERSION 3.18...3.31)
project(occbench_native LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()

# OCCBENCH_SANITIZE=address builds the module under AddressSanitizer (tests/completion).
set(OCCBENCH_SANITIZE "" CACHE STRING "Sanitizer to build the native module with (e.g. address)")

find_package(Python 3.11 COMPONENTS Interpreter Development.Module REQUIRED)
execute_process(
  COMMAND "${Python_EXECUTABLE}" -m nanobind --cmake_dir
  OUTPUT_STRIP_TRAILING_WHITESPACE OUTPUT_VARIABLE nanobind_ROOT)
find_package(nanobind CONFIG REQUIRED)
find_package(Threads REQUIRED)

nanobind_add_module(_native NB_STATIC completion/sampling/native/bindings.cpp)
target_link_libraries(_native PRIVATE Threads::Threads)
# Exact FPS must round like the numpy reference: no fused multiply-add, no fast-math.
target_compile_options(_native PRIVATE -O3 -ffp-contract=off -Wall -Wextra)
if(OCCBENCH_SANITIZE)
  target_compile_options(_native PRIVATE -fsanitize=${OCCBENCH_SANITIZE} -fno-omit-frame-pointer -g)
  target_link_options(_native PRIVATE -fsanitize=${OCCBENCH_SANITIZE})
endif()

install(TARGETS _native LIBRARY DESTINATION completion/sampling)

cmake_minimum_required(VERSION 3.18)
project(dmptools LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()

option(DMPTOOLS_NATIVE "Compile for the instruction set of the building machine (-march=native)" ON)

find_package(Python COMPONENTS Interpreter Development.Module REQUIRED)
find_package(pybind11 CONFIG REQUIRED)

# Eigen comes from the cmeel-eigen wheel in the build environment.
execute_process(
  COMMAND "${Python_EXECUTABLE}" -m cmeel cmake
  OUTPUT_VARIABLE CMEEL_PREFIX OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET)
list(APPEND CMAKE_PREFIX_PATH ${CMEEL_PREFIX})
find_package(Eigen3 3.4 CONFIG REQUIRED)

pybind11_add_module(_core
  cpp/bindings/module.cpp
  cpp/src/spec.cpp
  cpp/src/validate.cpp
  cpp/src/dmp.cpp
  cpp/src/aldmp.cpp
  cpp/src/fit.cpp
  cpp/src/dtw.cpp)
target_include_directories(_core PRIVATE cpp/include)
target_link_libraries(_core PRIVATE Eigen3::Eigen)
target_compile_options(_core PRIVATE -O3 -fopenmp-simd -Wall -Wextra)
if(DMPTOOLS_NATIVE)
  target_compile_options(_core PRIVATE -march=native)
endif()
find_package(Threads REQUIRED)
target_link_libraries(_core PRIVATE Threads::Threads)

install(TARGETS _core LIBRARY DESTINATION dmptools)

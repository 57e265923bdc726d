cmake_minimum_required(VERSION 3.18)
project(dmptools LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()

# Portable by default: the kernels are compiled once per x86-64 level and python/dmptools/_core.py
# imports the highest level the CPU runs, so a wheel runs on any x86-64 and is fast on each.
# DMPTOOLS_NATIVE=ON builds one module for the building machine only (-march=native).
option(DMPTOOLS_NATIVE "Compile one module for the instruction set of the building machine (-march=native)" OFF)
set(DMPTOOLS_LEVELS "x86-64-v2;x86-64-v3;x86-64-v4" CACHE STRING
    "x86-64 levels built beside the baseline in a portable build (x86-64 machines only)")

find_package(Python COMPONENTS Interpreter Development.Module REQUIRED)
find_package(pybind11 CONFIG REQUIRED)

# Eigen comes from the cmeel-eigen wheel in the build environment.
execute_process(
  COMMAND "${Python_EXECUTABLE}" -m cmeel cmake
  OUTPUT_VARIABLE CMEEL_PREFIX OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET)
list(APPEND CMAKE_PREFIX_PATH ${CMEEL_PREFIX})
find_package(Eigen3 3.4 CONFIG REQUIRED)
find_package(Threads REQUIRED)

set(DMPTOOLS_WARNINGS -Wall -Wextra)

# Level-independent code, compiled once for the baseline: the Python bindings, the spec and the
# input checks.
add_library(dmptools_bindings OBJECT cpp/bindings/module.cpp cpp/src/spec.cpp cpp/src/validate.cpp)
target_include_directories(dmptools_bindings PRIVATE cpp/include)
target_link_libraries(dmptools_bindings PRIVATE pybind11::module Eigen3::Eigen)
target_compile_options(dmptools_bindings PRIVATE -O3 ${DMPTOOLS_WARNINGS})
set_target_properties(dmptools_bindings PROPERTIES POSITION_INDEPENDENT_CODE ON CXX_VISIBILITY_PRESET hidden
                                                   VISIBILITY_INLINES_HIDDEN ON)

# One extension module: the kernels compiled with `flags`, named `module`, reporting `level`.
function(dmptools_core module level)
  add_library(${module}_kernels OBJECT cpp/src/dmp.cpp cpp/src/aldmp.cpp cpp/src/fit.cpp cpp/src/dtw.cpp
                                     cpp/src/peak.cpp)
  target_include_directories(${module}_kernels PRIVATE cpp/include)
  target_link_libraries(${module}_kernels PRIVATE Eigen3::Eigen)
  # -fno-math-errno: sqrt without an errno check vectorises (no kernel reads errno)
  target_compile_options(${module}_kernels PRIVATE -O3 -fopenmp-simd -fno-math-errno ${DMPTOOLS_WARNINGS} ${ARGN})
  set_target_properties(${module}_kernels PROPERTIES POSITION_INDEPENDENT_CODE ON CXX_VISIBILITY_PRESET hidden
                                                     VISIBILITY_INLINES_HIDDEN ON)
  pybind11_add_module(${module} MODULE NO_EXTRAS cpp/bindings/init.cpp $<TARGET_OBJECTS:dmptools_bindings>
                      $<TARGET_OBJECTS:${module}_kernels>)
  target_compile_definitions(${module} PRIVATE DMPTOOLS_MODULE=${module} DMPTOOLS_LEVEL="${level}")
  target_link_libraries(${module} PRIVATE Threads::Threads)
  install(TARGETS ${module} LIBRARY DESTINATION dmptools)
endfunction()

if(DMPTOOLS_NATIVE)
  dmptools_core(_core_native native -march=native)
else()
  dmptools_core(_core_baseline baseline)
  if(CMAKE_SYSTEM_PROCESSOR MATCHES "^(x86_64|AMD64|amd64)$")
    foreach(level IN LISTS DMPTOOLS_LEVELS)
      string(REPLACE "-" "_" suffix ${level})
      # GCC 12 warns of uninitialised values inside its own AVX-512 intrinsics headers
      dmptools_core(_core_${suffix} ${level} -march=${level} -mtune=generic
                    $<$<AND:$<CXX_COMPILER_ID:GNU>,$<STREQUAL:${level},x86-64-v4>>:-Wno-uninitialized -Wno-maybe-uninitialized>)
    endforeach()
  endif()
endif()

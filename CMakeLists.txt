cmake_minimum_required(VERSION 3.25)
project(dtfcn VERSION 0.1.0 LANGUAGES CXX)

# Release by default: the benchmarks and the reproduction study need optimised code.
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

option(DTFCN_FUZZ "Build only the libFuzzer targets (needs clang)" OFF)
option(DTFCN_SANITIZE "Build everything with ASan+UBSan" OFF)
option(DTFCN_TSAN "Build everything with ThreadSanitizer (tests/sanitizers/README.md)" OFF)
option(DTFCN_BUILD_TESTS "Build the unit tests and benchmarks" ON)
option(DTFCN_FAULT_POINTS "Compile the fault-injection points (DTFCN_CRASH_AT, ...) into the binaries; tests/run-all.sh sets it" OFF)

find_program(CCACHE_PROGRAM ccache)
if(CCACHE_PROGRAM)
  set(CMAKE_CXX_COMPILER_LAUNCHER "${CCACHE_PROGRAM}")
endif()

# Designated initialisers that leave fields at their defaults are intended.
add_compile_options(-Wall -Wextra -Wno-unused-parameter -Wno-missing-field-initializers)
if(DTFCN_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined)
endif()

find_package(absl REQUIRED)
find_package(Protobuf REQUIRED)

# ThreadSanitizer: every target links the absl::Mutex annotations of
# tests/sanitizers/tsan_absl_mutex.cc in place of the entry points below,
# since Debian's abseil is not TSan-instrumented.
if(DTFCN_TSAN)
  if(DTFCN_SANITIZE)
    message(FATAL_ERROR "DTFCN_TSAN and DTFCN_SANITIZE exclude each other")
  endif()
  add_compile_options(-fsanitize=thread -fno-omit-frame-pointer)
  add_link_options(-fsanitize=thread)
  foreach(symbol _ZN4absl7debian35Mutex4LockEv _ZN4absl7debian35Mutex6UnlockEv
                 _ZN4absl7debian35Mutex5AwaitERKNS0_9ConditionE
                 _ZN4absl7debian35Mutex16AwaitWithTimeoutERKNS0_9ConditionENS0_8DurationE
                 _ZN4absl7debian35Mutex17AwaitWithDeadlineERKNS0_9ConditionENS0_4TimeE)
    # Undefined from the start, so the wrapper's archive member is taken at
    # its first mention even when only a shared library after it calls absl.
    add_link_options(-Wl,--wrap=${symbol} -Wl,--undefined=__wrap_${symbol})
  endforeach()
  add_library(dtfcn_tsan_absl_mutex STATIC tests/sanitizers/tsan_absl_mutex.cc)
  target_link_libraries(dtfcn_tsan_absl_mutex PUBLIC absl::synchronization absl::time)
  link_libraries(dtfcn_tsan_absl_mutex)
endif()
find_package(Threads REQUIRED)

include(CTest)
enable_testing()

find_package(gRPC CONFIG REQUIRED)

# One precompiled <torch/torch.h> for every target whose sources include it:
# GCC parses LibTorch's headers once per build (about 100 s under ASan on two
# cores) instead of once per target. dtfcn_nets, built first, owns it; the
# others reuse it, which needs the same compile flags (-Winvalid-pch says when
# a target cannot). A target whose sources do not include LibTorch takes none.
add_compile_options(-Winvalid-pch)
function(dtfcn_torch_pch target)
  if(target STREQUAL "dtfcn_nets")
    target_precompile_headers(${target} PRIVATE <torch/torch.h>)
  else()
    target_precompile_headers(${target} REUSE_FROM dtfcn_nets)
    # The header was compiled at the build type's optimisation level; a test's -O1 would not match it.
    get_target_property(options ${target} COMPILE_OPTIONS)
    if(options AND DTFCN_TEST_COMPILE_OPTIONS)
      list(REMOVE_ITEM options ${DTFCN_TEST_COMPILE_OPTIONS})
      set_target_properties(${target} PROPERTIES COMPILE_OPTIONS "${options}")
    endif()
  endif()
endfunction()

# The fuzz build is clang-only and needs nothing heavier than the parsers,
# the request checks and the encoding before the forward pass (no gRPC, no LibTorch);
# everything in it is instrumented for coverage and ASan + UBSan.
if(DTFCN_FUZZ)
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined)
  add_subdirectory(proto)
  add_subdirectory(model/util)
  add_subdirectory(model/io)
  add_subdirectory(model/encode)
  add_subdirectory(server/segmenter)
  add_subdirectory(tests/fuzz)
  return()
endif()

add_subdirectory(proto)
add_subdirectory(model)
add_subdirectory(server)
add_subdirectory(client)
if(DTFCN_BUILD_TESTS)
  find_package(GTest REQUIRED)
  find_package(benchmark REQUIRED)
  add_subdirectory(tests)
endif()

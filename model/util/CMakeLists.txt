# Small helpers shared by every model/ library: status macros, clocks, file I/O, hashing, log lines, edit distance.
add_library(dtfcn_util clock.cc crash_point.cc edit_distance.cc file_util.cc log_line.cc sha256.cc)
target_include_directories(dtfcn_util PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(dtfcn_util PUBLIC absl::status absl::statusor absl::strings absl::time)
# Fault points only in test builds (crash_point.h); one file depends on the option.
set_source_files_properties(crash_point.cc PROPERTIES COMPILE_DEFINITIONS DTFCN_FAULT_POINTS=$<BOOL:${DTFCN_FAULT_POINTS}>)

# The version string alone, so that a new `git describe` recompiles one file.
set(DTFCN_VERSION ${PROJECT_VERSION})
find_package(Git QUIET)
if(GIT_FOUND AND EXISTS ${PROJECT_SOURCE_DIR}/.git)
  execute_process(COMMAND ${GIT_EXECUTABLE} describe --always --dirty WORKING_DIRECTORY ${PROJECT_SOURCE_DIR}
                  OUTPUT_VARIABLE describe OUTPUT_STRIP_TRAILING_WHITESPACE RESULT_VARIABLE rc ERROR_QUIET)
  if(rc EQUAL 0 AND describe)
    set(DTFCN_VERSION "${PROJECT_VERSION}+g${describe}")
  endif()
endif()
add_library(dtfcn_version version.cc)
target_include_directories(dtfcn_version PUBLIC ${PROJECT_SOURCE_DIR})
target_compile_definitions(dtfcn_version PRIVATE DTFCN_VERSION="${DTFCN_VERSION}")

# SQLite helpers (the trainer's job store, `dtfcn ingest --out FILE.sqlite`).
find_package(SQLite3 REQUIRED)
add_library(dtfcn_sqlite sqlite.cc)
target_include_directories(dtfcn_sqlite PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(dtfcn_sqlite PUBLIC SQLite::SQLite3 absl::status absl::strings)

# gtgen::common — helpers every library may use: the Status early-return
# macros. Header-only; depends on absl only (no gRPC, no SQLite, no core).
add_library(gtgen_common INTERFACE)
add_library(gtgen::common ALIAS gtgen_common)
target_compile_features(gtgen_common INTERFACE cxx_std_17)
target_include_directories(gtgen_common INTERFACE ${PROJECT_SOURCE_DIR})
target_link_libraries(gtgen_common INTERFACE absl::status absl::statusor)

gtgen_add_test(NAME common_status_macros_test SOURCES status_macros_test.cc LABELS unit
               DEPS gtgen::common)

# gtgen::cli — the command-line conventions of the three programs (cli.h):
# CLI11, exit codes, --help layout, --version. The version text is written at
# build time by cmake/version.cmake (CMake's project version, git revision).
set(GTGEN_VERSION_CC ${CMAKE_CURRENT_BINARY_DIR}/version.cc)
add_custom_target(gtgen_version_file
  COMMAND ${CMAKE_COMMAND} -DSOURCE_DIR=${PROJECT_SOURCE_DIR} -DVERSION=${PROJECT_VERSION}
          -DOUT=${GTGEN_VERSION_CC} -P ${PROJECT_SOURCE_DIR}/cmake/version.cmake
  BYPRODUCTS ${GTGEN_VERSION_CC}
  COMMENT "gtgen version text"
  VERBATIM)
add_library(gtgen_cli cli.cc ${GTGEN_VERSION_CC})
add_library(gtgen::cli ALIAS gtgen_cli)
add_dependencies(gtgen_cli gtgen_version_file)
target_compile_features(gtgen_cli PUBLIC cxx_std_17)
target_include_directories(gtgen_cli PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(gtgen_cli PUBLIC CLI11::CLI11 absl::status)

# gtgen::log — the log of the coordinator and the workers (log.h): spdlog,
# timestamps and levels on stderr.
add_library(gtgen_log log.cc)
add_library(gtgen::log ALIAS gtgen_log)
target_compile_features(gtgen_log PUBLIC cxx_std_17)
target_include_directories(gtgen_log PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(gtgen_log PUBLIC spdlog::spdlog absl::status)

gtgen_add_test(NAME common_cli_test SOURCES cli_test.cc LABELS unit DEPS gtgen::cli)

# gtgen::core — the numerical core: no gRPC, no SQLite (STYLE.md §1).
file(GLOB GTGEN_CORE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cc)
list(FILTER GTGEN_CORE_SOURCES EXCLUDE REGEX "_test\\.cc$")

# Built-in aircraft data (data/f4, data/seed-interceptor) compiled into the
# library so that no data folder is needed at run time.
set(GTGEN_BUILTIN_DATA_CC ${CMAKE_CURRENT_BINARY_DIR}/builtin_data.cc)
file(GLOB GTGEN_BUILTIN_DATA_FILES CONFIGURE_DEPENDS
     ${PROJECT_SOURCE_DIR}/data/*/aircraft.json ${PROJECT_SOURCE_DIR}/data/*/*.csv)
add_custom_command(
  OUTPUT ${GTGEN_BUILTIN_DATA_CC}
  COMMAND ${CMAKE_COMMAND} -DDATA_DIR=${PROJECT_SOURCE_DIR}/data -DOUT=${GTGEN_BUILTIN_DATA_CC}
          -P ${PROJECT_SOURCE_DIR}/cmake/embed_data.cmake
  DEPENDS ${GTGEN_BUILTIN_DATA_FILES} ${PROJECT_SOURCE_DIR}/cmake/embed_data.cmake
  COMMENT "Embedding built-in aircraft data")

add_library(gtgen_core ${GTGEN_CORE_SOURCES} ${GTGEN_BUILTIN_DATA_CC})
add_library(gtgen::core ALIAS gtgen_core)
target_compile_features(gtgen_core PUBLIC cxx_std_17)
# GCC's default inlining budget leaves Eigen's fixed-size kernels of the
# nested AutoDiff types (6-vectors of 6-vectors) as out-of-line calls; a larger
# budget inlines them: nominal 9.3 -> 6.1 s, neighbor solve 48 -> 31 ms,
# results bit-identical (docs/benchmarks.md).
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
  target_compile_options(gtgen_core PRIVATE --param=max-inline-insns-single=2000
                         --param=max-inline-insns-auto=400 --param=inline-unit-growth=400
                         --param=large-function-growth=800)
endif()
target_include_directories(gtgen_core PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(gtgen_core
  PUBLIC Eigen3::Eigen absl::status absl::statusor absl::strings nlohmann_json::nlohmann_json Threads::Threads
  PRIVATE SUNDIALS::cvodes_shared SUNDIALS::nvecserial_shared SUNDIALS::sunmatrixdense_shared
          SUNDIALS::sunlinsoldense_shared)

file(GLOB GTGEN_CORE_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cc)
foreach(test_source ${GTGEN_CORE_TESTS})
  get_filename_component(test_name ${test_source} NAME_WE)
  # Suites sharing one nominal solve run in one process.
  if(test_name MATCHES "^(table_stages|simulate|mass_nominal|exact_gains|grid_refinement|turning_family|heading_lattice)_test$")
    gtgen_add_test(NAME core_${test_name} SOURCES ${test_source} LABELS unit DEPS gtgen::core gtgen::testing
                   ONE_PROCESS)
  else()
    gtgen_add_test(NAME core_${test_name} SOURCES ${test_source} LABELS unit DEPS gtgen::core gtgen::testing)
  endif()
endforeach()

# gtgen::common — helpers every library may use: the Status early-return
# macros. Header-only; depends on absl only (no gRPC, no SQLite, no core).
add_library(gtgen_common INTERFACE)
add_library(gtgen::common ALIAS gtgen_common)
target_compile_features(gtgen_common INTERFACE cxx_std_17)
target_include_directories(gtgen_common INTERFACE ${PROJECT_SOURCE_DIR})
target_link_libraries(gtgen_common INTERFACE absl::status absl::statusor)

gtgen_add_test(NAME common_status_macros_test SOURCES status_macros_test.cc LABELS unit
               DEPS gtgen::common)

add_library(gtgen_testing INTERFACE)
add_library(gtgen::testing ALIAS gtgen_testing)
target_include_directories(gtgen_testing INTERFACE ${PROJECT_SOURCE_DIR})
target_compile_definitions(gtgen_testing INTERFACE GTGEN_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

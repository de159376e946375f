set(GTGEN_CLIENT_SOURCES commands.cc local_commands.cc flags.cc problem_flags.cc table_file.cc)
list(APPEND GTGEN_CLIENT_SOURCES accuracy_command.cc climb_command.cc table_check_command.cc)
# Issue 20: the warning of a large closed-loop range deficit (simulate, report).
list(APPEND GTGEN_CLIENT_SOURCES closed_loop_warning.cc)
# Issue 17: the HTML report, its SVG plots, the export formats (C99, CSV metadata).
list(APPEND GTGEN_CLIENT_SOURCES report.cc svg_plot.cc c_export.cc table_export.cc)
if(GTGEN_BUILD_SERVICE)
  list(APPEND GTGEN_CLIENT_SOURCES service_commands.cc)
else()
  list(APPEND GTGEN_CLIENT_SOURCES service_commands_stub.cc)
endif()
add_library(gtgen_client ${GTGEN_CLIENT_SOURCES})
add_library(gtgen::client ALIAS gtgen_client)
target_compile_features(gtgen_client PUBLIC cxx_std_17)
target_include_directories(gtgen_client PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(gtgen_client PUBLIC gtgen::core gtgen::cli PRIVATE gtgen::common)
if(GTGEN_BUILD_SERVICE)
  target_link_libraries(gtgen_client PUBLIC gtgen::proto)
endif()

add_executable(gtgen client_main.cc)
target_link_libraries(gtgen PRIVATE gtgen::client)

gtgen_add_test(NAME client_problem_flags_test SOURCES problem_flags_test.cc LABELS unit
               DEPS gtgen::client)

# Issue 17: the C99 export against `gtgen query` (500 energies, 1e-12) and
# its law flown closed loop against `gtgen simulate` (1e-6); the other
# export formats and `gtgen query --clamp`.
add_executable(c_closed_loop c_closed_loop_main.cc)
target_link_libraries(c_closed_loop PRIVATE gtgen::client ${CMAKE_DL_LIBS})
add_test(NAME cli_c_export
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/c_export_test.sh $<TARGET_FILE:gtgen>
                 $<TARGET_FILE:c_closed_loop> ${PROJECT_SOURCE_DIR})
set_tests_properties(cli_c_export PROPERTIES LABELS unit TIMEOUT 300)
add_test(NAME cli_export_formats
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/formats_test.sh $<TARGET_FILE:gtgen>
                 ${PROJECT_SOURCE_DIR})
set_tests_properties(cli_export_formats PROPERTIES LABELS unit TIMEOUT 120)
add_test(NAME cli_c_export_3d
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/c_export_3d_test.sh $<TARGET_FILE:gtgen>
                 ${PROJECT_SOURCE_DIR})
set_tests_properties(cli_c_export_3d PROPERTIES LABELS unit TIMEOUT 300)

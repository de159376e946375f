# Issue 17: `gtgen report` rendered in headless Chromium; the page and its
# screenshot are kept in the build folder (report-artifacts/) for CI.
add_test(NAME cli_report
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/report_test.sh $<TARGET_FILE:gtgen>
                 ${PROJECT_SOURCE_DIR} ${CMAKE_BINARY_DIR}/report-artifacts)
set_tests_properties(cli_report PROPERTIES LABELS unit TIMEOUT 300)

add_library(gtgen_testing INTERFACE)
add_library(gtgen::testing ALIAS gtgen_testing)
target_include_directories(gtgen_testing INTERFACE ${PROJECT_SOURCE_DIR})
target_compile_definitions(gtgen_testing INTERFACE GTGEN_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
if(GTGEN_BUILD_SERVICE)
  add_subdirectory(integration)
  add_subdirectory(cluster)
  add_subdirectory(faults)
  add_subdirectory(capacity)
  add_subdirectory(slurm)
  # gtgen-worker's flag validation (exit status 2, the flag named).
  add_test(NAME cli_worker_flags
           COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli/worker_flags_test.sh
                   $<TARGET_FILE:gtgen-worker>)
  set_tests_properties(cli_worker_flags PROPERTIES LABELS unit TIMEOUT 120)
  # The command-line conventions of the three programs (issue 20): --help,
  # --version, unknown and stray arguments, exit codes, an unreachable coordinator.
  add_test(NAME cli_conventions
           COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli/conventions_test.sh $<TARGET_FILE:gtgen>
                   $<TARGET_FILE:gtgen-coordinator> $<TARGET_FILE:gtgen-worker>
                   ${PROJECT_SOURCE_DIR})
  set_tests_properties(cli_conventions PROPERTIES LABELS unit TIMEOUT 300)
  # `cmake --install` into a temporary prefix; the installed programs run
  # (gtgen local --grid 6, --version of the three) and docs/cli.md is there.
  add_test(NAME cli_install
           COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli/install_test.sh ${CMAKE_BINARY_DIR})
  set_tests_properties(cli_install PROPERTIES LABELS unit TIMEOUT 600)
  # The man pages made from the programs' --help (cmake/man_page.sh): installed
  # into share/man/man1, rendered by man -l, every command and flag named.
  add_test(NAME cli_man_pages
           COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli/man_page_test.sh ${CMAKE_BINARY_DIR})
  set_tests_properties(cli_man_pages PROPERTIES LABELS unit TIMEOUT 120)
  # Issue 20: a coarse table's large closed-loop range deficit is warned
  # about by gtgen simulate and gtgen report.
  add_test(NAME cli_closed_loop_warning
           COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli/closed_loop_warning_test.sh
                   $<TARGET_FILE:gtgen>)
  set_tests_properties(cli_closed_loop_warning PROPERTIES LABELS unit TIMEOUT 300)
  # Issue 17: gtgen report in headless Chromium, the export formats (C99).
  add_subdirectory(report)
  add_subdirectory(export)
endif()

# Command-line checks of `gtgen local` input validation.
add_test(NAME cli_local_bad_input
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli/local_bad_input_test.sh $<TARGET_FILE:gtgen>
                 ${PROJECT_SOURCE_DIR})
set_tests_properties(cli_local_bad_input PROPERTIES LABELS unit TIMEOUT 300)

# `gtgen accuracy` on a tiny grid and sweep (fields, digits, central-vs-exact trend).
add_test(NAME cli_accuracy
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli/accuracy_test.sh $<TARGET_FILE:gtgen>)
set_tests_properties(cli_accuracy PROPERTIES LABELS unit TIMEOUT 180)

# `gtgen climb --min-time` (Bryson's F-4): JSON fields, the 1 % aim, bad flags.
add_test(NAME cli_climb
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli/climb_test.sh $<TARGET_FILE:gtgen>)
set_tests_properties(cli_climb PROPERTIES LABELS unit TIMEOUT 180)

# `gtgen local --variable-mass` (weight as a state) against constant weight.
add_test(NAME cli_variable_mass
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli/variable_mass_test.sh $<TARGET_FILE:gtgen>)
set_tests_properties(cli_variable_mass PROPERTIES LABELS unit TIMEOUT 300)

# `gtgen bench --json` on a tiny grid: the figures are printed and consistent.
add_test(NAME cli_bench
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli/bench_test.sh $<TARGET_FILE:gtgen>)
set_tests_properties(cli_bench PROPERTIES LABELS unit TIMEOUT 300)

# Golden files: every table and climb compared with the documents of 7c418a3.
gtgen_add_test(NAME golden_tables_test SOURCES golden/golden_tables_test.cc LABELS unit
               DEPS gtgen::core gtgen::testing TIMEOUT 600)

if(GTGEN_BUILD_SERVICE)
  # Documents of earlier versions (tests/data/legacy): a schema-2 database and a table file.
  gtgen_add_test(NAME legacy_documents_test SOURCES legacy/legacy_documents_test.cc LABELS unit
                 DEPS gtgen::server gtgen::testing)
endif()

# The default (error-controlled) F-4 table: tolerance met, ordered knots, check-table between knots.
add_test(NAME cli_default_grid
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli/default_grid_test.sh $<TARGET_FILE:gtgen>)
set_tests_properties(cli_default_grid PROPERTIES LABELS unit TIMEOUT 600)

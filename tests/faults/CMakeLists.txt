# Fault and security tests of the service (issues 4 and 19): authentication,
# TLS, bad input, one coordinator per database and port, worker identity,
# bounded memory. One process per test case, coordinator and workers in-process
# over loopback gRPC, SQLite in a temp dir. tls_test.cc needs `openssl`.
find_package(SQLite3 REQUIRED)
gtgen_add_test(NAME faults_test
               SOURCES auth_test.cc tls_test.cc bad_input_test.cc single_coordinator_test.cc
                       identity_test.cc memory_test.cc hardening_test.cc
               LABELS faults TIMEOUT 300
               DEPS gtgen::server gtgen::worker gtgen::client gtgen::testing SQLite::SQLite3)

# Worker death and coordinator death with real processes (issue 4): a real
# gtgen-coordinator and gtgen-worker processes on a free loopback port, a
# small F-4 job, SIGKILL mid-job; see crash_test.cc.
gtgen_add_test(NAME faults_crash_test
               SOURCES crash_test.cc
               LABELS faults TIMEOUT 300
               DEPS gtgen::core gtgen::proto gtgen::worker gtgen::testing SQLite::SQLite3)
target_compile_definitions(faults_crash_test PRIVATE GTGEN_BINARY_DIR="${CMAKE_BINARY_DIR}")
add_dependencies(faults_crash_test gtgen-coordinator gtgen-worker gtgen)

# The load driver of deploy/load-test.sh (issue 4): not a test, built with the
# tests so the script finds it at $BUILD/tests/faults/gtgen-load-driver.
add_executable(gtgen-load-driver load_driver.cc)
target_link_libraries(gtgen-load-driver PRIVATE gtgen::proto)

# Stopping workers and a draining coordinator (issue 18): leases given back.
gtgen_add_test(NAME faults_shutdown_test
               SOURCES shutdown_test.cc
               LABELS faults TIMEOUT 120
               DEPS gtgen::server gtgen::worker gtgen::testing SQLite::SQLite3)

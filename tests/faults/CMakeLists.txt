# Fault and security tests of the service (issue 4): authentication, TLS and
# bad input. One process per test case, coordinator and workers in-process
# over loopback gRPC, SQLite in a temp dir. tls_test.cc needs `openssl`.
find_package(SQLite3 REQUIRED)
gtgen_add_test(NAME faults_test
               SOURCES auth_test.cc tls_test.cc bad_input_test.cc
               LABELS faults TIMEOUT 300
               DEPS gtgen::server gtgen::worker gtgen::client gtgen::testing SQLite::SQLite3)

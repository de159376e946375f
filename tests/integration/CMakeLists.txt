# Coordinator + workers in one process over loopback gRPC, SQLite in a temp
# dir, the numerics replaced by tests/testing/fake_job_numerics.h.
gtgen_add_test(NAME service_integration_test SOURCES service_integration_test.cc
               LABELS integration TIMEOUT 300
               DEPS gtgen::server gtgen::worker gtgen::client gtgen::testing)

# The local two-worker cluster, as users run it: deploy/local-cluster.sh starts
# a real coordinator and two real worker processes on a free loopback port.
find_package(SQLite3 REQUIRED)  # the 3-D job's gain_points rows, read from its database
gtgen_add_test(NAME cluster_test SOURCES cluster_test.cc LABELS cluster TIMEOUT 1800
               DEPS gtgen::core gtgen::proto gtgen::testing SQLite::SQLite3)
target_compile_definitions(cluster_test PRIVATE GTGEN_BINARY_DIR="${CMAKE_BINARY_DIR}")
add_dependencies(cluster_test gtgen-coordinator gtgen-worker gtgen)

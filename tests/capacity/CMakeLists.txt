# The load driver of deploy/coordinator-capacity.sh (issue 18): not a test,
# built with the tests so the script finds it at
# $BUILD/tests/capacity/gtgen-capacity-driver.
add_executable(gtgen-capacity-driver capacity_driver.cc)
target_link_libraries(gtgen-capacity-driver PRIVATE gtgen::worker gtgen::proto gtgen::log
                      nlohmann_json::nlohmann_json Threads::Threads)

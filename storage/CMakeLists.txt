# gtgen::storage — SQLite schema, migrations and the job/task store.
find_package(SQLite3 REQUIRED)

add_library(gtgen_storage db_lock.cc sqlite.cc store.cc)
add_library(gtgen::storage ALIAS gtgen_storage)
target_compile_features(gtgen_storage PUBLIC cxx_std_17)
target_include_directories(gtgen_storage PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(gtgen_storage
  PUBLIC absl::status absl::statusor absl::core_headers
  PRIVATE gtgen::common SQLite::SQLite3 absl::strings nlohmann_json::nlohmann_json Threads::Threads)

gtgen_add_test(NAME storage_store_test SOURCES store_test.cc LABELS unit
               DEPS gtgen::storage gtgen::testing nlohmann_json::nlohmann_json SQLite::SQLite3)
gtgen_add_test(NAME storage_sqlite_test SOURCES sqlite_test.cc LABELS unit
               DEPS gtgen::storage)
gtgen_add_test(NAME storage_store_release_test SOURCES store_release_test.cc LABELS unit
               DEPS gtgen::storage)

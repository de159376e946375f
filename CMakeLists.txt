cmake_minimum_required(VERSION 3.18)
project(gtgen VERSION 0.1.0 LANGUAGES CXX C)

option(GTGEN_WERROR "Treat warnings as errors" OFF)
option(GTGEN_BUILD_SERVICE "Build proto/, storage/, server/, worker/ (needs gRPC)" ON)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

add_compile_options(-Wall -Wextra)
if(GTGEN_WERROR)
  add_compile_options(-Werror)
endif()

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(SUNDIALS REQUIRED)
find_package(absl REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(Threads REQUIRED)
find_package(GTest REQUIRED)
find_package(CLI11 2 REQUIRED CONFIG)  # libcli11-dev
find_package(spdlog REQUIRED)          # libspdlog-dev

enable_testing()
include(GoogleTest)
include(cmake/gtgen_test.cmake)

add_subdirectory(common)
add_subdirectory(core)
if(GTGEN_BUILD_SERVICE)
  add_subdirectory(proto)
  add_subdirectory(storage)
  add_subdirectory(server)
  add_subdirectory(worker)
endif()
add_subdirectory(client)
add_subdirectory(tests)

# `cmake --install BUILD [--prefix DIR]`: the three programs and the
# documentation (tests/cli/install_test.sh).
include(GNUInstallDirs)
if(GTGEN_BUILD_SERVICE)
  install(TARGETS gtgen gtgen-coordinator gtgen-worker RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
else()
  install(TARGETS gtgen RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
endif()
install(FILES README.md LICENSE docs/cli.md DESTINATION ${CMAKE_INSTALL_DOCDIR})

# Man pages gtgen(1) (every command), gtgen-coordinator(1), gtgen-worker(1),
# made at build time from the programs' own --help by cmake/man_page.sh, so
# they cannot drift from the programs; installed into share/man/man1
# (tests/cli/man_page_test.sh renders them).
set(GTGEN_MAN_PROGRAMS gtgen)
if(GTGEN_BUILD_SERVICE)
  list(APPEND GTGEN_MAN_PROGRAMS gtgen-coordinator gtgen-worker)
endif()
set(GTGEN_MAN_PAGES "")
foreach(program ${GTGEN_MAN_PROGRAMS})
  set(page ${CMAKE_BINARY_DIR}/man/${program}.1)
  add_custom_command(OUTPUT ${page}
    COMMAND ${CMAKE_COMMAND} -E make_directory ${CMAKE_BINARY_DIR}/man
    COMMAND bash ${PROJECT_SOURCE_DIR}/cmake/man_page.sh $<TARGET_FILE:${program}> ${program}
            ${page}
    DEPENDS ${program} ${PROJECT_SOURCE_DIR}/cmake/man_page.sh
    COMMENT "man page ${program}(1) from ${program} --help"
    VERBATIM)
  list(APPEND GTGEN_MAN_PAGES ${page})
endforeach()
add_custom_target(gtgen_man_pages ALL DEPENDS ${GTGEN_MAN_PAGES})
install(FILES ${GTGEN_MAN_PAGES} DESTINATION ${CMAKE_INSTALL_MANDIR}/man1)

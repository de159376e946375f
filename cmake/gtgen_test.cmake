# gtgen_add_test(NAME foo_test SOURCES foo_test.cc LABELS unit DEPS gtgen::core [ONE_PROCESS])
# Each GoogleTest case becomes a ctest test, prefixed by NAME. ONE_PROCESS
# registers the whole executable as one ctest test instead, for suites whose
# tests share an expensive fixture (a nominal solve) that must be computed once.
function(gtgen_add_test)
  cmake_parse_arguments(T "ONE_PROCESS" "NAME;TIMEOUT" "SOURCES;LABELS;DEPS" ${ARGN})
  if(NOT T_TIMEOUT)
    set(T_TIMEOUT 600)
  endif()
  add_executable(${T_NAME} ${T_SOURCES})
  target_link_libraries(${T_NAME} PRIVATE ${T_DEPS} GTest::gtest GTest::gtest_main GTest::gmock)
  if(T_ONE_PROCESS)
    add_test(NAME ${T_NAME} COMMAND ${T_NAME})
    set_tests_properties(${T_NAME} PROPERTIES LABELS "${T_LABELS}" TIMEOUT ${T_TIMEOUT})
  else()
    gtest_discover_tests(${T_NAME}
      TEST_PREFIX "${T_NAME}."
      PROPERTIES LABELS "${T_LABELS}" TIMEOUT ${T_TIMEOUT}
      DISCOVERY_TIMEOUT 60)
  endif()
endfunction()

// Test helper: runs a shell command and captures its standard output.
#ifndef GTGEN_TESTS_TESTING_SHELL_H_
#define GTGEN_TESTS_TESTING_SHELL_H_

#include <sys/wait.h>

#include <cstdio>
#include <string>

namespace gtgen::testing {

struct ShellRun {
  int exit_code = -1;  // -1 if the command could not run or was killed
  std::string out;
};

inline ShellRun Shell(const std::string& command) {
  ShellRun r;
  FILE* pipe = popen(command.c_str(), "r");
  if (!pipe) return r;
  char buf[4096];
  size_t n;
  while ((n = fread(buf, 1, sizeof(buf), pipe)) > 0) r.out.append(buf, n);
  const int status = pclose(pipe);
  r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return r;
}

}  // namespace gtgen::testing

#endif  // GTGEN_TESTS_TESTING_SHELL_H_

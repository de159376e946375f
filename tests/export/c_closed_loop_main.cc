// Flies the exported C law (gtgen export --format c) closed loop: loads
// gtgen_guided_cl from a shared library built from gtgen_table.c, and runs
// core::SimulateClosedLoop (the model of `gtgen simulate`) with it in place
// of the table's law. Prints one JSON line: the guided and optimal ranges
// [ft] and how often the C law was called.
// Usage: c_closed_loop TABLE.json LIBRARY.so ALTITUDE_OFFSET_FT
#include <dlfcn.h>

#include <cstdio>
#include <cstdlib>
#include <iostream>

#include <nlohmann/json.hpp>

#include "client/table_file.h"
#include "core/simulate.h"

int main(int argc, char** argv) {
  if (argc != 4) {
    std::cerr << "usage: c_closed_loop TABLE.json LIBRARY.so ALTITUDE_OFFSET_FT\n";
    return 2;
  }
  auto file = gtgen::client::ReadTableFile(argv[1]);
  if (!file.ok()) {
    std::cerr << "c_closed_loop: " << file.status() << "\n";
    return 1;
  }
  void* library = dlopen(argv[2], RTLD_NOW | RTLD_LOCAL);
  if (library == nullptr) {
    std::cerr << "c_closed_loop: " << dlerror() << "\n";
    return 1;
  }
  using Law = double (*)(double, double, double);
  const Law law = reinterpret_cast<Law>(dlsym(library, "gtgen_guided_cl"));
  if (law == nullptr) {
    std::cerr << "c_closed_loop: no gtgen_guided_cl in " << argv[2] << "\n";
    return 1;
  }
  long calls = 0;
  gtgen::core::SimulationOptions options;
  options.altitude_offset_ft = std::strtod(argv[3], nullptr);
  options.guidance_cl = [&](double e, double h, double gamma) {
    ++calls;
    return law(e, h, gamma);
  };
  auto r = gtgen::core::SimulateClosedLoop(file->aircraft, file->table, options);
  if (!r.ok()) {
    std::cerr << "c_closed_loop: " << r.status() << "\n";
    return 1;
  }
  std::cout << nlohmann::json{{"guided_range_ft", r->guided_range_ft},
                              {"optimal_range_ft", r->optimal_range_ft},
                              {"c_law_calls", calls}}
                   .dump()
            << "\n";
  return 0;
}

#include "core/aircraft.h"

#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "absl/strings/numbers.h"
#include "absl/strings/str_replace.h"
#include "absl/strings/str_split.h"
#include "core/autodiff.h"
#include "core/units.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "nlohmann/json.hpp"

namespace gtgen::core {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;
using ::testing::ElementsAre;
using ::testing::HasSubstr;
using ::testing::StartsWith;

// Splines reproduce their knots: rounding only (values up to ~6e4 lbf).
constexpr double kKnotTolerance = 1e-12;  // relative
// Fairing factors against the formula written out here.
constexpr double kFairingTolerance = 1e-12;  // relative
// AD derivative of the faired thrust against a central difference.
constexpr double kFdStepMach = 1e-6;
constexpr double kFdTolerance = 1e-6;  // relative

const std::string kDataDir = std::string(GTGEN_SOURCE_DIR) + "/data";

std::string ReadText(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  EXPECT_TRUE(in.good()) << path;
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

void WriteText(const fs::path& path, const std::string& text) {
  std::ofstream out(path, std::ios::binary);
  out << text;
  ASSERT_TRUE(out.good()) << path;
}

double Number(std::string_view text) {
  double v = 0.0;
  EXPECT_TRUE(absl::SimpleAtod(absl::string_view(text.data(), text.size()), &v)) << text;
  return v;
}

// The numeric rows of a CSV file in data/ (header dropped).
std::vector<std::vector<double>> ReadNumericCsv(const std::string& relative_path,
                                                std::vector<std::string>* header = nullptr) {
  std::istringstream in(ReadText(kDataDir + "/" + relative_path));
  std::string line;
  std::getline(in, line);
  if (header != nullptr) *header = absl::StrSplit(line, ',');
  std::vector<std::vector<double>> rows;
  while (std::getline(in, line)) {
    if (line.empty()) continue;
    std::vector<double> row;
    for (absl::string_view cell : absl::StrSplit(line, ',')) {
      row.push_back(Number(std::string_view(cell.data(), cell.size())));
    }
    rows.push_back(row);
  }
  return rows;
}

// Checks a 1-D spline against its CSV at every table point.
void ExpectTableReproduced(const CubicSpline& spline, const std::string& relative_path) {
  const auto rows = ReadNumericCsv(relative_path);
  ASSERT_EQ(spline.x().size(), rows.size()) << relative_path;
  for (const auto& row : rows) {
    EXPECT_NEAR(spline(row[0]), row[1], kKnotTolerance * (1.0 + std::abs(row[1])))
        << relative_path << " at M" << row[0];
  }
}

// Checks the thrust lattice against the CSV at every table point.
void ExpectThrustReproduced(const Aircraft& aircraft, const std::string& relative_path) {
  std::vector<std::string> header;
  const auto rows = ReadNumericCsv(relative_path, &header);
  ASSERT_EQ(aircraft.thrust_lattice().y().size(), rows.size());
  ASSERT_EQ(aircraft.thrust_lattice().x().size() + 1, header.size());
  for (const auto& row : rows) {
    for (size_t c = 1; c < header.size(); ++c) {
      const double mach = Number(std::string_view(header[c]).substr(1));
      EXPECT_NEAR(aircraft.RawThrust(mach, row[0]), row[c], kKnotTolerance * row[c])
          << relative_path << " at " << header[c] << ", " << row[0] << " ft";
    }
  }
}

double MachFairing(double gain, double mach_max, double mach) {
  return 0.5 + std::atan(gain * (mach_max - mach)) / kPi;
}

// A fresh temporary folder, removed by the destructor.
class TempDir {
 public:
  explicit TempDir(const std::string& tag) {
    path_ = fs::temp_directory_path() /
            ("gtgen_aircraft_test_" + std::to_string(::getpid()) + "_" + tag);
    fs::remove_all(path_);
    fs::create_directories(path_);
  }
  ~TempDir() {
    std::error_code ignored;
    fs::remove_all(path_, ignored);
  }
  const fs::path& path() const { return path_; }

 private:
  fs::path path_;
};

// Copies the aircraft.json of data/<folder> and the CSV files it names into `to`.
void CopyAircraft(const std::string& folder, const fs::path& to) {
  const fs::path from = fs::path(kDataDir) / folder;
  fs::copy_file(from / "aircraft.json", to / "aircraft.json");
  const json j = json::parse(ReadText(from / "aircraft.json"));
  for (const auto& [key, file] : j.at("tables").items()) {
    fs::copy_file(from / file.get<std::string>(), to / file.get<std::string>());
  }
}

AircraftDocument F4Document() {
  absl::StatusOr<AircraftDocument> d = Aircraft::BuiltinDocument("f4");
  EXPECT_TRUE(d.ok()) << d.status();
  return *d;
}

// The F-4 document with one CSV replaced.
AircraftDocument WithFile(const std::string& file, const std::string& text) {
  AircraftDocument d = F4Document();
  EXPECT_EQ(d.files.count(file), 1u) << file;
  d.files[file] = text;
  return d;
}

// The F-4 document with its JSON edited by `edit`.
template <typename Edit>
AircraftDocument WithJson(Edit edit) {
  AircraftDocument d = F4Document();
  json j = json::parse(d.json);
  edit(j);
  d.json = j.dump(2);
  return d;
}

// Expects `result` to fail with `code` and a one-line message containing
// every string of `parts`.
void ExpectError(const absl::StatusOr<Aircraft>& result, absl::StatusCode code,
                 const std::vector<std::string>& parts) {
  ASSERT_FALSE(result.ok()) << "expected an error containing " << parts.front();
  EXPECT_EQ(result.status().code(), code) << result.status();
  const std::string message(result.status().message());
  EXPECT_EQ(message.find('\n'), std::string::npos) << message;
  for (const std::string& part : parts) EXPECT_THAT(message, HasSubstr(part));
}

TEST(Aircraft, BuiltinNamesListBothDataSets) {
  EXPECT_THAT(Aircraft::BuiltinNames(), ElementsAre("f4", "seed-interceptor"));
}

TEST(Aircraft, BuiltinF4HasTheFileValues) {
  const absl::StatusOr<Aircraft> f4 = Aircraft::Load("f4");
  ASSERT_TRUE(f4.ok()) << f4.status();
  EXPECT_EQ(f4->name(), "f4");
  EXPECT_EQ(f4->weight_lbf(), 42000.0);
  EXPECT_EQ(f4->wing_area_ft2(), 530.0);
  EXPECT_EQ(f4->specific_impulse_s(), 1600.0);
  EXPECT_EQ(f4->limits().mach_max, 1.8);
  EXPECT_EQ(f4->limits().mach_fairing_gain, 150.0);
  EXPECT_EQ(f4->limits().dynamic_pressure_max_psf, 0.0);
  EXPECT_EQ(f4->limits().dynamic_pressure_fairing_gain, 150.0);  // defaults to the Mach gain
  EXPECT_EQ(f4->limits().terrain_altitude_ft, 0.0);
  EXPECT_EQ(f4->limits().max_load_factor, 7.0);  // Bryson's Nmax (data/f4/README.md)
  ExpectTableReproduced(f4->cd0_spline(), "f4/cd0.csv");
  ExpectTableReproduced(f4->induced_drag_factor_spline(), "f4/induced_drag_factor.csv");
  ExpectTableReproduced(f4->cl_max_spline(), "f4/cl_max.csv");
  ExpectThrustReproduced(*f4, "f4/thrust.csv");
  // A few values written out, and the templated accessors.
  EXPECT_NEAR(f4->Cd0(1.0), 0.031, kKnotTolerance);
  EXPECT_NEAR(f4->InducedDragFactor(0.9), 0.2094972067, kKnotTolerance);
  EXPECT_NEAR(f4->ClMax(1.8), 0.851720675, kKnotTolerance);
  EXPECT_NEAR(f4->RawThrust(1.2, 40000.0), 13400.0, 1e-8);
  EXPECT_NEAR(f4->RawThrust(0.0, 70000.0), 100.0, 1e-8);
  // The document holds the JSON and exactly the four tables it names.
  std::vector<std::string> files;
  for (const auto& [name, text] : f4->document().files) files.push_back(name);
  EXPECT_THAT(files, ElementsAre("cd0.csv", "cl_max.csv", "induced_drag_factor.csv", "thrust.csv"));
  EXPECT_EQ(f4->document().json, ReadText(kDataDir + "/f4/aircraft.json"));
}

TEST(Aircraft, BuiltinSeedInterceptorHasTheFileValues) {
  const absl::StatusOr<Aircraft> seed = Aircraft::Load("seed-interceptor");
  ASSERT_TRUE(seed.ok()) << seed.status();
  EXPECT_EQ(seed->name(), "seed-interceptor");
  EXPECT_EQ(seed->weight_lbf(), 40000.0);
  EXPECT_EQ(seed->wing_area_ft2(), 608.0);
  EXPECT_EQ(seed->specific_impulse_s(), 0.0);  // not given
  EXPECT_EQ(seed->limits().mach_max, 2.4);
  EXPECT_EQ(seed->limits().dynamic_pressure_max_psf, 2000.0);
  EXPECT_EQ(seed->limits().dynamic_pressure_fairing_gain, 150.0);
  EXPECT_EQ(seed->limits().max_load_factor, 0.0);  // not given: no load limit
  ExpectTableReproduced(seed->cd0_spline(), "seed-interceptor/cd0.csv");
  ExpectTableReproduced(seed->induced_drag_factor_spline(), "seed-interceptor/cdcl2.csv");
  ExpectTableReproduced(seed->cl_max_spline(), "seed-interceptor/clmax.csv");
  ExpectThrustReproduced(*seed, "seed-interceptor/thrust.csv");
  EXPECT_EQ(seed->thrust_lattice().x().size(), 31u);  // Mach 0 .. 3 by 0.1
  EXPECT_EQ(seed->thrust_lattice().y().size(), 19u);  // 0 .. 90000 ft
}

TEST(Aircraft, BuiltinDocumentOfUnknownNameIsNotFound) {
  const absl::StatusOr<AircraftDocument> d = Aircraft::BuiltinDocument("b52");
  ASSERT_FALSE(d.ok());
  EXPECT_EQ(d.status().code(), absl::StatusCode::kNotFound);
  EXPECT_THAT(std::string(d.status().message()), HasSubstr("b52"));
}

TEST(Aircraft, FromDocumentOfBuiltinEqualsLoad) {
  const absl::StatusOr<Aircraft> a = Aircraft::FromDocument(F4Document());
  ASSERT_TRUE(a.ok()) << a.status();
  EXPECT_EQ(a->name(), "f4");
  EXPECT_EQ(a->RawThrust(0.7, 12345.0), Aircraft::Load("f4")->RawThrust(0.7, 12345.0));
}

TEST(Aircraft, MachFairingMultipliesRawThrust) {
  const Aircraft f4 = *Aircraft::Load("f4");
  const double h_ft = 30000.0, rho = 8.9e-4, a = 994.8;  // q limit unused: any rho, a
  for (double mach : {0.5, 1.2, 1.75, 1.8, 1.85, 2.2}) {
    const double expected = f4.RawThrust(mach, h_ft) * MachFairing(150.0, 1.8, mach);
    EXPECT_NEAR(f4.Thrust(mach, h_ft, rho, a), expected, kFairingTolerance * std::abs(expected))
        << mach;
  }
  // Half the thrust at the limit, nearly all of it 0.1 below, little 0.1 above.
  EXPECT_NEAR(f4.Thrust(1.8, h_ft, rho, a) / f4.RawThrust(1.8, h_ft), 0.5, 1e-15);
  EXPECT_GT(f4.Thrust(1.7, h_ft, rho, a) / f4.RawThrust(1.7, h_ft), 0.97);
  EXPECT_LT(f4.Thrust(1.9, h_ft, rho, a) / f4.RawThrust(1.9, h_ft), 0.03);
}

TEST(Aircraft, DynamicPressureFairingUsesTheLimitMach) {
  const Aircraft seed = *Aircraft::Load("seed-interceptor");
  const double h_ft = 10000.0, rho = 1.7556e-3, a = 1077.4;
  const double mach_q = std::sqrt(2.0 * 2000.0 / rho) / a;  // q = 2000 psf at mach_q
  for (double mach : {0.5, mach_q - 0.05, mach_q, mach_q + 0.05, 2.0}) {
    const double expected = seed.RawThrust(mach, h_ft) * MachFairing(150.0, 2.4, mach) *
                            MachFairing(150.0, mach_q, mach);
    EXPECT_NEAR(seed.Thrust(mach, h_ft, rho, a), expected, kFairingTolerance * expected) << mach;
  }
  EXPECT_NEAR(seed.Thrust(mach_q, h_ft, rho, a) /
                  (seed.RawThrust(mach_q, h_ft) * MachFairing(150.0, 2.4, mach_q)),
              0.5, 1e-15);
}

TEST(Aircraft, FairedThrustDifferentiatesThroughAd) {
  const Aircraft seed = *Aircraft::Load("seed-interceptor");
  const double h_ft = 10000.0, rho = 1.7556e-3, a = 1077.4;
  for (double mach : {0.8, 1.1, 1.5}) {  // 1.1 is near this altitude's q-limit Mach
    const Ad1 m(mach, 6, 0), h(h_ft, 6, 1), r(rho, 6, 2), s(a, 6, 3);
    const Ad1 t = seed.Thrust(m, h, r, s);
    const double e = kFdStepMach;
    const double dt_dm =
        (seed.Thrust(mach + e, h_ft, rho, a) - seed.Thrust(mach - e, h_ft, rho, a)) / (2 * e);
    const double dt_drho =
        (seed.Thrust(mach, h_ft, rho * (1 + e), a) - seed.Thrust(mach, h_ft, rho * (1 - e), a)) /
        (2 * e * rho);
    EXPECT_NEAR(t.value(), seed.Thrust(mach, h_ft, rho, a), 1e-9);
    EXPECT_NEAR(t.derivatives()(0), dt_dm, kFdTolerance * (1.0 + std::abs(dt_dm))) << mach;
    EXPECT_NEAR(t.derivatives()(2), dt_drho, kFdTolerance * (1.0 + std::abs(dt_drho))) << mach;
  }
}

TEST(Aircraft, LoadsAPathToACopyInATempDir) {
  TempDir dir("copy");
  CopyAircraft("f4", dir.path());
  const absl::StatusOr<Aircraft> copy = Aircraft::Load((dir.path() / "aircraft.json").string());
  ASSERT_TRUE(copy.ok()) << copy.status();
  const Aircraft builtin = *Aircraft::Load("f4");
  EXPECT_EQ(copy->name(), "f4");
  EXPECT_EQ(copy->weight_lbf(), builtin.weight_lbf());
  EXPECT_EQ(copy->document().json, builtin.document().json);
  EXPECT_EQ(copy->document().files, builtin.document().files);
  for (double mach : {0.0, 0.45, 1.0, 1.9}) {
    EXPECT_EQ(copy->Cd0(mach), builtin.Cd0(mach));
    EXPECT_EQ(copy->RawThrust(mach, 27000.0), builtin.RawThrust(mach, 27000.0));
  }
  // The folder works as well as the file.
  const absl::StatusOr<Aircraft> by_folder = Aircraft::Load(dir.path().string());
  ASSERT_TRUE(by_folder.ok()) << by_folder.status();
  EXPECT_EQ(by_folder->ClMax(1.3), builtin.ClMax(1.3));
}

TEST(Aircraft, LoadedAircraftWithoutNameIsNamedAfterItsFolder) {
  TempDir dir("unnamed");
  const fs::path folder = dir.path() / "my-plane";
  fs::create_directories(folder);
  CopyAircraft("seed-interceptor", folder);
  json j = json::parse(ReadText(folder / "aircraft.json"));
  j.erase("name");
  WriteText(folder / "aircraft.json", j.dump());
  const absl::StatusOr<Aircraft> a = Aircraft::Load((folder / "aircraft.json").string());
  ASSERT_TRUE(a.ok()) << a.status();
  EXPECT_EQ(a->name(), "my-plane");
}

// ------------------------------------------------------------ errors -------

TEST(AircraftErrors, MissingFileIsNotFound) {
  ExpectError(Aircraft::Load("/nonexistent/gtgen/aircraft.json"), absl::StatusCode::kNotFound,
              {"/nonexistent/gtgen/aircraft.json"});
  ExpectError(Aircraft::Load("no-such-aircraft"), absl::StatusCode::kNotFound,
              {"no-such-aircraft", "f4, seed-interceptor"});
}

TEST(AircraftErrors, MissingTableFileIsNotFoundNamingItsPath) {
  TempDir dir("missing_table");
  CopyAircraft("f4", dir.path());
  fs::remove(dir.path() / "cl_max.csv");
  ExpectError(Aircraft::Load((dir.path() / "aircraft.json").string()), absl::StatusCode::kNotFound,
              {"tables.cl_max", (dir.path() / "cl_max.csv").string()});
}

TEST(AircraftErrors, NanInATable) {
  const std::string cd0 = "mach,cd0\n0,0.013\n0.4,nan\n0.8,0.013\n";
  ExpectError(Aircraft::FromDocument(WithFile("cd0.csv", cd0)), absl::StatusCode::kInvalidArgument,
              {"cd0.csv line 3: cd0 = nan is not finite"});
  std::string thrust = ReadText(kDataDir + "/f4/thrust.csv");
  thrust = absl::StrReplaceAll(thrust, {{"\n5000,24000,", "\n5000,inf,"}});
  ExpectError(Aircraft::FromDocument(WithFile("thrust.csv", thrust)),
              absl::StatusCode::kInvalidArgument,
              {"thrust.csv line 3: thrust at M0.0 = inf is not finite"});
}

TEST(AircraftErrors, NonIncreasingMach) {
  const std::string cd0 = "mach,cd0\n0,0.013\n0.8,0.013\n0.4,0.013\n0.9,0.014\n";
  ExpectError(Aircraft::FromDocument(WithFile("cd0.csv", cd0)), absl::StatusCode::kInvalidArgument,
              {"cd0.csv line 4: mach = 0.4 is not greater than the previous value 0.8 "
               "(mach must increase)"});
  const std::string repeated = "mach,cl_max\n0,1.2\n0.4,1.2\n0.4,1.1\n";
  ExpectError(Aircraft::FromDocument(WithFile("cl_max.csv", repeated)),
              absl::StatusCode::kInvalidArgument,
              {"cl_max.csv line 4: mach = 0.4 is not greater than the previous value 0.4"});
  std::string thrust = ReadText(kDataDir + "/f4/thrust.csv");
  thrust = absl::StrReplaceAll(thrust, {{"M0.4,M0.6", "M0.6,M0.4"}});
  ExpectError(Aircraft::FromDocument(WithFile("thrust.csv", thrust)),
              absl::StatusCode::kInvalidArgument,
              {"thrust.csv line 1: mach = 0.4 is not greater than the previous value 0.6"});
}

TEST(AircraftErrors, NonIncreasingAltitude) {
  std::string thrust = ReadText(kDataDir + "/f4/thrust.csv");
  thrust = absl::StrReplaceAll(thrust, {{"\n15000,", "\n5000,"}});
  ExpectError(Aircraft::FromDocument(WithFile("thrust.csv", thrust)),
              absl::StatusCode::kInvalidArgument,
              {"thrust.csv line 5: altitude_ft = 5000 is not greater than the previous value "
               "10000 (altitude_ft must increase)"});
}

TEST(AircraftErrors, NegativeWingArea) {
  ExpectError(Aircraft::FromDocument(WithJson([](json& j) { j["wing_area_ft2"] = -530; })),
              absl::StatusCode::kInvalidArgument,
              {"aircraft.json: wing_area_ft2 = -530: must be positive"});
  ExpectError(Aircraft::FromDocument(WithJson([](json& j) { j["weight_lb"] = 0.0; })),
              absl::StatusCode::kInvalidArgument,
              {"aircraft.json: weight_lb = 0: must be positive"});
}

TEST(AircraftErrors, BadScalarsAndLimits) {
  ExpectError(Aircraft::FromDocument(WithJson([](json& j) { j["specific_impulse_s"] = -1; })),
              absl::StatusCode::kInvalidArgument,
              {"aircraft.json: specific_impulse_s = -1: must not be negative"});
  ExpectError(Aircraft::FromDocument(WithJson([](json& j) { j["limits"]["mach_max"] = -0.5; })),
              absl::StatusCode::kInvalidArgument,
              {"aircraft.json: limits.mach_max = -0.5: must not be negative"});
  ExpectError(
      Aircraft::FromDocument(WithJson([](json& j) { j["limits"]["mach_fairing_gain"] = 0; })),
      absl::StatusCode::kInvalidArgument,
      {"aircraft.json: limits.mach_fairing_gain = 0: must be positive"});
  ExpectError(Aircraft::FromDocument(WithJson([](json& j) {
                j["limits"]["dynamic_pressure_max_psf"] = 1500.0;
                j["limits"]["dynamic_pressure_fairing_gain"] = -3.0;
              })),
              absl::StatusCode::kInvalidArgument,
              {"aircraft.json: limits.dynamic_pressure_fairing_gain = -3: must be positive"});
  ExpectError(
      Aircraft::FromDocument(WithJson([](json& j) { j["limits"]["max_load_factor"] = 1.0; })),
      absl::StatusCode::kInvalidArgument,
      {"aircraft.json: limits.max_load_factor = 1: must be greater than 1"});
  ExpectError(
      Aircraft::FromDocument(WithJson([](json& j) { j["limits"]["max_load_factor"] = "7g"; })),
      absl::StatusCode::kInvalidArgument,
      {"aircraft.json: limits.max_load_factor = \"7g\": must be a number"});
  ExpectError(Aircraft::FromDocument(WithJson([](json& j) { j["weight_lb"] = "heavy"; })),
              absl::StatusCode::kInvalidArgument,
              {"aircraft.json: weight_lb = \"heavy\": must be a number"});
  // A gain is not checked when its limit is off.
  const absl::StatusOr<Aircraft> no_limit = Aircraft::FromDocument(WithJson([](json& j) {
    j["limits"]["mach_max"] = 0.0;
    j["limits"]["mach_fairing_gain"] = 0.0;
  }));
  ASSERT_TRUE(no_limit.ok()) << no_limit.status();
  EXPECT_EQ(no_limit->Thrust(2.5, 30000.0, 8.9e-4, 994.8), no_limit->RawThrust(2.5, 30000.0));
  // Without the field there is no load limit.
  const absl::StatusOr<Aircraft> no_load_limit =
      Aircraft::FromDocument(WithJson([](json& j) { j["limits"].erase("max_load_factor"); }));
  ASSERT_TRUE(no_load_limit.ok()) << no_load_limit.status();
  EXPECT_EQ(no_load_limit->limits().max_load_factor, 0.0);
}

TEST(AircraftErrors, TooSmallTable) {
  ExpectError(Aircraft::FromDocument(WithFile("cd0.csv", "mach,cd0\n0,0.013\n0.4,0.013\n")),
              absl::StatusCode::kInvalidArgument,
              {"cd0.csv: mach has 2 points; at least 3 are needed"});
  const std::string thrust = "altitude_ft,M0.0,M0.5,M1.0\n0,1,2,3\n1000,1,2,3\n";
  ExpectError(Aircraft::FromDocument(WithFile("thrust.csv", thrust)),
              absl::StatusCode::kInvalidArgument,
              {"thrust.csv: altitude_ft has 2 points; at least 3 are needed"});
  const std::string narrow = "altitude_ft,M0.0,M0.5\n0,1,2\n1000,1,2\n2000,1,2\n";
  ExpectError(Aircraft::FromDocument(WithFile("thrust.csv", narrow)),
              absl::StatusCode::kInvalidArgument,
              {"thrust.csv: mach has 2 points; at least 3 are needed"});
}

TEST(AircraftErrors, BadJson) {
  AircraftDocument d = F4Document();
  d.json = "{\n  \"weight_lb\": 42000.0,\n  \"wing_area_ft2\": 530.0,\n";  // truncated
  ExpectError(Aircraft::FromDocument(d), absl::StatusCode::kInvalidArgument,
              {"aircraft.json: not valid JSON: ", "line 4"});
  d.json = "[1, 2]";
  ExpectError(Aircraft::FromDocument(d), absl::StatusCode::kInvalidArgument,
              {"aircraft.json: the top level must be a JSON object"});
  // Through Load, the message names the path.
  TempDir dir("bad_json");
  CopyAircraft("f4", dir.path());
  WriteText(dir.path() / "aircraft.json", "{ \"weight_lb\": 4x }");
  ExpectError(Aircraft::Load((dir.path() / "aircraft.json").string()),
              absl::StatusCode::kInvalidArgument,
              {(dir.path() / "aircraft.json").string() + ": not valid JSON: "});
}

TEST(AircraftErrors, MissingKey) {
  ExpectError(Aircraft::FromDocument(WithJson([](json& j) { j.erase("weight_lb"); })),
              absl::StatusCode::kInvalidArgument, {"aircraft.json: missing key weight_lb"});
  ExpectError(Aircraft::FromDocument(WithJson([](json& j) { j["limits"].erase("mach_max"); })),
              absl::StatusCode::kInvalidArgument, {"aircraft.json: missing key limits.mach_max"});
  ExpectError(Aircraft::FromDocument(WithJson([](json& j) { j["tables"].erase("cl_max"); })),
              absl::StatusCode::kInvalidArgument, {"aircraft.json: missing key tables.cl_max"});
  ExpectError(Aircraft::FromDocument(WithJson([](json& j) { j.erase("limits"); })),
              absl::StatusCode::kInvalidArgument, {"aircraft.json: missing key limits"});
  ExpectError(Aircraft::FromDocument(
                  WithJson([](json& j) { j["tables"]["thrust_lb"] = "thrust_gpops.csv"; })),
              absl::StatusCode::kInvalidArgument,
              {"aircraft.json: tables.thrust_lb = \"thrust_gpops.csv\": no such file"});
}

TEST(AircraftErrors, NonNumericCell) {
  std::string thrust = ReadText(kDataDir + "/f4/thrust.csv");
  thrust = absl::StrReplaceAll(thrust, {{"\n5000,24000,24600,", "\n5000,24000,24.6k,"}});
  ExpectError(Aircraft::FromDocument(WithFile("thrust.csv", thrust)),
              absl::StatusCode::kInvalidArgument,
              {"thrust.csv line 3: thrust at M0.2 = \"24.6k\" is not a number"});
  ExpectError(Aircraft::FromDocument(WithFile("cd0.csv", "mach,cd0\n0,0.013\nzero,0.013\n")),
              absl::StatusCode::kInvalidArgument,
              {"cd0.csv line 3: mach = \"zero\" is not a number"});
}

TEST(AircraftErrors, EmptyCellsAndWrongColumnCounts) {
  // The 1969 table with its gaps is not a complete lattice.
  ExpectError(Aircraft::FromDocument(
                  WithFile("thrust.csv", ReadText(kDataDir + "/f4/thrust_max_bryson1969_lbf.csv"))),
              absl::StatusCode::kInvalidArgument, {"thrust.csv line 2: thrust at M1.4 is empty"});
  ExpectError(
      Aircraft::FromDocument(WithFile("cd0.csv", "mach,cd0\n0,0.013\n0.4,0.013,0.1\n0.8,0.013\n")),
      absl::StatusCode::kInvalidArgument, {"cd0.csv line 3: 3 cells, expected 2 (mach,cd0)"});
  ExpectError(Aircraft::FromDocument(
                  WithFile("thrust.csv", "altitude_ft,M0.0,M0.5,M1.0\n0,1,2,3\n1000,1,2\n")),
              absl::StatusCode::kInvalidArgument,
              {"thrust.csv line 3: 3 cells, expected 4 (altitude_ft and 3 Mach columns)"});
}

TEST(AircraftErrors, BadHeaders) {
  ExpectError(Aircraft::FromDocument(WithFile("cd0.csv", "M,cd0\n0,1\n1,1\n2,1\n")),
              absl::StatusCode::kInvalidArgument,
              {"cd0.csv line 1: header must be \"mach,<name>\", got \"M,cd0\""});
  ExpectError(Aircraft::FromDocument(WithFile(
                  "thrust.csv", "altitude_ft,M0.0,X0.5,M1.0\n0,1,2,3\n1,1,2,3\n2,1,2,3\n")),
              absl::StatusCode::kInvalidArgument,
              {"thrust.csv line 1: column 3 header \"X0.5\" is not of the form M<mach>"});
  ExpectError(Aircraft::FromDocument(WithFile("thrust.csv", "")),
              absl::StatusCode::kInvalidArgument, {"thrust.csv: the file is empty"});
}

TEST(AircraftErrors, NonPositiveInducedDragFactorOrClMax) {
  ExpectError(
      Aircraft::FromDocument(WithFile("cl_max.csv", "mach,cl_max\n0,1.2\n0.5,0\n1.0,1.1\n")),
      absl::StatusCode::kInvalidArgument, {"cl_max.csv line 3: cl_max = 0: must be positive"});
}

TEST(AircraftErrors, ToleratesCrlfBlankLinesAndSpaces) {
  const std::string cd0 = "mach,cd0\r\n0, 0.013\r\n0.4 ,0.013\r\n\r\n0.8,0.013\r\n";
  const absl::StatusOr<Aircraft> a = Aircraft::FromDocument(WithFile("cd0.csv", cd0));
  ASSERT_TRUE(a.ok()) << a.status();
  EXPECT_NEAR(a->Cd0(0.6), 0.013, 1e-15);
}

}  // namespace
}  // namespace gtgen::core

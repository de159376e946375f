#include "client/table_file.h"

#include <fstream>
#include <map>

#include <nlohmann/json.hpp>

#include "absl/strings/str_cat.h"

namespace gtgen::client {

absl::StatusOr<TableFile> ReadTableFile(const std::string& path) {
  std::ifstream in(path);
  if (!in) return absl::NotFoundError(absl::StrCat("--table ", path, ": cannot open"));
  nlohmann::json doc = nlohmann::json::parse(in, nullptr, false);
  if (doc.is_discarded()) {
    return absl::InvalidArgumentError(absl::StrCat("--table ", path, ": not valid JSON"));
  }
  return TableFromDocument(doc, absl::StrCat("--table ", path));
}

absl::StatusOr<TableFile> TableFromDocument(const nlohmann::json& doc, const std::string& what) {
  auto table = core::GainTable::FromJson(doc);
  if (!table.ok()) return table.status();
  core::AircraftDocument ad;
  try {
    ad.json = doc.at("aircraft").at("json").get<std::string>();
    ad.files = doc.at("aircraft").at("files").get<std::map<std::string, std::string>>();
  } catch (const std::exception& e) {
    return absl::InvalidArgumentError(absl::StrCat(what, ": aircraft: ", e.what()));
  }
  auto aircraft = core::Aircraft::FromDocument(ad);
  if (!aircraft.ok()) return aircraft.status();
  return TableFile{*std::move(table), *std::move(aircraft)};
}

}  // namespace gtgen::client

#include "server/request_limits.h"

#include <limits>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"

namespace gtgen::server {

std::string Quote(std::string_view text) {
  std::string out;
  const size_t n = std::min(text.size(), kMaxQuotedBytes);
  for (size_t i = 0; i < n; ++i) {
    const unsigned char c = static_cast<unsigned char>(text[i]);
    if (c >= 0x20 && c < 0x7f && c != '\\') {
      out.push_back(static_cast<char>(c));
    } else {
      out += absl::StrFormat("\\x%02x", c);
    }
  }
  if (text.size() > n) absl::StrAppend(&out, "... (", text.size(), " bytes)");
  return out;
}

absl::Status CheckRequestSize(const google::protobuf::Message& request, size_t limit,
                              const char* method) {
  const size_t bytes = request.ByteSizeLong();
  if (bytes <= limit) return absl::OkStatus();
  return absl::ResourceExhaustedError(absl::StrCat(method, ": request of ", bytes,
                                                   " bytes exceeds the method's limit of ", limit,
                                                   " bytes"));
}

absl::Status CheckFieldSize(const char* field, std::string_view value, size_t limit) {
  if (value.size() <= limit) return absl::OkStatus();
  return absl::InvalidArgumentError(absl::StrCat(field, ": ", value.size(),
                                                 " bytes exceeds the limit of ", limit, " bytes"));
}

absl::Status CheckPrintableField(const char* field, std::string_view value, size_t limit) {
  if (absl::Status s = CheckFieldSize(field, value, limit); !s.ok()) return s;
  for (const char ch : value) {
    const unsigned char c = static_cast<unsigned char>(ch);
    if (c < 0x20 || c >= 0x7f) {
      return absl::InvalidArgumentError(absl::StrCat(
          field, " '", Quote(value), "': only printable ASCII characters are allowed"));
    }
  }
  return absl::OkStatus();
}

absl::StatusOr<int64_t> ParseStrictJobId(std::string_view text) {
  auto not_found = [&] {
    return absl::NotFoundError(
        absl::StrCat("job '", Quote(text),
                     "' not found (a job id is a positive decimal number without sign, spaces or "
                     "leading zeros)"));
  };
  if (text.empty() || text.size() > kMaxJobIdBytes || text[0] < '1' || text[0] > '9') {
    return not_found();
  }
  int64_t id = 0;
  for (const char c : text) {
    if (c < '0' || c > '9') return not_found();
    const int digit = c - '0';
    if (id > (std::numeric_limits<int64_t>::max() - digit) / 10) return not_found();
    id = id * 10 + digit;
  }
  return id;
}

std::string ShownReason(const std::string& reason) {
  if (reason.size() <= kMaxShownReasonBytes) return reason;
  return absl::StrCat(reason.substr(0, kMaxShownReasonBytes), "... (", reason.size(), " bytes)");
}

}  // namespace gtgen::server

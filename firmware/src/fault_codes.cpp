// Names, descriptions, detectors, groups and severities of the fault codes, all generated from
// the single table TDVDC_FAULT_CODES (fault_codes.hpp). The snake-case names are built at
// compile time into static character arrays: nothing here allocates, everything is noexcept.
#include "tdvdc/firmware/fault_codes.hpp"

#include <array>
#include <cstddef>

namespace tdvdc::fw {
namespace {

constexpr bool isUpper(char c) { return c >= 'A' && c <= 'Z'; }
constexpr bool isLower(char c) { return c >= 'a' && c <= 'z'; }
constexpr bool isDigit(char c) { return c >= '0' && c <= '9'; }

// A "kCamelCase" enumerator name is well formed: 'k', then an upper-case letter, then letters
// and digits.
template <std::size_t N>
constexpr bool wellFormedEnumerator(const char (&id)[N]) {
  if (N < 3 || id[0] != 'k' || !isUpper(id[1])) return false;
  for (std::size_t i = 1; i + 1 < N; ++i) {
    if (!isUpper(id[i]) && !isLower(id[i]) && !isDigit(id[i])) return false;
  }
  return id[N - 1] == '\0';
}

// "kFeedbackStale" -> "feedback_stale": drop the 'k', lower-case, '_' before each word. An
// acronym stays one word ("kCanBusOff" -> "can_bus_off", "kCANError" -> "can_error").
// At most one '_' per character, so 2N chars always suffice.
template <std::size_t N>
consteval std::array<char, 2 * N> snakeCase(const char (&id)[N]) {
  std::array<char, 2 * N> out{};
  std::size_t o = 0;
  for (std::size_t i = 1; i + 1 < N; ++i) {
    char c = id[i];
    if (isUpper(c)) {
      const char prev = id[i - 1];
      const char next = id[i + 1];
      const bool word_start = i > 1 && (isLower(prev) || isDigit(prev) || (isUpper(prev) && isLower(next)));
      if (word_start) out[o++] = '_';
      c = static_cast<char>(c - 'A' + 'a');
    }
    out[o++] = c;
  }
  out[o] = '\0';
  return out;
}

#define TDVDC_FAULT_NAME(name, number, group, severity, detector, description) \
  static_assert(wellFormedEnumerator(#name), "fault enumerator names are kCamelCase: " #name); \
  constexpr auto kName_##name = snakeCase(#name);
TDVDC_FAULT_CODES(TDVDC_FAULT_NAME)
#undef TDVDC_FAULT_NAME

static_assert(kName_kNone[0] == 'n' && kName_kNone[4] == '\0');

}  // namespace

const char* faultName(FaultCode code) noexcept {
  switch (code) {
#define TDVDC_FAULT_CASE(name, number, group, severity, detector, description) \
  case FaultCode::name:                                                        \
    return kName_##name.data();
    TDVDC_FAULT_CODES(TDVDC_FAULT_CASE)
#undef TDVDC_FAULT_CASE
  }
  return "unknown";
}

const char* faultDescription(FaultCode code) noexcept {
  switch (code) {
#define TDVDC_FAULT_CASE(name, number, group, severity, detector, description) \
  case FaultCode::name:                                                        \
    return description;
    TDVDC_FAULT_CODES(TDVDC_FAULT_CASE)
#undef TDVDC_FAULT_CASE
  }
  return "unknown fault code";
}

const char* faultDetector(FaultCode code) noexcept {
  switch (code) {
#define TDVDC_FAULT_CASE(name, number, group, severity, detector, description) \
  case FaultCode::name:                                                        \
    return detector;
    TDVDC_FAULT_CODES(TDVDC_FAULT_CASE)
#undef TDVDC_FAULT_CASE
  }
  return "-";
}

FaultGroup faultGroup(FaultCode code) noexcept {
  switch (code) {
#define TDVDC_FAULT_CASE(name, number, group, severity, detector, description) \
  case FaultCode::name:                                                        \
    return FaultGroup::group;
    TDVDC_FAULT_CODES(TDVDC_FAULT_CASE)
#undef TDVDC_FAULT_CASE
  }
  // Not a table code (only reachable through a static_cast): derive the group from the number.
  return static_cast<FaultGroup>(static_cast<std::uint16_t>(code) >> 8);
}

Severity faultSeverity(FaultCode code) noexcept {
  switch (code) {
#define TDVDC_FAULT_CASE(name, number, group, severity, detector, description) \
  case FaultCode::name:                                                        \
    return Severity::severity;
    TDVDC_FAULT_CODES(TDVDC_FAULT_CASE)
#undef TDVDC_FAULT_CASE
  }
  return Severity::kHard;  // an unknown code is treated as the worse case
}

const char* groupName(FaultGroup group) noexcept {
  switch (group) {
    case FaultGroup::kBus:
      return "bus";
    case FaultGroup::kDrive:
      return "drive";
    case FaultGroup::kEstimator:
      return "estimator";
    case FaultGroup::kLimits:
      return "limits";
  }
  return "unknown";
}

}  // namespace tdvdc::fw

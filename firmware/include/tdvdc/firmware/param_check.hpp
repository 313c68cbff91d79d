// Set-up checks of parameter structs, one message format for all: "<what> parameter <key> = <v>
// is not allowed: expected <allowed>". Never on the real-time path (it throws).
#pragma once

namespace tdvdc::fw {

// Throws std::invalid_argument unless `ok` and `value` is finite.
void requireParam(const char* what, bool ok, const char* key, double value, const char* allowed);

}  // namespace tdvdc::fw

// `tdvdc check-config FILE` (docs/cli.md "check-config"): a run file or a scenario validated completely
// by the loaders `run` and `scenario` use (every model file it names, the bus section and its
// budget), without starting anything: no plant, no socket, no thread, nothing written to disk.
#pragma once

#include <cstdio>
#include <string>

namespace tdvdc::app {

// Decides by content whether `path` is a run file (top-level key `scenario`) or a scenario
// (top-level key `trajectory`, `models` or `period_s`), loads it, and prints the resolved
// configuration, defaults filled in, to `out` as YAML-like text: the file's own keys, then the
// scenario (for a run file) and each model file as further documents ("---"). Bus-budget warnings
// go to `err`. Returns 0; on any refusal prints the loader's error to `err` and returns 2.
int runCheckConfig(const std::string& path, std::FILE* out, std::FILE* err);

}  // namespace tdvdc::app

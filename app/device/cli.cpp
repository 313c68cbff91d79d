#include "cli.hpp"

#include <cmath>
#include <cstdio>
#include <vector>

namespace tdvdc::app {

namespace {

std::string g(double v) {
  char b[32];
  std::snprintf(b, sizeof b, "%g", v);
  return b;
}

// The whole string as a finite double, or false.
bool parseNumber(const std::string& s, double& v) {
  std::size_t used = 0;
  try {
    v = std::stod(s, &used);
  } catch (const std::exception&) {
    return false;
  }
  return used == s.size() && std::isfinite(v);
}

CLI::Validator rangeCheck(double lo, double hi, bool whole, bool open_low = false) {
  const std::string what =
      std::string(whole ? "a whole number" : "a number") + " in " + (open_low ? "(" : "[") + g(lo) + ", " + g(hi) + "]";
  return CLI::Validator(
      [=](std::string& s) -> std::string {
        double v = 0.0;
        if (!parseNumber(s, v) || v < lo || (open_low && v == lo) || v > hi || (whole && v != std::floor(v))) {
          return "'" + s + "': expected " + what;
        }
        return {};
      },
      "");  // no description: the option's help line says the range and the unit
}

// The subcommand the user named (the deepest parsed one), or the top App.
const CLI::App* parsedCommand(const CLI::App& top) {
  const CLI::App* at = &top;
  for (bool deeper = true; deeper;) {
    deeper = false;
    for (const CLI::App* sub : at->get_subcommands([](const CLI::App* s) { return s->parsed(); })) {
      at = sub;
      deeper = true;
      break;
    }
  }
  return at;
}

std::string commandPath(const CLI::App& top, const CLI::App* cmd) {
  std::string path = cmd->get_name();
  for (const CLI::App* p = cmd->get_parent(); p != nullptr; p = p->get_parent()) path = p->get_name() + " " + path;
  return cmd == &top ? top.get_name() : path;
}

}  // namespace

void configureApp(CLI::App& app) {
  app.get_formatter()->column_width(30);
  app.option_defaults()->multi_option_policy(CLI::MultiOptionPolicy::TakeLast);
}

CLI::Validator numberIn(double lo, double hi) { return rangeCheck(lo, hi, false); }
CLI::Validator wholeNumberIn(double lo, double hi) { return rangeCheck(lo, hi, true); }
CLI::Validator numberAboveUpTo(double lo, double hi) { return rangeCheck(lo, hi, false, true); }

CLI::Validator oneOf(std::initializer_list<const char*> allowed) {
  std::vector<std::string> list(allowed.begin(), allowed.end());
  std::string joined;
  for (const std::string& a : list) joined.append(joined.empty() ? "" : " or ").append(a);
  return CLI::Validator(
      [=](std::string& s) -> std::string {
        for (const std::string& a : list) {
          if (s == a) return {};
        }
        return "'" + s + "': expected " + joined;
      },
      "");
}

std::string withDefault(const std::string& what, double value) { return what + " (default " + g(value) + ")"; }
std::string withDefault(const std::string& what, const std::string& value) { return what + " (default " + value + ")"; }

int reportParseError(const CLI::App& top, const CLI::ParseError& e) {
  if (e.get_exit_code() == 0) {  // --help, --version: CLI11 prints them on stdout
    return top.exit(e);
  }
  const CLI::App* cmd = parsedCommand(top);
  const std::string who = commandPath(top, cmd);
  std::string message = e.what();
  if (dynamic_cast<const CLI::ExtrasError*>(&e) != nullptr) {
    // CLI11 says what was not expected (in reverse order); the hand-written parser also said what
    // is allowed: keep that.
    std::string given;
    for (const std::string& r : top.remaining(true)) given.append(given.empty() ? "'" : " '").append(r).append("'");
    std::string allowed;
    if (cmd == &top && !top.get_subcommands({}).empty()) {
      for (const CLI::App* sub : top.get_subcommands({})) allowed.append(allowed.empty() ? "" : ", ").append(sub->get_name());
      message = "unknown command or argument " + given + "; commands: " + allowed;
    } else {
      for (const CLI::Option* o : cmd->get_options()) {
        if (o->get_name() == "--help") continue;
        allowed.append(allowed.empty() ? "" : ", ").append(o->get_positional() ? o->get_name(true) : o->get_name());
        if (!o->get_positional() && !o->get_type_name().empty()) allowed.append(" ").append(o->get_type_name());
      }
      message = "unknown argument " + given + "; allowed: " + (allowed.empty() ? std::string("none") : allowed);
    }
  }
  std::fprintf(stderr, "%s: %s\n(%s --help lists the options)\n", who.c_str(), message.c_str(), who.c_str());
  return kExitBadInput;
}

}  // namespace tdvdc::app

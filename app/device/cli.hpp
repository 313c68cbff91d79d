// Command-line parsing shared by the tdvdc programs (tdvdc, tdvdc-bench), on CLI11: every option is
// known, every value is checked, and a bad one is an error naming the option, the value and what
// is allowed. Exit codes (docs/cli.md): 0 ok, 1 the run failed, 2 bad input.
#pragma once

#include <CLI/CLI.hpp>

#include <initializer_list>
#include <stdexcept>
#include <string>

namespace tdvdc::app {

// Bad input found after parsing (e.g. a --controllers name the scenario does not list): exit 2.
class UsageError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

inline constexpr int kExitOk = 0;
inline constexpr int kExitFailed = 1;    // the run failed: diverged, infeasible, a fault, an I/O error
inline constexpr int kExitBadInput = 2;  // usage, or a configuration / scenario / model file refused

// Our conventions on an App and (set before adding them) its subcommands: a wide option column,
// the last of a repeated option wins (as the hand-written parser did), no abbreviations.
void configureApp(CLI::App& app);

// Value checks for options bound to a double; the message names the value and the range, e.g.
// "--duration: '-1': expected a number in [0, 3600]". Not shown in --help (the description says it).
CLI::Validator numberIn(double lo, double hi);
CLI::Validator wholeNumberIn(double lo, double hi);  // an integer (1e6 is one) in [lo, hi]
CLI::Validator numberAboveUpTo(double lo, double hi);  // a number in (lo, hi]
CLI::Validator oneOf(std::initializer_list<const char*> allowed);

// "what (default X)" with X printed as %g / as is: the help line of an option with a default.
std::string withDefault(const std::string& what, double value);
std::string withDefault(const std::string& what, const std::string& value);

// What a CLI11 parse error exits with, after printing it: help / version (0) on stdout, anything
// else (2) on stderr as "<program> <command>: <message>", an unknown argument with the command's
// options listed. `top` is the program's App (its parsed subcommand names the command).
int reportParseError(const CLI::App& top, const CLI::ParseError& e);

}  // namespace tdvdc::app

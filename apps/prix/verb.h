// The `prix` command: one file per verb. Each verb file defines a static `prix::app::Verb`
// that adds its subcommand to the CLI11 app; main.cpp parses and turns exceptions into one
// clear error line and a non-zero exit.
#pragma once
#include <CLI/CLI.hpp>
#include <functional>
#include <string>
#include <utility>
#include <vector>

namespace prix::app {

struct VerbInfo {
  std::string name, help;
  // Adds options to `sub` and returns the function to run after parsing (its exit code).
  std::function<std::function<int()>(CLI::App& sub)> setup;
};

std::vector<VerbInfo>& verbs();

// Names and one-line help of the verbs that live in the tensor module (tensor_module.h), known
// to the light executable without loading it.
const std::vector<std::pair<std::string, std::string>>& tensor_verb_table();
std::string tensor_verb_help(const std::string& name);

// The one rule for every verb's --threads: 0 means the verb's default (all cores for the tensor
// verbs), otherwise 1 ... 4 x the machine's cores; anything else is refused before any work.
CLI::Validator threads_range();
inline CLI::Option* add_threads_option(CLI::App& sub, int& threads, const std::string& help) {
  return sub.add_option("--threads", threads, help + " (0 = default, at most 4 x cores)")->check(threads_range());
}

// Seeds are non-negative integers: CLI11 reads "-1" into a uint64_t as 18446744073709551615.
CLI::Validator seed_value();

// When argv names a verb (a first argument that is not an option) that is not in `known`:
// "unknown verb 'X' (verbs: a, b, ...)", else "". CLI11 would run a flag after it first
// (`prix frobnicate --version` printed the version and exited 0).
std::string unknown_verb_message(int argc, char** argv, const std::vector<VerbInfo>& known);

// An error message as one printable line: newlines become spaces, other control bytes (a
// terminal escape in a hostile name) become '?'.
std::string one_printable_line(std::string msg);

struct Verb {
  Verb(std::string name, std::string help, std::function<std::function<int()>(CLI::App&)> setup) {
    verbs().push_back({std::move(name), std::move(help), std::move(setup)});
  }
};

}  // namespace prix::app

// kinex explain INPUT A B: everything read between two parts or links, and what decided (CLI.md).
#pragma once

#include <CLI/CLI.hpp>

#include <string>
#include <vector>

namespace kx::cli {

struct ExplainArgs {
  std::string input, a, b, format = "text", units, backend = "auto";  // units empty: not stated
  double tolerance = 0;
  std::vector<std::string> base;
  bool keep_fasteners = false;
};

CLI::App* add_explain_subcommand(CLI::App& app, ExplainArgs& args);
/// Extracts INPUT and prints what was read between A and B; InputError (exit 1) when a name is neither a
/// part nor a link, listing the near names.
int run_explain(const ExplainArgs& args);

}  // namespace kx::cli

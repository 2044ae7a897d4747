// kinex batch: many assemblies, one worker process each, resumable, with summaries (CLI.md, "kinex batch").
#pragma once

#include <CLI/CLI.hpp>

#include <string>
#include <vector>

namespace kx::cli {

/// The extract options every assembly of a batch is read with.
struct ExtractOptionsArgs {
  std::string units, backend = "auto";  ///< units empty: not stated (mm, or a STEP file's own unit)
  double tolerance = 0;
  double density = 1000;  ///< kg/m^3, for the simulator formats' inertials
  std::vector<std::string> base;
  bool keep_fasteners = false;
};

struct BatchArgs {
  std::vector<std::string> inputs;
  std::string out, each, shard;
  std::vector<std::string> formats{"json"};
  int jobs = 0;          ///< 0: the number of cores
  double timeout = 600;  ///< seconds per assembly; 0: no limit
  bool force = false, quiet = false;
  bool merge = false;  ///< inputs are the folders of one run's shards; their summaries are merged into --out
  ExtractOptionsArgs extract;
};

/// One assembly, as the batch runs it in a child process: writes DIR/model.<format> for each format and
/// prints one JSON line of counts on stdout.
struct WorkerArgs {
  std::string input, dir;
  std::vector<std::string> formats{"json"};
  ExtractOptionsArgs extract;
};

/// Adds `batch` and the hidden worker subcommand to app.
CLI::App* add_batch_subcommand(CLI::App& app, BatchArgs& args);
CLI::App* add_worker_subcommand(CLI::App& app, WorkerArgs& args);

/// Runs a batch. Returns 0 (all ok or skipped) or 4 (some failed or timed out); throws UsageError on
/// a bad value (exit 2) and InputError when --each or --out cannot be used (exit 1). With `merge`, merges
/// the shard summaries in the input folders instead (see run_merge).
int run_batch(const BatchArgs& args);

/// Merges the summaries of the shards of one run (`--shard K/N` with N > 1) found in `dirs` into
/// `out`/summary.csv and summary.json, rows in input order. Returns 0, or 4 when some rows failed or timed
/// out; throws UsageError (exit 2) for shards of different runs and InputError (exit 1), naming them, when
/// shards are missing or unfinished or a shard's files cannot be read.
int run_merge(const std::vector<std::string>& dirs, const std::string& out, bool quiet);

/// Runs one assembly in the worker process; errors propagate as in extract.
int run_worker(const WorkerArgs& args);

}  // namespace kx::cli

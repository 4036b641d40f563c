// Stages of `granprobe reproduce` (issue 15): each stage's inputs (its part of the
// configuration, the hashes of the stages it reads, the build version and a hash of the
// running executable, BuildIdentity(): a stage made by another build is redone) are hashed into its
// record; a re-run reuses a stage whose record has the same hash and whose outputs are all
// there, and redoes it otherwise (and then every stage downstream, whose inputs include its
// hash). A stage runs in `NAME.partial/` and is renamed to `NAME/` when it has finished, so an
// interrupted or failed stage never replaces a finished one; a partial folder of the same hash
// is kept for the next run (a campaign resumes from its journal there).
#pragma once
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

namespace granprobe {

// FNV-1a 64 of the compact JSON text, as 16 hex digits (keys are sorted by nlohmann::json).
std::string HashJson(const nlohmann::json& j);
// A hash of the running executable's file (16 hex digits; the version string if it cannot be
// read), computed once per process.
const std::string& BuildIdentity();

struct StageRecord {
  std::string name;
  std::string hash;
  nlohmann::json inputs;             // what was hashed
  std::vector<std::string> outputs;  // files of the stage folder (relative to it)
  nlohmann::json summary;            // what the stage reports (free form)
  double wall_seconds = 0;           // of the run that made it
  double cpu_seconds = 0;            // user + system, this process and its children (workers, Python)
  std::string finished;              // UTC time stamp
  bool reused = false;               // true: taken from an earlier run
  nlohmann::json Json() const;
};

// What a stage's work returns: its output files (relative to its folder) and a summary.
struct StageOutput {
  std::vector<std::string> outputs;
  nlohmann::json summary = nlohmann::json::object();
};

class StageRunner {
 public:
  // Stages live in `root` (created on the first run): NAME/ and NAME.json.
  explicit StageRunner(std::filesystem::path root);

  // Reuses stage `name` if its record matches `inputs`, else runs `work(folder)` in
  // NAME.partial/ and installs its result. Exceptions from `work` propagate (the partial
  // folder is left for diagnosis; the finished stage of an earlier run is untouched).
  StageRecord Run(const std::string& name, const nlohmann::json& inputs,
                  const std::function<StageOutput(const std::filesystem::path& folder)>& work);

  std::filesystem::path Folder(const std::string& name) const { return root_ / name; }
  const std::vector<StageRecord>& records() const { return records_; }

 private:
  std::filesystem::path root_;
  std::vector<StageRecord> records_;
};

// CPU seconds (user + system) of this process and of its waited-for children so far.
double ProcessCpuSeconds();

}  // namespace granprobe

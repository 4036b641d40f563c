// The campaign journal (campaign/journal): an append-only file of records, the first the
// campaign's fingerprint (JSON: options, states and build, what must match to resume), each
// further one a finished task's serialized result. A record is framed as
// "record <bytes> <fnv64 hex>\n<body>" and appended with one write(2) followed by fdatasync,
// so a run killed at any moment leaves at worst a torn last record, which the reader drops.
#pragma once
#include <functional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

namespace granprobe {

struct JournalContents {
  nlohmann::json fingerprint;   // the first record
  std::size_t valid_bytes = 0;  // length of the intact prefix (a torn tail is dropped)
  std::size_t file_bytes = 0;
};

// Where a task record lies in the journal file (its frame: header and body).
struct JournalSpan {
  std::size_t offset = 0, bytes = 0;
};

// Reads `path` one record at a time: `record` gets each intact task record's body and span,
// in the order they were appended. A journal is about the size of the campaign's sliding
// table (111 MB for the paper preset's sample), so a resume holds only the spans
// (ReadJournalRecord reads a record again). InputError naming the file if it is not a
// campaign journal at all.
JournalContents ScanJournal(const std::string& path,
                            const std::function<void(const std::string& body, const JournalSpan& span)>& record);
// The body of the record at `span` of `path`, its checksum verified (InputError otherwise).
std::string ReadJournalRecord(const std::string& path, const JournalSpan& span);

// Empty when `now` matches the journal's `before`, else what changed
// ("amplitudes: 1,2,3 in the journal, 1,2 now; state s1: its contents (checksum) changed").
std::string FingerprintChanges(const nlohmann::json& before, const nlohmann::json& now);

class JournalWriter {
 public:
  // Opens `path` for appending. If it does not exist, creates it (atomically) holding only
  // the fingerprint; if its intact prefix is shorter than the file (a torn record), the file
  // is first cut back to that prefix.
  JournalWriter(const std::string& path, const nlohmann::json& fingerprint, std::size_t valid_bytes,
                std::size_t file_bytes);
  ~JournalWriter();
  JournalWriter(const JournalWriter&) = delete;
  JournalWriter& operator=(const JournalWriter&) = delete;
  void Append(const std::string& body);  // one record; throws std::runtime_error on an I/O error

 private:
  std::string path_;
  int fd_ = -1;
};

}  // namespace granprobe

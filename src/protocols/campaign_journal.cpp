#include "src/protocols/campaign_journal.h"

#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cinttypes>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <stdexcept>

#include "src/io/atomic_file.h"
#include "src/model/error.h"

namespace granprobe {

namespace {

std::uint64_t Fnv1a(const std::string& s) {
  std::uint64_t h = 1469598103934665603ull;
  for (unsigned char c : s) {
    h ^= c;
    h *= 1099511628211ull;
  }
  return h;
}

std::string Frame(const std::string& body) {
  char head[64];
  std::snprintf(head, sizeof head, "record %zu %016" PRIx64 "\n", body.size(), Fnv1a(body));
  return head + body;
}

// The framed record at the stream's position ("record <bytes> <fnv64 hex>\n<body>"): its body,
// and the frame's length in *frame_bytes; false if it is torn or corrupted (or the stream is
// at its end). `max_bytes` bounds the body (the file's size: a corrupted header cannot make
// it allocate more).
bool ReadFrame(std::istream& in, std::size_t max_bytes, std::string& body, std::size_t* frame_bytes) {
  std::string head;
  if (!std::getline(in, head) || in.eof()) return false;  // no header, or one without its newline
  std::size_t bytes = 0;
  std::uint64_t hash = 0;
  if (std::sscanf(head.c_str(), "record %zu %" SCNx64, &bytes, &hash) != 2 || bytes > max_bytes) return false;
  body.resize(bytes);
  if (!in.read(body.data(), static_cast<std::streamsize>(bytes)) || Fnv1a(body) != hash) return false;
  *frame_bytes = head.size() + 1 + bytes;
  return true;
}

// "a,b" for a JSON array of scalars, the dump otherwise.
std::string Show(const nlohmann::json& v) {
  if (v.is_string()) return v.get<std::string>();
  if (v.is_number()) {  // short, unless that hides the difference
    const double x = v.get<double>();
    char buf[40];
    std::snprintf(buf, sizeof buf, "%.6g", x);
    if (std::strtod(buf, nullptr) != x) std::snprintf(buf, sizeof buf, "%.17g", x);
    return buf;
  }
  if (v.is_array()) {
    std::string out;
    for (const auto& e : v) {
      if (!out.empty()) out += ',';
      out += Show(e);
    }
    return out;
  }
  return v.dump();
}

}  // namespace

JournalContents ScanJournal(const std::string& path,
                            const std::function<void(const std::string& body, const JournalSpan& span)>& record) {
  std::ifstream in(path, std::ios::binary);
  Require(static_cast<bool>(in), "cannot open campaign journal " + path);
  JournalContents out;
  std::error_code ec;
  out.file_bytes = static_cast<std::size_t>(std::filesystem::file_size(path, ec));
  std::string body;
  JournalSpan span;
  auto next = [&] {
    span.offset = out.valid_bytes;
    if (!ReadFrame(in, out.file_bytes, body, &span.bytes)) return false;
    out.valid_bytes += span.bytes;
    return true;
  };
  Require(next(), path + ": not a granprobe campaign journal (no intact first record)");
  try {
    out.fingerprint = nlohmann::json::parse(body);
  } catch (const std::exception&) {
    throw InputError(path + ": not a granprobe campaign journal (its first record is not JSON)");
  }
  Require(out.fingerprint.is_object() && out.fingerprint.contains("format"),
          path + ": not a granprobe campaign journal (no format in its first record)");
  while (next()) record(body, span);
  return out;
}

std::string ReadJournalRecord(const std::string& path, const JournalSpan& span) {
  std::ifstream in(path, std::ios::binary);
  in.seekg(static_cast<std::streamoff>(span.offset));
  std::string body;
  std::size_t bytes = 0;
  Require(in && ReadFrame(in, span.bytes, body, &bytes) && bytes == span.bytes,
          path + ": the record at byte " + std::to_string(span.offset) + " changed since it was read");
  return body;
}

std::string FingerprintChanges(const nlohmann::json& before, const nlohmann::json& now) {
  std::string out;
  auto add = [&](const std::string& what) { out += (out.empty() ? "" : "; ") + what; };
  for (const auto& [key, value] : now.items()) {
    if (key == "states") continue;
    if (!before.contains(key)) {
      add(key + ": not in the journal");
    } else if (before[key] != value) {
      add(key + ": " + Show(before[key]) + " in the journal, " + Show(value) + " now");
    }
  }
  const nlohmann::json& a = before.contains("states") ? before["states"] : nlohmann::json::array();
  const nlohmann::json& b = now["states"];
  std::vector<std::string> ids_a, ids_b;
  for (const auto& s : a) ids_a.push_back(s.value("id", ""));
  for (const auto& s : b) ids_b.push_back(s.value("id", ""));
  if (ids_a != ids_b) {
    add("states: " + Show(ids_a) + " in the journal, " + Show(ids_b) + " now");
  } else {
    for (std::size_t i = 0; i < b.size(); ++i) {
      if (a[i].value("checksum", "") != b[i].value("checksum", ""))
        add("state " + ids_b[i] + ": its contents changed (checksum " + a[i].value("checksum", "") + " in the journal, " +
            b[i].value("checksum", "") + " now)");
    }
  }
  return out;
}

JournalWriter::JournalWriter(const std::string& path, const nlohmann::json& fingerprint, std::size_t valid_bytes,
                             std::size_t file_bytes)
    : path_(path) {
  namespace fs = std::filesystem;
  if (!fs::exists(path)) {
    WriteTextAtomically(path, [&](std::ostream& out) { out << Frame(fingerprint.dump()); });
  } else if (valid_bytes < file_bytes) {
    // A torn last record (a run killed while appending): keep the intact prefix.
    std::ifstream in(path, std::ios::binary);
    std::string prefix(valid_bytes, '\0');
    in.read(prefix.data(), static_cast<std::streamsize>(valid_bytes));
    WriteTextAtomically(path, [&](std::ostream& out) { out << prefix; });
  }
  fd_ = ::open(path.c_str(), O_WRONLY | O_APPEND | O_CLOEXEC);
  if (fd_ < 0) throw std::runtime_error("cannot open the campaign journal " + path + ": " + std::strerror(errno));
}

JournalWriter::~JournalWriter() {
  if (fd_ >= 0) ::close(fd_);
}

void JournalWriter::Append(const std::string& body) {
  const std::string rec = Frame(body);
  const char* p = rec.data();
  std::size_t left = rec.size();
  while (left > 0) {  // one write(2) in practice; a short write is continued
    const ssize_t n = ::write(fd_, p, left);
    if (n < 0) {
      if (errno == EINTR) continue;
      throw std::runtime_error("cannot append to the campaign journal " + path_ + ": " + std::strerror(errno));
    }
    p += n;
    left -= static_cast<std::size_t>(n);
  }
  if (::fdatasync(fd_) != 0)
    throw std::runtime_error("cannot sync the campaign journal " + path_ + ": " + std::strerror(errno));
}

}  // namespace granprobe

#include "src/io/csv_import.h"

#include <algorithm>
#include <cctype>
#include <charconv>
#include <cmath>
#include <fstream>
#include <map>

#include "src/model/contacts.h"
#include "src/model/error.h"
#include "src/model/packing_check.h"

namespace granprobe {

namespace {

std::string Trim(const std::string& s) {
  size_t a = 0, b = s.size();
  while (a < b && std::isspace(static_cast<unsigned char>(s[a]))) ++a;
  while (b > a && std::isspace(static_cast<unsigned char>(s[b - 1]))) --b;
  return s.substr(a, b - a);
}

std::vector<std::string> SplitComma(const std::string& line) {
  std::vector<std::string> out;
  size_t start = 0;
  while (true) {
    const size_t comma = line.find(',', start);
    out.push_back(
        Trim(line.substr(start, comma == std::string::npos ? std::string::npos : comma - start)));
    if (comma == std::string::npos) break;
    start = comma + 1;
  }
  return out;
}

bool Skippable(const std::string& line) {
  const std::string t = Trim(line);
  return t.empty() || t[0] == '#';
}

}  // namespace

DiskTable ReadDiskCsv(const std::string& path) {
  std::ifstream in(path);
  Require(static_cast<bool>(in), path + ": cannot open the CSV file");
  std::string line;
  long line_no = 0;
  auto where = [&] { return path + ":" + std::to_string(line_no) + ": "; };

  bool have_header = false;
  while (std::getline(in, line)) {
    ++line_no;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (!Skippable(line)) {
      have_header = true;
      break;
    }
  }
  Require(have_header, path + ": empty CSV file (expected a header line with x,y,r)");
  const std::vector<std::string> header = SplitComma(line);
  std::map<std::string, int> column;
  for (size_t c = 0; c < header.size(); ++c) {
    std::string name = header[c];
    std::transform(name.begin(), name.end(), name.begin(),
                   [](unsigned char ch) { return std::tolower(ch); });
    if (name == "x" || name == "y" || name == "r") {
      Require(!column.count(name), where() + "header names column '" + name + "' twice");
      column[name] = static_cast<int>(c);
    }
  }
  for (const char* name : {"x", "y", "r"})
    Require(column.count(name), where() + "header has no column '" + name +
                                    "' (expected a header line with columns x,y,r)");
  const int ix = column["x"], iy = column["y"], ir = column["r"];

  DiskTable table;
  while (std::getline(in, line)) {
    ++line_no;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (Skippable(line)) continue;
    const std::vector<std::string> fields = SplitComma(line);
    RequireElse(fields.size() == header.size(), [&] {
      return where() + "expected " + std::to_string(header.size()) + " columns, got " + std::to_string(fields.size());
    });
    auto number = [&](int c) {
      const std::string& f = fields[c];
      double x = 0;
      const char* end = f.data() + f.size();
      const char* begin =
          f.data() + (f.size() > 1 && f[0] == '+' && f[1] != '-' ? 1 : 0);  // from_chars has no '+'
      const auto [ptr, ec] = std::from_chars(begin, end, x);
      RequireElse(!f.empty() && ec == std::errc() && ptr == end,
                  [&] { return where() + "column '" + header[c] + "': cannot parse '" + f + "' as a number"; });
      RequireElse(std::isfinite(x), [&] { return where() + "column '" + header[c] + "': '" + f + "' is not finite"; });
      return x;
    };
    const double x = number(ix), y = number(iy), r = number(ir);
    RequireElse(r > 0, [&] { return where() + "radius r = " + fields[ir] + " must be > 0"; });
    table.position.emplace_back(x, y);
    table.radius.push_back(r);
  }
  Require(!table.radius.empty(), path + ": no disks after the header line");
  return table;
}

State StateFromDisks(const DiskTable& disks, const Cell& cell, const Parameters& params) {
  params.Validate();
  State st;
  st.params = params;
  st.cell = cell;
  st.reference_cell = cell;
  st.Resize(static_cast<int>(disks.radius.size()));
  for (size_t i = 0; i < disks.radius.size(); ++i) {
    st.radius[i] = disks.radius[i];
    st.s[i] = Cell::Wrap(cell.ToReduced(disks.position[i]));
  }
  st.control = Control::Isotropic(params.pressure);
  try {
    CheckDiskSeparations(st);
  } catch (const InputError& e) {
    throw InputError(std::string(e.what()) + " (disks numbered from 0 in file order)");
  }
  RefreshContacts(st);
  st.Validate();
  return st;
}

}  // namespace granprobe

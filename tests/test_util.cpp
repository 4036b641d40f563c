#include "tests/test_util.h"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>
#include <string>
#include <vector>
#include <hdf5.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstring>

#include "src/model/contacts.h"
#include "src/model/observables.h"
#include "src/protocols/random_gas.h"

namespace granprobe::testing {

namespace {
State Empty(int n, const Parameters& params, const Mat2& h) {
  State st;
  st.params = params;
  st.cell = Cell(h);
  st.reference_cell = st.cell;
  st.Resize(n);
  return st;
}
}  // namespace

State HexagonalLattice(int nx, int ny, double radius, double overlap, const Parameters& params) {
  const double a = 2 * radius - overlap;
  const double dy = a * std::sqrt(3.0) / 2;
  Mat2 h;
  h << nx * a, 0, 0, ny * dy;
  State st = Empty(nx * ny, params, h);
  for (int y = 0; y < ny; ++y) {
    for (int x = 0; x < nx; ++x) {
      const int i = y * nx + x;
      st.radius[i] = radius;
      const Vec2 r((x + 0.5 * (y % 2) + 0.25) * a, (y + 0.5) * dy);
      st.s[i] = Cell::Wrap(st.cell.ToReduced(r));
    }
  }
  RefreshContacts(st);
  return st;
}

State SquareLattice(int nx, int ny, double radius, double overlap, const Parameters& params) {
  const double a = 2 * radius - overlap;
  Mat2 h;
  h << nx * a, 0, 0, ny * a;
  State st = Empty(nx * ny, params, h);
  for (int y = 0; y < ny; ++y) {
    for (int x = 0; x < nx; ++x) {
      const int i = y * nx + x;
      st.radius[i] = radius;
      st.s[i] = st.cell.ToReduced(Vec2((x + 0.5) * a, (y + 0.5) * a));
    }
  }
  RefreshContacts(st);
  return st;
}

State PerturbedHexagonalLattice(int nx, int ny, std::uint64_t seed, const Parameters& params) {
  State st = HexagonalLattice(nx, ny, 0.5, 1e-3, params);
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> uni(-1.0, 1.0);
  for (int i = 0; i < st.NumDisks(); ++i) {
    st.radius[i] = 0.5 * (1 + 5e-4 * uni(rng));
    const Vec2 dr(2e-4 * uni(rng), 2e-4 * uni(rng));
    st.s[i] = Cell::Wrap(st.s[i] + st.cell.ToReduced(dr));
  }
  RefreshContacts(st);
  return st;
}

State RandomGas(int n, double phi, std::uint64_t seed, const Parameters& params) {
  RandomGasOptions o;
  o.n = n;
  o.solid_fraction = phi;
  o.seed = seed;
  return MakeRandomGas(o, params);
}

CliResult RunCli(const std::string& args) {
  static int counter = 0;
  const auto dir = std::filesystem::temp_directory_path();
  const std::string tag = std::to_string(::getpid()) + "_" + std::to_string(counter++);
  const auto out = dir / ("granprobe_cli_out_" + tag), err = dir / ("granprobe_cli_err_" + tag);
  const std::string cmd = std::string("'") + GRANPROBE_CLI + "' " + args + " > '" + out.string() +
                          "' 2> '" + err.string() + "' < /dev/null";
  const int status = std::system(cmd.c_str());
  auto slurp = [](const std::filesystem::path& p) {
    std::ifstream in(p);
    std::stringstream ss;
    ss << in.rdbuf();
    return ss.str();
  };
  CliResult r{WIFEXITED(status) ? WEXITSTATUS(status) : -1, slurp(out), slurp(err)};
  std::filesystem::remove(out);
  std::filesystem::remove(err);
  return r;
}

namespace {

// The directories TempDir made, removed when the test process that made them exits
// (GRANPROBE_KEEP_TEST_FILES=1 keeps them, to look at a failure). A forked child leaves
// them: it ends with _exit, or is another process.
struct TempDirRegistry {
  pid_t owner = ::getpid();
  std::vector<std::filesystem::path> dirs;
  ~TempDirRegistry() {
    const char* keep = std::getenv("GRANPROBE_KEEP_TEST_FILES");
    if (::getpid() != owner || (keep && std::string(keep) == "1")) return;
    std::error_code ec;
    for (const auto& d : dirs) std::filesystem::remove_all(d, ec);
  }
};

TempDirRegistry& TempDirs() {
  static TempDirRegistry registry;
  return registry;
}

}  // namespace

std::string TempDir(const std::string& name) {
  const auto dir = std::filesystem::temp_directory_path() /
                   ("granprobe_test_" + name + "_" + std::to_string(::getpid()));
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  TempDirs().dirs.push_back(dir);
  return dir.string();
}

void FlipByteInDataset(const std::string& path, const std::string& dataset, std::size_t offset) {
  haddr_t base = HADDR_UNDEF;
  {
    const hid_t file = H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
    const hid_t set = H5Dopen2(file, dataset.c_str(), H5P_DEFAULT);
    base = H5Dget_offset(set);
    H5Dclose(set);
    H5Fclose(file);
  }
  if (base == HADDR_UNDEF) throw std::runtime_error("FlipByteInDataset: no contiguous data for " + dataset);
  std::fstream io(path, std::ios::in | std::ios::out | std::ios::binary);
  io.seekg(static_cast<std::streamoff>(base + offset));
  char c = 0;
  io.read(&c, 1);
  c ^= 0x10;
  io.seekp(static_cast<std::streamoff>(base + offset));
  io.write(&c, 1);
}

void SetDatasetElement(const std::string& path, const std::string& dataset, std::size_t index, double value) {
  H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
  const hid_t file = H5Fopen(path.c_str(), H5F_ACC_RDWR, H5P_DEFAULT);
  const hid_t set = H5Dopen2(file, dataset.c_str(), H5P_DEFAULT);
  const hid_t space = H5Dget_space(set);
  const hssize_t count = H5Sget_simple_extent_npoints(space);
  std::vector<double> v(std::max<hssize_t>(count, 1));
  const bool ok = set >= 0 && static_cast<hssize_t>(index) < count &&
                  H5Dread(set, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, v.data()) >= 0;
  if (ok) {
    v[index] = value;
    H5Dwrite(set, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, v.data());
  }
  H5Sclose(space);
  H5Dclose(set);
  H5Fclose(file);
  if (!ok) throw std::runtime_error("SetDatasetElement: cannot set " + dataset + "[" + std::to_string(index) + "]");
}

namespace {
template <typename T>
bool SameBytes(const std::vector<T>& a, const std::vector<T>& b) {
  return a.size() == b.size() && (a.empty() || std::memcmp(a.data(), b.data(), a.size() * sizeof(T)) == 0);
}
bool SameBytes(const Mat2& a, const Mat2& b) { return std::memcmp(a.data(), b.data(), sizeof(Mat2)) == 0; }
}  // namespace

std::string DifferentBits(const State& a, const State& b) {
  std::string d;
  auto check = [&](bool same, const char* what) {
    if (!same) d += std::string(d.empty() ? "" : ", ") + what;
  };
  check(a.step == b.step, "step");
  check(std::memcmp(&a.time, &b.time, sizeof a.time) == 0, "time");
  check(SameBytes(a.radius, b.radius), "radius");
  check(SameBytes(a.s, b.s), "s");
  check(SameBytes(a.theta, b.theta), "theta");
  check(SameBytes(a.v, b.v), "v");
  check(SameBytes(a.omega, b.omega), "omega");
  check(SameBytes(a.cell.h(), b.cell.h()), "cell");
  check(SameBytes(a.reference_cell.h(), b.reference_cell.h()), "reference cell");
  check(SameBytes(a.cell_rate, b.cell_rate), "cell rate");
  bool contacts = a.contacts.size() == b.contacts.size();
  for (size_t c = 0; contacts && c < a.contacts.size(); ++c) {
    const Contact &x = a.contacts[c], &y = b.contacts[c];
    contacts = x.i == y.i && x.j == y.j && x.k == y.k && x.sliding == y.sliding &&
               std::memcmp(&x.delta, &y.delta, sizeof x.delta) == 0 && std::memcmp(&x.fn, &y.fn, sizeof x.fn) == 0 &&
               std::memcmp(&x.ft, &y.ft, sizeof x.ft) == 0;
  }
  check(contacts, "contacts");
  check(a.control.mode == b.control.mode && std::memcmp(a.control.value.data(), b.control.value.data(), 24) == 0,
        "control");
  bool extra = a.extra.size() == b.extra.size();
  for (auto ia = a.extra.begin(), ib = b.extra.begin(); extra && ia != a.extra.end(); ++ia, ++ib)
    extra = ia->first == ib->first && SameBytes(ia->second, ib->second);
  check(extra, "extra");
  return d;
}


namespace {
// Real-space displacement of disk i from `in` to `out` (nearest periodic image).
Vec2 Displacement(const State& in, const State& out, int i) {
  const Vec2 ds = out.s[i] - in.s[i];
  const Vec2 s = out.s[i] - Vec2(std::round(ds[0]), std::round(ds[1]));
  return out.cell.h() * s - in.cell.h() * in.s[i];
}
}  // namespace

DisplacementComparison CompareDisplacements(const State& in, const State& a, const State& b) {
  const std::vector<bool> rattler = FindRattlers(in);
  std::vector<Vec2> ua, ub;
  Vec2 mean_a = Vec2::Zero(), mean_b = Vec2::Zero();
  for (int i = 0; i < in.NumDisks(); ++i) {
    if (rattler[i]) continue;
    const Vec2 da = Displacement(in, a, i), db = Displacement(in, b, i);
    ua.push_back(da);
    ub.push_back(db);
    mean_a += da;
    mean_b += db;
  }
  mean_a /= static_cast<double>(ua.size());
  mean_b /= static_cast<double>(ub.size());
  DisplacementComparison c;
  for (size_t k = 0; k < ua.size(); ++k) {
    c.max_diff = std::max(c.max_diff, ((ua[k] - mean_a) - (ub[k] - mean_b)).norm());
    c.max_disp = std::max(c.max_disp, (ua[k] - mean_a).norm());
  }
  return c;
}

std::string Slurp(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

}  // namespace granprobe::testing

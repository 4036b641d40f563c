#include "tests/test_util.h"

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>
#include <sys/wait.h>
#include <unistd.h>

#include "src/model/contacts.h"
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

std::string TempDir(const std::string& name) {
  const auto dir = std::filesystem::temp_directory_path() /
                   ("granprobe_test_" + name + "_" + std::to_string(::getpid()));
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  return dir.string();
}

}  // namespace granprobe::testing
